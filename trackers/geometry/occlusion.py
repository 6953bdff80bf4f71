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
from numba import njit

from . import quadric as qd

#: A sample is occluded when another solid's entry along its ray is nearer by this fraction.
OCCLUSION_REL_TOL = 1e-4


def conservative_boxes(centre, bound):
    """2D boxes (N, M, 4) ``[x0, y0, x1, y1]`` in normalised coordinates that contain the
    image of each bounding sphere (centre (N, M, 3) in the camera frame, radius (M,)):
    for ``|P - c| <= r`` and ``c_z > r``, ``|P_x/P_z - c_x/c_z| <= r (c_z + |c_x|) / ((c_z - r) c_z)``.
    Spheres reaching behind the camera get an unbounded box. Compiled (numba), element by
    element."""
    centre = np.asarray(centre, float)
    lead = centre.shape[:-1]
    c = np.ascontiguousarray(centre.reshape(-1, centre.shape[-2], 3))
    return _boxes_kernel(c, np.ascontiguousarray(bound, float)).reshape(lead + (4,))


@njit(cache=True)
def _boxes_kernel(centre, bound):
    N, M = centre.shape[0], centre.shape[1]
    out = np.empty((N, M, 4))
    for n in range(N):
        for m in range(M):
            cx, cy, cz, r = centre[n, m, 0], centre[n, m, 1], centre[n, m, 2], bound[m]
            if cz > r:
                hx = r * (cz + abs(cx)) / ((cz - r) * cz)
                hy = r * (cz + abs(cy)) / ((cz - r) * cz)
                x, y = cx / cz, cy / cz
            else:
                hx, hy, x, y = np.inf, np.inf, 0.0, 0.0
            out[n, m, 0], out[n, m, 1], out[n, m, 2], out[n, m, 3] = x - hx, y - hy, x + hx, y + hy
    return out


def visibility(Q, planes, centre, *, bound, X, valid, owner, ellipsoidal=None, groups=None, boxes=None) -> np.ndarray:
    """(N, P) whether each valid sample is unoccluded by every other solid (step 4).

    ``Q`` (N, M, 4, 4) and ``planes`` (N, M, 2, 4) or None: the truncated solids in the camera
    frame; ``centre`` (N, M, 3) and ``bound`` (M,): their bounding spheres (pre-tests: the 2D
    box, and the sphere's near side in front of the sample); ``X`` (N, P, 3): the samples in
    the camera frame; ``owner`` (P,): the solid each sample belongs to (never tested against
    itself). ``ellipsoidal`` (M,) bool marks untruncated ellipsoids and spheres, tested by the
    closed form: with the camera outside (``C > 0``) and ``A > 0`` the ray meets such a
    solid in front of the sample exactly when ``B < 0``, ``B^2 >= A C`` and the near root
    ``C / (-B + sqrt(B^2 - A C))`` is below ``1 - tol``; the others by
    :func:`trackers.geometry.quadric.entry_scalar`. A sample's tests stop at its first
    occluder. ``groups`` (M,) int: a group per solid (the hand's palm and each digit); the
    pre-tests are made first for a group's union box and nearest point, then for its
    solids, so a sample far from a digit skips the digit's solids at once (the result is the
    same as without groups: a solid is tested exactly when it passes its own pre-tests).
    Compiled with numba; the loops are over poses, samples, groups and solids. ``boxes``:
    :func:`conservative_boxes` of ``centre`` and ``bound`` where the caller has them."""
    N, M = Q.shape[:2]
    ell = np.zeros(M, bool) if ellipsoidal is None else np.asarray(ellipsoidal, bool)
    box = conservative_boxes(centre, bound) if boxes is None else np.ascontiguousarray(boxes, float)  # (N, M, 4)
    near = centre[..., 2] - np.asarray(bound, float)[None, :]  # (N, M)
    members, start = _group_table(np.zeros(M, np.int64) if groups is None else np.asarray(groups, np.int64))
    gbox, gnear = _group_boxes(box, near, members, start)
    P = np.full((N, M, 2, 4), np.nan) if planes is None else np.ascontiguousarray(planes, float)
    return _visibility_kernel(np.ascontiguousarray(Q, float), P, box, near,
                              ell, np.ascontiguousarray(X, float), np.ascontiguousarray(valid, bool),
                              np.ascontiguousarray(owner, np.int64), 1.0 - OCCLUSION_REL_TOL,
                              gbox, gnear, members, start)


_GROUP_TABLES: dict = {}


def _group_table(g) -> tuple[np.ndarray, np.ndarray]:
    """The solids sorted by group (stable) and each group's first position in that order,
    (G + 1,) offsets; kept per distinct ``groups`` array (a model has one)."""
    key = g.tobytes()
    table = _GROUP_TABLES.get(key)
    if table is None:
        members = np.argsort(g, kind="stable").astype(np.int64)
        start = np.searchsorted(g[members], np.arange(g.max() + 2)).astype(np.int64)
        members.flags.writeable = start.flags.writeable = False
        table = _GROUP_TABLES[key] = (members, start)
    return table


@njit(cache=True)
def _group_boxes(box, near, members, start):
    """Per pose and group, the union of its solids' boxes and their nearest bounding-sphere
    depth."""
    N, G = box.shape[0], len(start) - 1
    gbox = np.empty((N, G, 4))
    gnear = np.empty((N, G))
    for n in range(N):
        for gi in range(G):
            x0, y0, x1, y1, z = np.inf, np.inf, -np.inf, -np.inf, np.inf
            for j in range(start[gi], start[gi + 1]):
                m = members[j]
                x0, y0 = min(x0, box[n, m, 0]), min(y0, box[n, m, 1])
                x1, y1 = max(x1, box[n, m, 2]), max(y1, box[n, m, 3])
                z = min(z, near[n, m])
            gbox[n, gi, 0], gbox[n, gi, 1], gbox[n, gi, 2], gbox[n, gi, 3] = x0, y0, x1, y1
            gnear[n, gi] = z
    return gbox, gnear


@njit(cache=True)
def _visibility_kernel(Q, planes, box, near, ell, X, valid, owner, limit, gbox, gnear, members, start):
    # every array is indexed element by element (no per-solid views): a third faster under numba
    N, P = valid.shape
    G = len(start) - 1
    visible = np.zeros((N, P), np.bool_)
    for n in range(N):
        for p in range(P):
            if not valid[n, p]:
                continue
            dx, dy, dz = X[n, p, 0], X[n, p, 1], X[n, p, 2]
            x, y = dx / dz, dy / dz
            own = owner[p]
            vis = True
            for gi in range(G):
                if dz <= gnear[n, gi] or x < gbox[n, gi, 0] or x > gbox[n, gi, 2] or y < gbox[n, gi, 1] or y > gbox[n, gi, 3]:
                    continue
                for j in range(start[gi], start[gi + 1]):
                    m = members[j]
                    if m == own or dz <= near[n, m]:
                        continue
                    if x < box[n, m, 0] or x > box[n, m, 2] or y < box[n, m, 1] or y > box[n, m, 3]:
                        continue
                    A = (Q[n, m, 0, 0] * dx * dx + Q[n, m, 1, 1] * dy * dy + Q[n, m, 2, 2] * dz * dz
                         + 2 * (Q[n, m, 0, 1] * dx * dy + Q[n, m, 0, 2] * dx * dz + Q[n, m, 1, 2] * dy * dz))
                    B = Q[n, m, 0, 3] * dx + Q[n, m, 1, 3] * dy + Q[n, m, 2, 3] * dz
                    C = Q[n, m, 3, 3]
                    if ell[m]:
                        disc = B * B - A * C
                        if disc >= 0 and B < 0 and C / (-B + np.sqrt(disc)) < limit:
                            vis = False
                            break
                    elif C > 0 and B * B < A * C:
                        continue  # the line misses the quadric (entry_scalar's answer, without its divisions)
                    else:
                        so0, so1 = planes[n, m, 0, 3], planes[n, m, 1, 3]
                        sd0 = planes[n, m, 0, 0] * dx + planes[n, m, 0, 1] * dy + planes[n, m, 0, 2] * dz
                        sd1 = planes[n, m, 1, 0] * dx + planes[n, m, 1, 1] * dy + planes[n, m, 1, 2] * dz
                        if qd.entry_scalar(A, B, C, so0, sd0, so1, sd1) < limit:
                            vis = False
                            break
                if not vis:
                    break
            visible[n, p] = vis
    return visible
