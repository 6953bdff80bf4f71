"""The harness: the only code that holds both the ground truth and the trackers
(tests/test_architecture.py lets nothing else in :mod:`sim` import :mod:`trackers`).

- :mod:`.loop`: the one tracking loop (frames in, a tracker's answers and step times out);
- :mod:`.tracking`: ``grasp-testbed track``, a registered tracker over a sequence, its
  declared initialisation, and the results file;
- :mod:`.metrics` and :mod:`.blob_metrics`: scores as pure functions of (estimates, truth);
- :mod:`.scoring`: ``grasp-testbed score``, reading a results file and its sequence, and the
  regression check against a baseline;
- :mod:`.projection`: ``validate-projection``, the tracker's quadric hand against the renderer;
- :mod:`.analysis`: ``analyze-grasps``, trajectories and variability of a grasp set;
- :mod:`.study`: ``study``, a set file through a tracker: failure curves and breakdown points;
- :mod:`.inspector`: ``inspect`` and ``view``, the slider page of the tracker's hand model over the
  MuJoCo render and the sequence viewer (a local web app), and ``export-rerun``.
"""
