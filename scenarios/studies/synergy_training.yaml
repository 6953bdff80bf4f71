# Grasps to learn finger synergies from (issue: the hand tracker without help; report 3.1.5,
# "dimensionality reduction"): the grasp study's six object and grasp cases, each participant,
# four trials, by physics alone. `grasp-testbed check-grasps scenarios/studies/synergy_training.yaml
# -o trials.csv --joints JOINTS` keeps every trial's joint angles; `grasp-testbed synergies learn
# JOINTS --participants 2,3,4,5` trains on some participants and `synergies evaluate` tests on
# the others.
schema_version: 1
kind: set
name: synergy_training
description: The six grasp cases x five participants x four trials, for learning finger synergies.
base: ../grasp/cylinder_cylindrical.yaml
cases:
  - name: cylinder_cylindrical
    set: {objects.0.type: cylinder, objects.0.name: cylinder, subject.grasp.type: cylindrical, subject.grasp.object: cylinder}
  - name: cylinder_spherical
    set: {objects.0.type: cylinder, objects.0.name: cylinder, subject.grasp.type: spherical, subject.grasp.object: cylinder}
  - name: cup_cylindrical
    set: {objects.0.type: cup, objects.0.name: cup, subject.grasp.type: cylindrical, subject.grasp.object: cup}
  - name: cup_spherical
    set: {objects.0.type: cup, objects.0.name: cup, subject.grasp.type: spherical, subject.grasp.object: cup}
  - name: box_spherical
    set: {objects.0.type: box, objects.0.name: box, subject.grasp.type: spherical, subject.grasp.object: box}
  - name: matchbox_pinch
    set: {objects.0.type: matchbox, objects.0.name: matchbox, subject.grasp.type: pinch, subject.grasp.object: matchbox}
grid:
  subject.participant: [1, 2, 3, 4, 5]
  subject.grasp.trial: {range: 4}
