# Skin-coloured blobs (report section 2.3): a person with short sleeves faces the robot head at
# 1.3 m. The hands sweep across the face, then one hand passes over the other, then the right
# arm points out of the field of view and comes back. Face, hands and bare forearms touch,
# overlap and separate, so the number of visible skin regions changes over time.
schema_version: 1
name: blobs_face_hands
description: Face and hands of a person facing the robot head cross, overlap and leave the view (skin-blob tracking).
seed: 0
duration_s: 10.0
camera_fps: 30
physics_dt_s: 1/240
rig:
  preset: robot-head
  position_m: [1.3, 0.0, 1.45]
  look_at_m: [0.0, 0.0, 1.25]
scene:
  table: {enabled: false}
  background: {type: texture, distance_m: 1.2}
  lighting: {ambient: 0.35, diffuse: 0.55, count: 2}
subject:
  type: humanoid
  person: 2
  position_m: [0.0, -0.30, 0.0]  # off-centre, so that the pointing right hand leaves the view
  motions:
    - {type: stance, duration_s: 0.5}
    - {type: hands_face, duration_s: 4.0, rate_hz: 0.5}
    - {type: hands_chest, duration_s: 3.0, rate_hz: 0.7}
    - {type: point, arm: right, yaw_deg: 90, duration_s: 2.5}
noise:
  pixel_sigma: 1.0
