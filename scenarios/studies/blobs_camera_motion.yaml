# Failure family of the skin-blob tracker (report section 2.3, "a possibly moving camera"): the
# default skin-blob scene (face and hands at 1.3 m) while the robot head pans by 20 degrees from
# 2 s on, at 0 to 160 deg/s. One sequence per pan rate. Track with and without odometry
# (grasp-testbed study ... --no-odometry) and with --param camera_motion=none for the report's
# still-camera tracker.
schema_version: 1
kind: set
name: blobs_camera_motion
description: The skin-blob scene while the robot head pans 20 degrees from 2 s on at 0 to 160 deg/s.
base: ../blobs/face_hands.yaml
cases:
  - name: pan
    set: {rig.pan_start_s: 2.0, rig.pan_max_deg: 20}
grid:
  rig.pan_rate_deg_s: [0, 10, 20, 40, 80, 160]
