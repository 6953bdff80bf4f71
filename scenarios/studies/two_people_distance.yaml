# The second person of the two-people scene stands 1.5 to 4 m from the robot head (the first
# stays at 1.8 m): where does the skin-blob tracker lose the far person's hands and face? The
# wall stands 3 m behind the look-at point, behind everyone (the base scene's 1.8 m would hide
# a person beyond 3.6 m from the head).
schema_version: 1
kind: set
name: two_people_distance
description: The second of two people at 1.5 to 4 m from the robot head (skin blobs, section 2.3).
base: ../blobs/two_people.yaml
cases:
  - {name: d1.5, set: {subject.others.0.position_m: [0.3, 0.45, 0.0], scene.background.distance_m: 3.0}}
  - {name: d2.0, set: {subject.others.0.position_m: [-0.2, 0.45, 0.0], scene.background.distance_m: 3.0}}
  - {name: d2.5, set: {subject.others.0.position_m: [-0.7, 0.45, 0.0], scene.background.distance_m: 3.0}}
  - {name: d3.0, set: {subject.others.0.position_m: [-1.2, 0.45, 0.0], scene.background.distance_m: 3.0}}
  - {name: d3.5, set: {subject.others.0.position_m: [-1.7, 0.45, 0.0], scene.background.distance_m: 3.0}}
  - {name: d4.0, set: {subject.others.0.position_m: [-2.2, 0.45, 0.0], scene.background.distance_m: 3.0}}
