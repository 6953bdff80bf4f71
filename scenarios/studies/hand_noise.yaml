# Hand failure family (report 3.1.5): image noise. Gaussian pixel noise of 0 to 40 grey levels on
# the rigid hand sequence; three seeds per level, so the study's intervals show the spread.
schema_version: 1
kind: set
name: hand_noise
description: The rigid hand with pixel noise of 0 to 40 grey levels, three seeds each.
base: ../tracking/white_rigid.yaml
cases:
  - name: noise
    # the motion of hand_out_of_plane's out20 case, which the tracker follows without noise
    set: {duration_s: 3.0, rig.size_px: [512, 384], rig.focal_px: 550, subject.motion.rotation_deg: [20, 20, 25]}
grid:
  noise.pixel_sigma: [0, 5, 10, 20, 40]
  seed: [0, 1, 2]
