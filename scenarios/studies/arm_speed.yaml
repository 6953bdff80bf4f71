# Failure family: arm speed. The same wave at increasing speed; motion blur is absent, so what
# breaks is the trackers' motion models (constant velocity at 30 fps). One sequence per speed.
schema_version: 1
kind: set
name: arm_speed
description: The person waves with the right arm at 0.5x to 4x the normal speed (robot-head stereo).
base: ../body/wave.yaml
cases:
  - name: wave
    set:
      duration_s: 4.0
      subject.motions: [{type: stance, duration_s: 0.5}, {type: wave, arm: right, duration_s: 3.5, rate_hz: 1.5}]
grid:
  subject.motions.1.speed: [0.5, 1.0, 2.0, 3.0, 4.0]
