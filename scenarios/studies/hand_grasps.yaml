# The hand trackers on the grasp study (report 3.1.5 on the trials of 3.3): the six object and
# grasp cases of scenarios/grasp/study.yaml, rendered with the tracker's own quadric hand
# (model) and the realistic one, for each of the five participants (the trackers' model is
# participant 1's hand), before the study's textured wall and a cluttered one, five trials
# each. Pick a slice with --only (e.g. --only subject.participant=1 --only
# scene.background.type=texture) and --trials.
schema_version: 1
kind: set
name: hand_grasps
description: The grasp study's six cases x hand appearance x participant x background, for the hand trackers.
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
  subject.hand_appearance: [model, realistic]
  scene.background.type: [texture, clutter]
  subject.participant: [1, 2, 3, 4, 5]
  subject.grasp.trial: {range: 5}
