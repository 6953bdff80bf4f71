# The demo: the four objects of the grasp study dropped onto the table under physics,
# seen by the grasp-lab stereo pair (report section 3.3). `make demo` generates it.
schema_version: 1
name: drop_objects
description: The cup, cylinder, box and matchbox dropped onto the table, seen by the grasp-lab stereo pair.
seed: 0
duration_s: 2.0
camera_fps: 30
physics_dt_s: 1/960
rig:
  preset: grasp-lab
  position_m: [-0.95, 0.0, 1.30]
  look_at_m: [0.0, 0.0, 0.80]
scene:
  table: {height_m: 0.75}
  background: {type: texture}
  lighting: {ambient: 0.3, diffuse: 0.55, count: 2}
objects:
  - type: cup
    position_m: {uniform: [[-0.10, 0.12, 0.80], [-0.02, 0.20, 0.85]]}
    euler_deg: {uniform: [[-20, -20, 0], [20, 20, 360]]}
  - type: cylinder
    position_m: {uniform: [[0.05, 0.02, 0.82], [0.12, 0.08, 0.88]]}
    euler_deg: {uniform: [[-30, -30, 0], [30, 30, 360]]}
  - type: box
    position_m: {uniform: [[-0.05, -0.18, 0.80], [0.02, -0.10, 0.86]]}
    euler_deg: {uniform: [[-25, -25, 0], [25, 25, 360]]}
  - type: matchbox
    position_m: {uniform: [[-0.22, -0.03, 0.80], [-0.16, 0.03, 0.84]]}
    euler_deg: {uniform: [[-40, -40, 0], [40, 40, 360]]}
noise:
  pixel_sigma: 1.0
render:
  backend: mujoco
  quality: fast
