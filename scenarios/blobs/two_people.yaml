# Skin blobs of two people (report section 2.3): the person of face_hands.yaml sweeps the
# hands across the face while a second person, behind and to the side, waves; their face
# and hand regions pass in front of each other in the image.
schema_version: 1
name: blobs_two_people
description: Two people facing the robot head, one sweeping the hands across the face, one waving behind.
seed: 0
duration_s: 6.0
camera_fps: 30
physics_dt_s: 1/240
rig:
  preset: robot-head
  position_m: [1.8, 0.0, 1.45]
  look_at_m: [0.0, 0.0, 1.25]
scene:
  table: {enabled: false}
  background: {type: texture, distance_m: 1.8}
  lighting: {ambient: 0.35, diffuse: 0.55, count: 2}
subject:
  type: humanoid
  person: 2
  position_m: [0.0, -0.15, 0.0]
  motions:
    - {type: stance, duration_s: 0.5}
    - {type: hands_face, duration_s: 5.5, rate_hz: 0.5}
  others:
    - person: 4
      position_m: [-0.9, 0.35, 0.0]
      motions:
        - {type: stance, duration_s: 1.0}
        - {type: wave, arm: both, duration_s: 5.0, rate_hz: 1.2}
noise:
  pixel_sigma: 1.0
