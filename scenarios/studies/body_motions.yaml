# The motions of the ICRA paper's claims ([FHD09] Sec. IV-B), each after a second of the relaxed
# stance: the forearms crossing over in front of the chest (tracked "due to the occlusion
# model"), knee bends, and standing on one leg with the calf folded up behind. Robot-head
# stereo at 2.5 m, person 1. One sequence per motion.
schema_version: 1
kind: set
name: body_motions
description: Arms crossing over, knee bends and a folded-up calf, after the relaxed stance (robot-head stereo).
base: ../body/wave.yaml
cases:
  - name: cross_arms
    set:
      duration_s: 5.0
      subject.motions: [{type: stance, duration_s: 1.0}, {type: cross_arms, duration_s: 4.0}]
  - name: knee_bend
    set:
      duration_s: 5.0
      subject.motions: [{type: stance, duration_s: 1.0}, {type: knee_bend, duration_s: 4.0, depth_deg: 40, rate_hz: 0.5}]
  - name: one_leg
    set:
      duration_s: 5.0
      subject.motions: [{type: stance, duration_s: 1.0}, {type: one_leg, duration_s: 4.0, side: left}]
