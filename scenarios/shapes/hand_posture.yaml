# One hand posture held still and seen from above the palm: a silhouette of the contour-matching
# sets (report section 2.2, `grasp-testbed shapes build-set`). The set hand_postures.yaml varies
# the posture, the participant and the view.
schema_version: 1
name: hand_posture
description: A hand holds one posture, palm up, seen from above (a silhouette for contour matching).
seed: 0
duration_s: 0.034
camera_fps: 30
physics_dt_s: 1/960
rig:
  preset: grasp-lab
  position_m: [-0.04, -0.12, 1.38]
  look_at_m: [-0.04, 0.06, 0.85]
scene:
  background: {type: texture}
subject:
  type: hand
  participant: 1
  position_m: [-0.12, 0.06, 0.84]
  euler_deg: [180, 0, 0]
  posture: open
outputs: {depth: false}
