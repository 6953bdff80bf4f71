# Hand failure family (report 3.1.5): speed. The rigid hand's 6-DOF motion at ever shorter periods:
# the constant-velocity motion model and the edge search range meet faster motion between frames.
schema_version: 1
kind: set
name: hand_speed
description: The rigid hand's motion with periods from 8 s down to 0.75 s (white background).
base: ../tracking/white_rigid.yaml
cases:
  - name: speed
    set: {duration_s: 3.0, rig.size_px: [512, 384], rig.focal_px: 550}
grid:
  subject.motion.period_s: [8.0, 4.0, 2.0, 1.0, 0.75]
