# Hand failure family (report 3.1.5): opening and closing speed. The study's cylinder grasp
# (participant 1, grasp-lab rig, 640x480) with the whole programme (reach, pre-shape, close,
# lift) run at 0.75 to 3 times the protocol's speed: the fingers close in 0.93 s down to 0.23 s.
schema_version: 1
kind: set
name: grasp_speed
description: The study's cylinder grasp with the programme at 0.75x to 3x its speed (the fingers close faster).
base: ../grasp/cylinder_cylindrical.yaml
cases:
  - name: speed
    set: {duration_s: 4.5}
grid:
  subject.grasp.speed: [0.75, 1.0, 1.5, 2.0, 3.0]
