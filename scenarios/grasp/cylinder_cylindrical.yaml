# One trial of the grasp study (report section 3.3): the nominal participant grasps the
# cylinder with a cylindrical grasp, lifts it 5 cm and holds it.
schema_version: 1
name: cylinder_cylindrical
description: Participant 1 grasps the cylinder with a cylindrical grasp, lifts and holds it (one study trial).
seed: 0
duration_s: 4.0
camera_fps: 30
physics_dt_s: 1/960
rig:
  preset: grasp-lab
  position_m: [-0.95, 0.0, 1.30]
  look_at_m: [0.0, 0.05, 0.82]
scene:
  background: {type: texture}
objects:
  - type: cylinder
    name: cylinder
    position_m: [0.0, 0.0, 0.75]
subject:
  type: hand
  participant: 1
  posture: open
  grasp: {type: cylindrical, object: cylinder, trial: 0}
noise:
  pixel_sigma: 1.0
