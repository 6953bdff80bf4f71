# Hand postures for contour matching (report section 2.2, Figs. 2.3 and 2.6): eight postures
# (the named postures and the grasp programs' pre-shapes and closed shapes of
# sim/motion/grasp.py, SHAPES, copied here as joint angles), five participants, three views
# from above the palm. `grasp-testbed shapes build-set` renders them and cuts the silhouettes.
schema_version: 1
kind: set
name: hand_postures
description: Eight hand postures x five participants x three views, for contour retrieval.
base: hand_posture.yaml
cases:
  - {name: open, set: {subject.posture: open}}
  - {name: relaxed, set: {subject.posture: relaxed}}
  - {name: fist, set: {subject.posture: fist}}
  - {name: point, set: {subject.posture: point}}
  - name: cylindrical_pre
    set:
      subject.joints_deg: {thumb_abduction: 55, thumb_flexion0: -12, thumb_flexion1: 0, thumb_flexion2: 0,
                           index_abduction: 8, middle_abduction: 0, ring_abduction: -6, little_abduction: -14,
                           index_flexion0: 0, index_flexion1: 5, index_flexion2: 5, middle_flexion0: 0, middle_flexion1: 5,
                           middle_flexion2: 5, ring_flexion0: 0, ring_flexion1: 5, ring_flexion2: 5, little_flexion0: 0,
                           little_flexion1: 5, little_flexion2: 5}
  - name: cylindrical_closed
    set:
      subject.joints_deg: {thumb_abduction: 35, thumb_flexion0: 40, thumb_flexion1: 60, thumb_flexion2: 60,
                           index_abduction: 4, middle_abduction: 0, ring_abduction: -3, little_abduction: -6,
                           index_flexion0: 75, index_flexion1: 95, index_flexion2: 70, middle_flexion0: 75,
                           middle_flexion1: 95, middle_flexion2: 70, ring_flexion0: 75, ring_flexion1: 95,
                           ring_flexion2: 70, little_flexion0: 75, little_flexion1: 95, little_flexion2: 70}
  - name: spherical_pre
    set:
      subject.joints_deg: {thumb_abduction: 55, thumb_flexion0: 0, thumb_flexion1: 0, thumb_flexion2: 0,
                           index_abduction: 14, middle_abduction: 2, ring_abduction: -10, little_abduction: -20,
                           index_flexion0: 10, index_flexion1: 10, index_flexion2: 5, middle_flexion0: 10,
                           middle_flexion1: 10, middle_flexion2: 5, ring_flexion0: 10, ring_flexion1: 10,
                           ring_flexion2: 5, little_flexion0: 10, little_flexion1: 10, little_flexion2: 5}
  - name: spherical_closed
    set:
      subject.joints_deg: {thumb_abduction: 40, thumb_flexion0: 45, thumb_flexion1: 50, thumb_flexion2: 60,
                           index_abduction: 12, middle_abduction: 2, ring_abduction: -8, little_abduction: -18,
                           index_flexion0: 60, index_flexion1: 80, index_flexion2: 60, middle_flexion0: 60,
                           middle_flexion1: 80, middle_flexion2: 60, ring_flexion0: 60, ring_flexion1: 80,
                           ring_flexion2: 60, little_flexion0: 60, little_flexion1: 80, little_flexion2: 60}
grid:
  subject.participant: [1, 2, 3, 4, 5]
  rig.position_m: [[-0.04, -0.12, 1.38], [-0.30, 0.06, 1.36], [0.10, 0.22, 1.36]]
