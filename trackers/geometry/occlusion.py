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


def visibility(Q, planes, centre, bound, X, valid, owner, ellipsoidal=None) -> np.ndarray:
    """(N, P) whether each valid sample is unoccluded by every other solid (step 4).

    ``Q`` (N, M, 4, 4) and ``planes`` (N, M, 2, 4) or None: the truncated solids in the camera
    frame; ``centre`` (N, M, 3) and ``bound`` (M,): their bounding spheres (pre-tests: the 2D
    box, and the sphere's near side in front of the sample); ``X`` (N, P, 3): the samples in
    the camera frame; ``owner`` (P,): the solid each sample belongs to (never tested against
    itself). ``ellipsoidal`` (M,) bool marks untruncated ellipsoids and spheres, tested by the
    closed form: with the camera outside (``C > 0``) and ``A > 0`` the ray meets such a
    solid in front of the sample exactly when ``B < 0``, ``B^2 >= A C`` and the near root
    ``C / (-B + sqrt(B^2 - A C))`` is below ``1 - tol``. Samples already hidden are not
    tested again."""
    M = Q.shape[1]
    ell = np.zeros(M, bool) if ellipsoidal is None else np.asarray(ellipsoidal, bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = X[..., 0] / X[..., 2]
        y = X[..., 1] / X[..., 2]
    z = X[..., 2]
    box = conservative_boxes(centre, bound)  # (N, M, 4)
    near = centre[..., 2] - bound[None, :]  # (N, M)
    visible = valid.copy()
    limit = 1.0 - OCCLUSION_REL_TOL
    for m in range(M):
        b = box[:, m]
        cand = visible & (owner[None, :] != m) & (z > near[:, m, None]) & (x >= b[:, None, 0]) & (x <= b[:, None, 2]) \
            & (y >= b[:, None, 1]) & (y <= b[:, None, 3])
        n_idx, p_idx = np.nonzero(cand)
        if not len(n_idx):
            continue
        d = X[n_idx, p_idx]
        dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
        Qm = Q[:, m]
        A = (Qm[n_idx, 0, 0] * dx * dx + Qm[n_idx, 1, 1] * dy * dy + Qm[n_idx, 2, 2] * dz * dz
             + 2 * (Qm[n_idx, 0, 1] * dx * dy + Qm[n_idx, 0, 2] * dx * dz + Qm[n_idx, 1, 2] * dy * dz))
        B = Qm[n_idx, 0, 3] * dx + Qm[n_idx, 1, 3] * dy + Qm[n_idx, 2, 3] * dz
        C = Qm[n_idx, 3, 3]
        if ell[m]:
            disc = B * B - A * C
            with np.errstate(divide="ignore", invalid="ignore"):
                t = C / (-B + np.sqrt(np.maximum(disc, 0.0)))
            hidden = (disc >= 0) & (B < 0) & (t < limit)
        else:
            P = planes[:, m] if planes is not None else None
            so = sd = None
            if P is not None:
                so = P[n_idx, :, 3]
                sd = P[n_idx, :, 0] * dx[:, None] + P[n_idx, :, 1] * dy[:, None] + P[n_idx, :, 2] * dz[:, None]
            hidden = qd.entry_from_coefficients(A, B, C, so, sd) < limit
        visible[n_idx[hidden], p_idx[hidden]] = False
    return visible
