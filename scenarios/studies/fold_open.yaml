# Failure family: folded arms, then opening them. The forearms lie over the belly (hidden
# and merged with the torso in the image), then open at increasing speed. One sequence per
# speed of the fold-and-open motion.
schema_version: 1
kind: set
name: fold_open
description: Arms folded over the belly, then opened, at 0.5x to 3x the normal speed.
base: ../body/wave.yaml
cases:
  - name: fold
    set:
      duration_s: 5.0
      subject.motions: [{type: stance, duration_s: 0.5}, {type: fold_arms, duration_s: 3.0}, {type: stance, duration_s: 1.5}]
grid:
  subject.motions.1.speed: [0.5, 1.0, 2.0, 3.0]
