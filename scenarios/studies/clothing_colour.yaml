# Failure family: clothing colour close to the background. The top's colour moves from a
# strong blue to the wall's own colour (the wall texture's first colour, 0.85 0.85 0.82), so
# colour cues stop separating the torso and arms from the room. One sequence per colour.
schema_version: 1
kind: set
name: clothing_colour
description: The person's top from blue to the wall's colour, waving in front of the wall.
base: ../body/wave.yaml
cases:
  - {name: top_blue, set: {subject.top_rgb: [0.20, 0.30, 0.60]}}
  - {name: top_mid, set: {subject.top_rgb: [0.53, 0.58, 0.71]}}
  - {name: top_near, set: {subject.top_rgb: [0.75, 0.77, 0.78]}}
  - {name: top_wall, set: {subject.top_rgb: [0.85, 0.85, 0.82]}}
