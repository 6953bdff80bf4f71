# The body tracker's reference scene (robot-head wave, scenarios/body/wave.yaml) for each of
# the five synthetic persons of models/humanoid/humanoid_spec.yaml: heights 1.62-1.88 m, plain,
# striped and checked tops, long and short sleeves (short: bare forearms), five skin tones.
# The person stands in the relaxed stance for a second (the tracker's initialisation), waves,
# reaches and folds the arms. One sequence per person.
schema_version: 1
kind: set
name: body_persons
description: The robot-head wave scene for each of the five persons (clothing patterns, sleeves, heights, skin).
base: ../body/wave.yaml
cases:
  - name: wave
    set: {}
grid:
  subject.person: [1, 2, 3, 4, 5]
