# dm_control's CMU humanoid (an external MuJoCo model, mapped by a keypoint file) in front
# of the robot head: the library's motions retargeted onto it (sim/humanoid/external.py).
# Needs the dm-control package (pip install dm-control); the tests install it.
schema_version: 1
name: body_external_cmu
description: dm_control's humanoid_CMU as the subject (keypoint mapping), waving and knee bending (needs dm-control).
seed: 0
duration_s: 4.0
camera_fps: 30
physics_dt_s: 1/240
rig:
  preset: robot-head
  position_m: [2.5, 0.0, 1.55]
  look_at_m: [0.0, 0.0, 1.0]
scene:
  table: {enabled: false}
  background: {type: texture, distance_m: 1.5, furniture: true}
  lighting: {ambient: 0.35, diffuse: 0.55, count: 2}
subject:
  type: humanoid
  model: ../../models/humanoid/external/humanoid_CMU.yaml
  person: 1          # our model whose motions are retargeted
  position_m: [0.0, 0.0, 0.0]
  yaw_deg: 0
  motions:
    - {type: stance, duration_s: 0.5}
    - {type: wave, arm: right, duration_s: 2.0, rate_hz: 1.5}
    - {type: knee_bend, duration_s: 1.5, depth_deg: 50}
noise:
  pixel_sigma: 1.0
