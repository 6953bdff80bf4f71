# The demo: one trial of the grasp study (report section 3.3). The nominal participant's hand
# waits open, palm up, in front of the cup, reaches at the go signal, grasps the cup with a
# cylindrical grasp, lifts it 5 cm and holds it; the grasp-lab stereo pair films it at 30 fps
# and the eight hand sensors are sampled at 240 Hz. `make demo` generates it.
schema_version: 1
name: cup_grasp
description: Participant 1 grasps the cup with a cylindrical grasp, lifts and holds it, seen by the grasp-lab stereo pair.
seed: 0
duration_s: 4.0
camera_fps: 30
physics_dt_s: 1/960
rig:
  preset: grasp-lab
  position_m: [-0.62, 0.16, 1.08]
  look_at_m: [0.0, 0.10, 0.84]
scene:
  table: {height_m: 0.75}
  background: {type: texture}
  lighting: {ambient: 0.3, diffuse: 0.55, count: 2}
objects:
  - type: cup
    name: cup
    position_m: [0.0, 0.0, 0.75]
subject:
  type: hand
  participant: 1
  posture: open
  grasp: {type: cylindrical, object: cup, trial: 0}
noise:
  pixel_sigma: 1.0
render:
  backend: mujoco
  quality: fast
