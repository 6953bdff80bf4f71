"""The trackers of the GRASP D3 report.

A tracker sees only what a real stereo camera gives (images, calibration, timestamps) and a
declared ``init``; it never imports :mod:`sim` nor reads ground-truth files
(tests/test_architecture.py enforces the import rule).
"""
