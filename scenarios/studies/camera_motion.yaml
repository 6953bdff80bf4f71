# Failure family: camera motion. After a still first second (the background frame and the
# initialisation), the robot head pans by up to 25 degrees at increasing rates while the
# person waves. One sequence per pan rate.
schema_version: 1
kind: set
name: camera_motion
description: The robot head pans at 0 to 40 deg/s after one still second while the person waves.
base: ../body/wave.yaml
cases:
  - name: pan
    set: {rig.pan_start_s: 1.0, rig.pan_max_deg: 25, duration_s: 5.0}
grid:
  rig.pan_rate_deg_s: [0, 5, 10, 20, 40]
