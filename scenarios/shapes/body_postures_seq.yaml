# A person passes through nine postures, one after another, before the robot head's stereo
# camera: the source of the body silhouettes for contour matching (report section 2.2,
# Fig. 2.7; `grasp-testbed shapes build-set`). Each posture's silhouette is the frame at the
# middle of its motion (stance at 0.5 s, then every 1.6 s from 1.8 s on); the set
# body_postures.yaml varies the person and the way they face.
schema_version: 1
name: body_postures_seq
description: A person holds nine postures in turn (silhouettes for contour matching).
seed: 0
duration_s: 14.0
camera_fps: 10
physics_dt_s: 1/240
rig:
  preset: robot-head
  position_m: [3.0, 0.0, 1.2]
  look_at_m: [0.0, 0.0, 0.98]
scene:
  table: {enabled: false}
  background: {type: texture, distance_m: 1.5}
subject:
  type: humanoid
  person: 1
  yaw_deg: 0
  motions:
    - {type: stance, duration_s: 1.0}
    - {type: wave, arm: right, duration_s: 1.6}
    - {type: reach, arm: left, yaw_deg: 30, pitch_deg: 10, duration_s: 1.6}
    - {type: point, arm: right, yaw_deg: -70, duration_s: 1.6}
    - {type: cross_arms, duration_s: 1.6}
    - {type: fold_arms, duration_s: 1.6}
    - {type: knee_bend, depth_deg: 60, rate_hz: 0.5, duration_s: 1.6}
    - {type: one_leg, side: left, duration_s: 1.6}
    - {type: wave, arm: both, duration_s: 1.6}
outputs: {depth: false}
