# The report's first tracking experiment (section 3.1.4): a stereo sequence of 200 colour
# frames at 1024x768 of a hand in front of a white background, moving rigidly in 6 DOF
# (translation along x, y, z and rotation about the hand's x, y, z axes) while the fingers
# hold their posture. The tracker is initialised by hand at the first frame (the harness
# passes the true first pose and records that it did).
schema_version: 1
name: tracking_white_rigid
description: A hand moving rigidly in 6 DOF before a white background, 200 stereo frames at 1024x768 (report 3.1.4).
seed: 0
duration_s: 6.667
camera_fps: 30
physics_dt_s: 1/960
rig:
  preset: grasp-lab
  size_px: [1024, 768]
  focal_px: 1100
  distortion: [0, 0, 0, 0, 0]
  position_m: [-0.55, 0.0, 1.05]
  look_at_m: [0.0, 0.0, 0.97]
scene:
  table: {enabled: false}
  background: {type: plain, color_rgb: [0.97, 0.97, 0.97], distance_m: 0.5}
  floor_color_rgb: [0.95, 0.95, 0.95]
  lighting: {ambient: 0.75, diffuse: 0.35, count: 2}
subject:
  type: hand
  participant: 1
  position_m: [0.0, 0.0, 0.9]
  euler_deg: [0, -90, 0]     # fingers up, the hand flat towards the cameras
  posture: relaxed
  motion: {type: rigid, translation_m: [0.04, 0.05, 0.04], rotation_deg: [20, 15, 25], period_s: 5.0}
noise:
  pixel_sigma: 1.0
