# Training sequences of the hand trackers' skin-colour histogram (--init none --train): the
# grasp study's scene, one case (the cylinder, a spherical grasp) at trial 4, which the hand
# studies' trials 0-3 do not use, for each participant, hand appearance and background. A
# study of participant k trains on the other participants' sequences (bench/bench_autoinit.py
# links them into one folder per participant), so the tracked hand's skin tone is never seen.
schema_version: 1
kind: set
name: hand_skin_training
description: Skin-colour training sequences for the hand trackers' automatic initialisation (trial 4 of one case).
base: ../grasp/cylinder_cylindrical.yaml
cases:
  - name: cylinder_spherical
    set: {subject.grasp.type: spherical, subject.grasp.trial: 4}
grid:
  subject.hand_appearance: [model, realistic]
  scene.background.type: [texture, clutter]
  subject.participant: [1, 2, 3, 4, 5]
