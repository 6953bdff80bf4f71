# The start of a grasp trial (report section 3.3): the hand open in front of the cup with the
# palm facing up, held still for a second; seen by the grasp-lab stereo pair.
schema_version: 1
name: hand_still
description: The nominal hand held open, palm up, in front of the cup (the grasp protocol's start posture).
seed: 0
duration_s: 1.0
camera_fps: 30
physics_dt_s: 1/960
rig:
  preset: grasp-lab
  position_m: [-0.95, 0.0, 1.30]
  look_at_m: [0.0, 0.0, 0.82]
scene:
  background: {type: texture}
objects:
  - type: cup
    position_m: [0.12, 0.0, 0.75]
    euler_deg: [0, 0, 90]
subject:
  type: hand
  participant: 1
  position_m: [-0.12, 0.06, 0.82]
  euler_deg: [180, 0, 0]
  posture: open
noise:
  pixel_sigma: 1.0
