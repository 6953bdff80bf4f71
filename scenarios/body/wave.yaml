# A person 2.5 m in front of the robot's stereo head (report section 2.1): the first frame
# shows the room alone, then the person stands in the relaxed stance
# (the tracker's initialisation pose), then waving with the right arm, reaching, and folding
# the arms, in an office (textured wall, desk with monitor and chair, bookshelf).
schema_version: 1
name: body_wave
description: A person in front of the robot head waves, reaches and folds the arms (robot-head stereo, 640x480).
seed: 0
duration_s: 8.0
camera_fps: 30
physics_dt_s: 1/240
rig:
  preset: robot-head
  position_m: [2.5, 0.0, 1.55]
  look_at_m: [0.0, 0.0, 1.05]
scene:
  table: {enabled: false}
  background: {type: texture, distance_m: 1.5, furniture: true}
  lighting: {ambient: 0.35, diffuse: 0.55, count: 2}
subject:
  type: humanoid
  person: 1
  position_m: [0.0, 0.0, 0.0]
  yaw_deg: 0
  appear_s: 0.02   # frame 0 shows the room only (the tracker's background frame)
  motions:
    - {type: stance, duration_s: 1.0}
    - {type: wave, arm: right, duration_s: 3.0, rate_hz: 1.5}
    - {type: reach, arm: left, yaw_deg: 30, pitch_deg: 10, duration_s: 2.0}
    - {type: fold_arms, duration_s: 2.0}
noise:
  pixel_sigma: 1.0
