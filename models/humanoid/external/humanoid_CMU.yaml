# dm_control's humanoid_CMU.xml as a subject (sim/humanoid/external.py). The model stands
# in a T-pose facing -y with its left side at +x; body frames are y-up (the root body is
# turned 90 degrees about x). Joint centres are the body origins; the head and face points
# follow the head capsule (radius 8.5 cm, centre at (0, 0.11, 0.03) in the head's frame, the
# eyes at +z); the hand centre is the middle of the hand ellipsoid and fingers.
description: dm_control humanoid_CMU (CMU mocap skeleton, 56 hinges)
model: {package: dm_control, file: suite/humanoid_CMU.xml}
root: root
keypoints:
  pelvis: [root, [0, 0, 0]]
  waist: [upperback, [0, 0, 0]]
  neck: [lowerneck, [0, 0, 0]]
  head: [head, [0, 0.11, 0.03]]
  face_center: [head, [0, 0.11, 0.115]]
  shoulder_left: [lhumerus, [0, 0, 0]]
  shoulder_right: [rhumerus, [0, 0, 0]]
  elbow_left: [lradius, [0, 0, 0]]
  elbow_right: [rradius, [0, 0, 0]]
  wrist_left: [lwrist, [0, 0, 0]]
  wrist_right: [rwrist, [0, 0, 0]]
  hand_center_left: [lhand, [0, -0.06, 0]]
  hand_center_right: [rhand, [0, -0.06, 0]]
  hip_left: [lfemur, [0, 0, 0]]
  hip_right: [rfemur, [0, 0, 0]]
  knee_left: [ltibia, [0, 0, 0]]
  knee_right: [rtibia, [0, 0, 0]]
  ankle_left: [lfoot, [0, 0, 0]]
  ankle_right: [rfoot, [0, 0, 0]]
parts:
  pelvis: [root, lhipjoint, rhipjoint, lowerback]
  upper_torso: [upperback, thorax, lclavicle, rclavicle]
  head: [lowerneck, upperneck, head]
  upper_arm_left: [lhumerus]
  upper_arm_right: [rhumerus]
  forearm_left: [lradius, lwrist]
  forearm_right: [rradius, rwrist]
  hand_left: [lhand, lfingers, lthumb]
  hand_right: [rhand, rfingers, rthumb]
  thigh_left: [lfemur]
  thigh_right: [rfemur]
  shank_left: [ltibia]
  shank_right: [rtibia]
  foot_left: [lfoot, ltoes]
  foot_right: [rfoot, rtoes]
skin: [head, hand_left, hand_right]
feet: [foot_left, foot_right]
cylinders:
  # the torso capsules of this model lie across the body, so the paper's two upright torso
  # cylinders run between keypoints (radii: half the capsules' across-extent)
  head: {geom: head}
  upper_torso: {from: waist, to: neck, radius_m: 0.14}
  lower_torso: {from: pelvis, to: waist, radius_m: 0.13}
  upper_arm_left: {geom: lhumerus}
  upper_arm_right: {geom: rhumerus}
  forearm_left: {geom: lradius}
  forearm_right: {geom: rradius}
  thigh_left: {geom: lfemur}
  thigh_right: {geom: rfemur}
  shank_left: {geom: ltibia}
  shank_right: {geom: rtibia}
