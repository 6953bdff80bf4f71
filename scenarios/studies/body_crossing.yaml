# The occlusion model's test case ([FHD09] Sec. IV-B: "cross-over situations are successfully
# tracked due to the occlusion model"): after a second of the relaxed stance the forearms cross
# in front of the chest, the left above the right. Five seeds (pixel noise and the scene's
# random draws) so that an ablation's difference can be told from the run-to-run spread.
schema_version: 1
kind: set
name: body_crossing
description: Forearms crossing over in front of the chest after the relaxed stance, five seeds (robot-head stereo).
base: ../body/wave.yaml
cases:
  - name: cross
    set:
      duration_s: 5.0
      subject.motions: [{type: stance, duration_s: 1.0}, {type: cross_arms, duration_s: 4.0}]
grid:
  seed: [0, 1, 2, 3, 4]
