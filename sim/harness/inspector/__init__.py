"""``grasp-testbed inspect`` and ``grasp-testbed view``: the report's slider GUI of the hand
model (GRASP D3 report section 3.1.1.6) and a sequence viewer, as one local web app.

- :mod:`.live`: a state (pose, camera, model shape) -> the MuJoCo render, the tracker's quadric
  outline over it and the validate-projection figures;
- :mod:`.sequence`: a dataset folder (and a tracker's results) -> frames with the truth and the
  estimate drawn, and the per-frame error;
- :mod:`.app`: the Starlette app serving both pages (``static/``) and the port check;
- :mod:`.rerun_export`: a sequence as a Rerun recording (``.rrd``).

It lives in the harness because it holds both sides: the tracker's quadric model and the
renderer's (and a sequence's) ground truth.
"""
