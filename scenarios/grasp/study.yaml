# The grasp study of report section 3.3: every object with every grasp type it takes, five
# participants, 20 trials each (the report's protocol). `--trials N` runs fewer.
schema_version: 1
kind: set
name: grasp_study
description: The grasp study - objects x grasp types x 5 participants x 20 trials (report section 3.3).
base: cylinder_cylindrical.yaml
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
  subject.grasp.trial: {range: 20}
