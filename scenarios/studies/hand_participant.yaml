# Hand failure family (report 3.1.5): model mismatch. The same rigid motion by the five synthetic
# participants; the tracker keeps the nominal hand (participant 1), so 2-5 differ from its model in
# size and proportions.
schema_version: 1
kind: set
name: hand_participant
description: The rigid hand of each of the five participants (the tracker's model is participant 1).
base: ../tracking/white_rigid.yaml
cases:
  - name: hand
    set: {duration_s: 3.0, rig.size_px: [512, 384], rig.focal_px: 550}
grid:
  subject.participant: [1, 2, 3, 4, 5]
