# Failure family (report section 2.1, [FHD09] Sec. IV): the person turns from facing the robot
# head to sideways and beyond; past 90 degrees one leg hides the other and the trackers of the
# report lose the hidden limbs. One sequence per final yaw.
schema_version: 1
kind: set
name: turn_sideways
description: The person turns in place from facing the camera to 0..135 degrees, then waves (robot-head stereo).
base: ../body/wave.yaml
cases:
  - name: turn
    set:
      duration_s: 6.0
      subject.motions: [{type: stance, duration_s: 1.0}, {type: turn, duration_s: 2.0, yaw_deg: 0},
                        {type: wave, arm: right, duration_s: 3.0}]
grid:
  subject.motions.1.yaw_deg: [0, 30, 60, 90, 120, 135]
