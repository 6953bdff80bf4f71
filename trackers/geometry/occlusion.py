"""Self-occlusion of contour samples among truncated solids (report section 3.1.1.5).

A sample is visible when no other solid lies on its viewing ray in front of it: the ray
from the camera centre (the origin of the camera frame) through the sample enters every
other solid later than the sample, or never (:func:`trackers.geometry.quadric.ray_entry`).
"In front" allows :data:`OCCLUSION_REL_TOL` of the depth, far below a pixel, so that a
sphere and the cone tangent to it do not hide each other's outline where they meet. To save
work, a sample is tested only against solids whose conservative 2D box contains it (the
report's bounding-box pre-test), boxes made from bounding spheres.
"""

from __future__ import annotations

import numpy as np

from . import quadric as qd

#: A sample is occluded when another solid's entry along its ray is nearer by this fraction.
OCCLUSION_REL_TOL = 1e-4


def conservative_boxes(centre, bound):
    """2D boxes (N, M, 4) ``[x0, y0, x1, y1]`` in normalised coordinates that contain the
    image of each bounding sphere (centre (N, M, 3) in the camera frame, radius (M,)):
    for ``|P - c| <= r`` and ``c_z > r``, ``|P_x/P_z - c_x/c_z| <= r (c_z + |c_x|) / ((c_z - r) c_z)``.
    Spheres reaching behind the camera get an unbounded box."""
    cz = centre[..., 2]
    r = bound[None, :]
    front = cz > r
    with np.errstate(divide="ignore", invalid="ignore"):
        hx = np.where(front, r * (cz + np.abs(centre[..., 0])) / ((cz - r) * cz), np.inf)
        hy = np.where(front, r * (cz + np.abs(centre[..., 1])) / ((cz - r) * cz), np.inf)
        cx, cy = centre[..., 0] / cz, centre[..., 1] / cz
    cx, cy = np.where(front, cx, 0.0), np.where(front, cy, 0.0)
    return np.stack([cx - hx, cy - hy, cx + hx, cy + hy], -1)


def visibility(Q, planes, centre, bound, X, valid, owner) -> np.ndarray:
    """(N, P) whether each valid sample is unoccluded by every other solid (step 4).

    ``Q`` (N, M, 4, 4) and ``planes`` (N, M, 2, 4): the truncated solids in the camera frame;
    ``centre`` (N, M, 3) and ``bound`` (M,): their bounding spheres (for the 2D box pre-test);
    ``X`` (N, P, 3): the samples in the camera frame; ``owner`` (P,): the solid each sample
    belongs to (never tested against itself)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        x = X[..., :2] / X[..., 2:3]
    box = conservative_boxes(centre, bound)  # (N, M, 4)
    visible = valid.copy()
    M = Q.shape[1]
    for m in range(M):
        b = box[:, m]
        cand = valid & (owner[None, :] != m) & (x[..., 0] >= b[:, None, 0]) & (x[..., 0] <= b[:, None, 2]) \
            & (x[..., 1] >= b[:, None, 1]) & (x[..., 1] <= b[:, None, 3])
        n_idx, p_idx = np.nonzero(cand)
        if not len(n_idx):
            continue
        t = qd.ray_entry(Q[n_idx, m], planes[n_idx, m], np.zeros(3), X[n_idx, p_idx])
        hidden = t < 1.0 - OCCLUSION_REL_TOL
        visible[n_idx[hidden], p_idx[hidden]] = False
    return visible
