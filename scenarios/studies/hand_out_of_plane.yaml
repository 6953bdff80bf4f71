# Hand failure family (report 3.1.5): out-of-plane rotation. The white-background rigid hand of the
# report's experiment turns ever further about its thumb axis (y of the hand frame), which lies in
# the image plane: the outline changes shape and the fingers hide each other. One sequence per
# amplitude, 3 s at 512x384.
schema_version: 1
kind: set
name: hand_out_of_plane
description: The rigid hand turns about an in-image axis by up to 0 to 80 degrees (white background).
base: ../tracking/white_rigid.yaml
cases:
  - {name: out0, set: {duration_s: 3.0, rig.size_px: [512, 384], rig.focal_px: 550, subject.motion.rotation_deg: [20, 0, 25]}}
  - {name: out20, set: {duration_s: 3.0, rig.size_px: [512, 384], rig.focal_px: 550, subject.motion.rotation_deg: [20, 20, 25]}}
  - {name: out40, set: {duration_s: 3.0, rig.size_px: [512, 384], rig.focal_px: 550, subject.motion.rotation_deg: [20, 40, 25]}}
  - {name: out60, set: {duration_s: 3.0, rig.size_px: [512, 384], rig.focal_px: 550, subject.motion.rotation_deg: [20, 60, 25]}}
  - {name: out80, set: {duration_s: 3.0, rig.size_px: [512, 384], rig.focal_px: 550, subject.motion.rotation_deg: [20, 80, 25]}}
