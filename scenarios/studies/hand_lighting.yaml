# The hand trackers under lighting that changes during the trial (issue: the hand tracker without
# help; report 3.1.5, "the skin colour model should adapt"): the grasp study's cylinder grasp,
# participant 1 with the realistic hand, the overhead lights turning from white to a warmer, a
# much warmer or a cooler colour, or dimming, linearly over the 4 s. Compare pf-hand's fixed
# skin model (skin_forgetting=1) with the adaptive one (e.g. --param skin_forgetting=0.9): the
# scores' skin_iou_mean is the skin segmentation's IoU with the true hand.
schema_version: 1
kind: set
name: hand_lighting
description: The cylinder grasp under overhead lights whose colour or intensity changes during the trial.
base: ../grasp/cylinder_cylindrical.yaml
cases:
  - name: cylinder_cylindrical
    set: {subject.hand_appearance: realistic}
grid:
  scene.lighting.end_tint_rgb: [[1.0, 1.0, 1.0], [1.0, 0.85, 0.7], [1.0, 0.7, 0.45], [0.7, 0.85, 1.0]]
