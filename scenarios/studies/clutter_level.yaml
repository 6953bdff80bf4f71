# Failure family: clutter. The waving person in front of an increasingly cluttered room
# (static boxes, cylinders and spheres between the person and the wall). One sequence per
# clutter count.
schema_version: 1
kind: set
name: clutter_level
description: The waving person in front of 0 to 40 clutter items.
base: ../body/wave.yaml
cases:
  - name: clutter
    set: {scene.background.type: clutter, duration_s: 4.0}
grid:
  scene.background.clutter_count: [0, 5, 10, 20, 40]
