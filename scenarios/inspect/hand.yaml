# The scene of `grasp-testbed inspect` (report section 3.1.1.6, the slider GUI): one hand in
# front of the grasp-lab stereo pair, nothing else. The inspector's sliders replace the
# participant, the hand's appearance, the palm's pose, the joint angles and the rig; this file
# gives their starting values (`grasp-testbed inspect --scenario FILE` takes another hand scene).
schema_version: 1
name: inspect_hand
description: One hand, palm up and open, in front of the grasp-lab pair (the inspector's start).
seed: 0
duration_s: 0.034
camera_fps: 30
physics_dt_s: 1/960
rig:
  preset: grasp-lab
  position_m: [-0.55, 0.0, 1.15]
  look_at_m: [-0.10, 0.03, 0.84]
scene:
  background: {type: plain}
subject:
  type: hand
  participant: 1
  hand_appearance: model
  position_m: [-0.12, 0.06, 0.84]
  euler_deg: [180, 0, 0]
  posture: open
