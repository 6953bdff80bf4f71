# Body postures for contour matching (report section 2.2, Fig. 2.7): the nine postures of
# body_postures_seq.yaml, five persons, three ways of facing the camera (-30, 0, 30 degrees).
# `grasp-testbed shapes build-set` renders them and cuts a silhouette at each posture.
schema_version: 1
kind: set
name: body_postures
description: Nine body postures x five persons x three views, for contour retrieval.
base: body_postures_seq.yaml
cases:
  - {name: postures, set: {}}
grid:
  subject.person: [1, 2, 3, 4, 5]
  subject.yaw_deg: [-30, 0, 30]
