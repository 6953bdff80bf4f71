"""Outlines of the quadric hand with self-occlusion (report sections 3.1.1.4-3.1.1.5).

For a camera and a stack of N poses, :func:`hand_outline` gives the contour samples of
every primitive of :class:`trackers.hand.model.QuadricHand`:

1. each quadric is moved into the camera frame (3.13) and projected to its conic in
   normalised image coordinates (3.28);
2. ellipses (spheres, ellipsoids) are factorised and sampled at equal parameter steps
   (3.34-3.53); the line pairs of cones and cylinders (3.58) are sampled between the points
   where each contour-generator line leaves the truncating slab (3.59-3.60); every sample
   is lifted to its 3D contour-generator point with the depth of (3.29);
3. each sample's normal comes from the tangent line ``l = C x`` (3.30), turned to point out
   of the primitive's image, then carried through the lens to pixels;
4. a sample is visible when no other primitive's solid lies on its viewing ray in front of
   it (ray-quadric entry depth, :func:`trackers.geometry.quadric.ray_entry`), tested only
   against primitives whose conservative 2D box (from their bounding spheres) contains the
   sample, the pre-test of section 3.1.1.5 (:mod:`trackers.geometry.occlusion`).

**Anchored samples** (``anchored=True``): where a sample's index must name the same part of
the outline at nearby poses (the edge measurement of the UKFs,
:mod:`trackers.hand.edge_measurement`, predicts each sample's displacement between the
reference pose and the sigma points), the parameter origin of every ellipse is the image
direction, at the primitive's centre, of its body's x axis (the digit's or the palm's long
axis), instead of the ellipse's principal axis; every line pair lists first the line on the
left of the image of its axis (end 0 to end 1) and runs from the end nearer axis end 0. The
principal axis's angle ``0.5 atan2(2b, a - c)`` jumps by pi where ``b`` changes sign with
``a < c``, which sends every sample of the ellipse to the opposite side: on the report's
white-background sequence at 1024x768, the palm's samples at a sigma point 150-160 px from
where the reference pose put them, read by the UKF as a residual of 160 px. The anchor
degenerates where the body's x axis points along the viewing ray (a digit pointing at the
camera), where its samples may turn about a small circle. The chamfer likelihood reads
positions alone and keeps the unanchored samples (which cost a little less and on which
pf-hand's figures were measured). Same points as a set: every anchored sample lies on the
same conic, at the parameter steps shifted by one angle.

Samples behind the camera, truncated away, or of a cone seen from inside its infinite
extent (imaginary line pair) are marked invalid. A camera inside any primitive's solid is
an error (:class:`trackers.geometry.quadric.GeometryError`), not NaN.

:func:`silhouette_mask` fills the hand's image by casting the ray of every pixel centre in
the outline's box against the solids.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from models.camera import Camera

from ..geometry import quadric as qd
from ..geometry.occlusion import conservative_boxes, visibility
from .model import QuadricHand

@dataclass(frozen=True)
class Outline:
    """Contour samples for N poses and P samples per pose (fixed by the model).

    uv_px (N, P, 2): pixels through the lens; normal_px (N, P, 2): unit outward normals in
    pixels; points_cam_m (N, P, 3): contour-generator points in the camera frame; depth_m
    (N, P): their z; valid (N, P); visible (N, P) (valid and unoccluded); primitive (P,) and
    body (P,): which primitive / body each sample belongs to."""

    uv_px: np.ndarray
    normal_px: np.ndarray
    points_cam_m: np.ndarray
    depth_m: np.ndarray
    valid: np.ndarray
    visible: np.ndarray
    primitive: np.ndarray
    body: np.ndarray


def _check_camera_outside(model: QuadricHand, Q, planes):
    # at the camera centre, the frame's origin (0, 0, 0, 1): X^T Q X = Q[3, 3] and each plane's value is its offset
    n, m = _first_inside(np.ascontiguousarray(Q, float), np.ascontiguousarray(planes, float))
    if n >= 0:
        raise qd.GeometryError(f"the camera is inside the hand's {model.names[m]} (pose {n}): no outline exists")


@njit(cache=True)
def _first_inside(Q, planes):
    """(pose, primitive) of the first solid that holds the camera centre (inside its quadric and
    on the inner side of both its planes), (-1, -1) without one."""
    for n in range(Q.shape[0]):
        for m in range(Q.shape[1]):
            if Q[n, m, 3, 3] < 0 and planes[n, m, 0, 3] >= 0 and planes[n, m, 1, 3] >= 0:
                return n, m
    return -1, -1


@njit(cache=True)
def _strictly_increasing(a):
    for k in range(1, len(a)):
        if a[k] <= a[k - 1]:
            return False
    return True


def contour_samples(model: QuadricHand, Q, planes, *, centre, axis_cam, subset=None, anchor=None):
    """Samples (N, P, 3) in the camera frame, their normalised normals (N, P, 2) and
    validity (N, P) for quadrics already in the camera frame (module docstring, steps 1-3).
    ``axis_cam`` (N, M, 2, 3): the axis ends of cones and cylinders in the camera frame, whose
    images pick the two points on each contour line that (3.58) starts from. ``subset``:
    sorted sample indices (of :func:`sample_owner`'s order) to compute alone (P = its length).
    ``anchor`` (N, M, 3): per pose and primitive a body-fixed direction in the camera frame at
    which every ellipse's samples start (module docstring, "Anchored samples"); None: at the
    ellipse's principal axis.

    Compiled (numba, :func:`_contour_kernel`): the formulas of :mod:`trackers.geometry.conic`
    written out per pose, primitive and sample; tests/test_hand_projection.py checks the
    kernel against those functions."""
    kinds, counts, starts, total = _sample_table(model)
    want = np.full(total, -1, np.int64)
    if subset is None:
        want[:] = np.arange(total)
        P = total
    else:
        want[subset] = np.arange(len(subset))
        P = len(subset)
    return _contour_kernel(np.ascontiguousarray(Q, float), np.ascontiguousarray(planes, float),
                           np.ascontiguousarray(centre, float), np.ascontiguousarray(axis_cam, float),
                           kinds, counts, starts, want, P, _ellipse_angles(model),
                           np.zeros((1, 1, 3)) if anchor is None else np.ascontiguousarray(anchor, float),
                           anchor is not None)


def _ellipse_angles(model: QuadricHand) -> np.ndarray:
    """(S, 2) cos and sin of every ellipse sample's parameter ``2 pi k / n`` in sample order
    (zeros at line samples), computed once per model: the kernel reads them instead of
    evaluating two trigonometric functions per pose and sample (the same values)."""
    cached = getattr(model, "_ellipse_angle_cache", None)
    if cached is None:
        kinds, counts, starts, total = _sample_table(model)
        cached = np.zeros((total, 2))
        for m in range(len(kinds)):
            if kinds[m] == 0:
                t = 2 * np.pi * np.arange(counts[m]) / counts[m]
                cached[starts[m]:starts[m] + counts[m]] = np.column_stack([np.cos(t), np.sin(t)])
        cached.flags.writeable = False
        model._ellipse_angle_cache = cached
    return cached


def _sample_table(model: QuadricHand):
    """Per primitive: kind (0 ellipse, 1 line pair), samples per curve, first sample index."""
    cached = getattr(model, "_sample_table_cache", None)
    if cached is None:
        kinds = np.array([0 if pr.kind in ("sphere", "ellipsoid") else 1 for pr in model.primitives], np.int64)
        counts = np.array([pr.samples for pr in model.primitives], np.int64)
        per = counts * np.where(kinds == 0, 1, 2)
        starts = np.concatenate([[0], np.cumsum(per)[:-1]]).astype(np.int64)
        cached = model._sample_table_cache = (kinds, counts, starts, int(per.sum()))
    return cached


@njit(cache=True)
def _contour_kernel(Q, planes, centre, axis_cam, kinds, counts, starts, want, P, trig, anchor, anchored):
    N, M = Q.shape[0], Q.shape[1]
    X = np.full((N, P, 3), np.nan)
    nrm = np.zeros((N, P, 2))
    ok = np.zeros((N, P), np.bool_)
    C = np.empty((3, 3))
    for n in range(N):
        for m in range(M):
            ns, s0 = counts[m], starts[m]
            span = ns if kinds[m] == 0 else 2 * ns
            anyw = False
            for k in range(span):
                if want[s0 + k] >= 0:
                    anyw = True
                    break
            if not anyw:
                continue
            Qm = Q[n, m]
            q0, q1, q2, q44 = Qm[0, 3], Qm[1, 3], Qm[2, 3], Qm[3, 3]
            for i in range(3):  # (3.28)
                for j in range(3):
                    C[i, j] = Qm[i, 3] * Qm[j, 3] - q44 * Qm[i, j]
            cz = max(centre[n, m, 2], 1e-9)
            cx, cy = centre[n, m, 0] / cz, centre[n, m, 1] / cz
            if kinds[m] == 0:
                # (3.34-3.53): rotate by theta, centre, radii
                a, b, c = C[0, 0], C[0, 1], C[1, 1]
                d, f, g = C[0, 2], C[1, 2], C[2, 2]
                th = 0.5 * np.arctan2(2 * b, a - c)
                ct, st = np.cos(th), np.sin(th)
                a1 = a * ct * ct + 2 * b * ct * st + c * st * st
                c1 = a * st * st - 2 * b * ct * st + c * ct * ct
                if a1 == 0.0 or c1 == 0.0:
                    continue
                d1 = d * ct + f * st
                f1 = -d * st + f * ct
                g2 = g - d1 * d1 / a1 - f1 * f1 / c1
                if not (a1 * c1 > 0 and g2 * a1 < 0):
                    continue
                ra, rb = np.sqrt(-g2 / a1), np.sqrt(-g2 / c1)
                ox, oy = d1 / a1, f1 / c1
                c0, s0p = 1.0, 0.0  # the parameter's origin: the principal axis (unanchored)
                if anchored:  # at the image direction of the body-fixed axis through the centre
                    ax, ay, az = anchor[n, m, 0], anchor[n, m, 1], anchor[n, m, 2]
                    dx, dy = ax * cz - centre[n, m, 0] * az, ay * cz - centre[n, m, 1] * az
                    ex, ey = (ct * dx + st * dy) / ra, (-st * dx + ct * dy) / rb
                    en_ = np.sqrt(ex * ex + ey * ey)
                    if en_ > 0:
                        c0, s0p = ex / en_, ey / en_
                for k in range(ns):
                    out = want[s0 + k]
                    if out < 0:
                        continue
                    ck, sk = trig[s0 + k, 0], trig[s0 + k, 1]
                    px = ra * (c0 * ck - s0p * sk) - ox
                    py = rb * (s0p * ck + c0 * sk) - oy
                    x0 = ct * px - st * py
                    x1 = st * px + ct * py
                    lam = -q44 / (q0 * x0 + q1 * x1 + q2)  # (3.29)
                    if not (lam > 0 and np.isfinite(lam)):
                        continue
                    X[n, out, 0], X[n, out, 1], X[n, out, 2] = lam * x0, lam * x1, lam
                    l0 = C[0, 0] * x0 + C[0, 1] * x1 + C[0, 2]  # (3.30)
                    l1 = C[1, 0] * x0 + C[1, 1] * x1 + C[1, 2]
                    ln = 1.0 / np.sqrt(l0 * l0 + l1 * l1)
                    l0, l1 = l0 * ln, l1 * ln
                    if l0 * (x0 - cx) + l1 * (x1 - cy) < 0:
                        l0, l1 = -l0, -l1
                    nrm[n, out, 0], nrm[n, out, 1] = l0, l1
                    ok[n, out] = True
            else:
                # (3.58): the line pair from the two eigenvalues of largest magnitude
                w, E = np.linalg.eigh(C)
                order = np.argsort(-np.abs(w))
                w0, w1 = w[order[0]], w[order[1]]
                if not (w0 * w1 < 0):
                    continue  # imaginary lines: seen from inside the infinite cone or cylinder
                if w0 > 0:
                    ep, en, lp, lnn = E[:, order[0]], E[:, order[1]], w0, w1
                else:
                    ep, en, lp, lnn = E[:, order[1]], E[:, order[0]], w1, w0
                sp, sn = np.sqrt(abs(lp)), np.sqrt(abs(lnn))
                p1, p2 = planes[n, m, 0], planes[n, m, 1]
                az0, az1 = axis_cam[n, m, 0, 2], axis_cam[n, m, 1, 2]
                ax0, ay0 = axis_cam[n, m, 0, 0] / az0, axis_cam[n, m, 0, 1] / az0
                ax1, ay1 = axis_cam[n, m, 1, 0] / az1, axis_cam[n, m, 1, 1] / az1
                first = 1.0  # the sign of the line written as the first of the pair
                if anchored:  # the line on the left of the axis (end 0 to end 1) first
                    L0, L1, L2 = sp * ep[0] + sn * en[0], sp * ep[1] + sn * en[1], sp * ep[2] + sn * en[2]
                    nn = L0 * L0 + L1 * L1
                    if nn > 0.0:
                        s_a = (L0 * ax0 + L1 * ay0 + L2) / nn
                        # the foot of axis end 0 on the line, relative to that end, across the axis
                        if (ax1 - ax0) * (-s_a * L1) - (ay1 - ay0) * (-s_a * L0) < 0:
                            first = -1.0
                for j in range(2):
                    sg = first if j == 0 else -first
                    L0, L1, L2 = sp * ep[0] + sg * sn * en[0], sp * ep[1] + sg * sn * en[1], sp * ep[2] + sg * sn * en[2]
                    nn = L0 * L0 + L1 * L1
                    if nn == 0.0:
                        continue
                    # two points on the line: the feet of the axis ends' images
                    s_a = (L0 * ax0 + L1 * ay0 + L2) / nn
                    s_b = (L0 * ax1 + L1 * ay1 + L2) / nn
                    u0, v0 = ax0 - s_a * L0, ay0 - s_a * L1
                    u1, v1 = ax1 - s_b * L0, ay1 - s_b * L1
                    la = -q44 / (q0 * u0 + q1 * v0 + q2)
                    lb = -q44 / (q0 * u1 + q1 * v1 + q2)
                    # the two points A1 = (la u0, la v0, la, 1), A2 = (lb u1, lb v1, lb, 1)
                    a10, a11, a12 = la * u0, la * v0, la
                    a20, a21, a22 = lb * u1, lb * v1, lb
                    # (3.60) with Pi = (p1 p2^T + p2 p1^T) / 2
                    d11 = p1[0] * a10 + p1[1] * a11 + p1[2] * a12 + p1[3]
                    d12 = p2[0] * a10 + p2[1] * a11 + p2[2] * a12 + p2[3]
                    d21 = p1[0] * a20 + p1[1] * a21 + p1[2] * a22 + p1[3]
                    d22 = p2[0] * a20 + p2[1] * a21 + p2[2] * a22 + p2[3]
                    qa = d21 * d22
                    qb = 0.5 * (d11 * d22 + d12 * d21)
                    qc = d11 * d12
                    disc = qb * qb - qa * qc
                    if not (disc >= 0 and qa != 0.0):
                        continue
                    sq = np.sqrt(disc)
                    mu_a, mu_b = (-qb - sq) / qa, (-qb + sq) / qa
                    # the clipped ends Ea, Eb = A1 + mu A2, dehomogenised
                    wa, wb = 1.0 + mu_a, 1.0 + mu_b
                    ea0, ea1, ea2 = (a10 + mu_a * a20) / wa, (a11 + mu_a * a21) / wa, (a12 + mu_a * a22) / wa
                    eb0, eb1, eb2 = (a10 + mu_b * a20) / wb, (a11 + mu_b * a21) / wb, (a12 + mu_b * a22) / wb
                    if anchored and ((ea0 - a10) ** 2 + (ea1 - a11) ** 2 + (ea2 - a12) ** 2
                                     > (eb0 - a10) ** 2 + (eb1 - a11) ** 2 + (eb2 - a12) ** 2):
                        # the samples run from the end nearer axis end 0's foot
                        ea0, ea1, ea2, eb0, eb1, eb2 = eb0, eb1, eb2, ea0, ea1, ea2
                    nx, ny = L0 / np.sqrt(nn), L1 / np.sqrt(nn)
                    for k in range(ns):
                        out = want[s0 + j * ns + k]
                        if out < 0:
                            continue
                        s = k / (ns - 1) if ns > 1 else 0.0
                        x0k, x1k, x2k = ea0 + s * (eb0 - ea0), ea1 + s * (eb1 - ea1), ea2 + s * (eb2 - ea2)
                        if not (x2k > 0 and np.isfinite(x0k) and np.isfinite(x1k) and np.isfinite(x2k)):
                            continue
                        X[n, out, 0], X[n, out, 1], X[n, out, 2] = x0k, x1k, x2k
                        mx, my = nx, ny
                        if mx * (x0k / x2k - cx) + my * (x1k / x2k - cy) < 0:
                            mx, my = -mx, -my
                        nrm[n, out, 0], nrm[n, out, 1] = mx, my
                        ok[n, out] = True
    return X, nrm, ok


def _axis_ends(model: QuadricHand) -> np.ndarray:
    """(M, 2, 4) the primitives' homogeneous axis ends in their bodies (zeros, which map to
    zeros, where a primitive has no axis); cached on the model."""
    cached = getattr(model, "_axis_ends_cache", None)
    if cached is None:
        ends = np.zeros((len(model.primitives), 2, 4))
        for m, pr in enumerate(model.primitives):
            if pr.axis_m is not None:
                ends[m, :, :3], ends[m, :, 3] = pr.axis_m, 1.0
        cached = model._axis_ends_cache = ends
    return cached


@njit(cache=True)
def _axis_in_camera(cam_from_body, body_of, ends):
    """(N, M, 2, 3) the axis ends (M, 2, 4) carried by their bodies' (N, B, 4, 4) poses."""
    N, M = cam_from_body.shape[0], ends.shape[0]
    out = np.empty((N, M, 2, 3))
    for n in range(N):
        for m in range(M):
            T = cam_from_body[n, body_of[m]]
            for k in range(2):
                e = ends[m, k]
                for i in range(3):
                    out[n, m, k, i] = T[i, 0] * e[0] + T[i, 1] * e[1] + T[i, 2] * e[2] + T[i, 3] * e[3]
    return out


def sample_owner(model: QuadricHand) -> np.ndarray:
    """(P,) the primitive of every sample, in :func:`contour_samples` order (cached on the
    model; read-only)."""
    cached = getattr(model, "_sample_owner_cache", None)
    if cached is None:
        per = [pr.samples if pr.kind in ("sphere", "ellipsoid") else 2 * pr.samples for pr in model.primitives]
        cached = model._sample_owner_cache = np.repeat(np.arange(len(per)), per)
        cached.flags.writeable = False
    return cached


def hand_outline(model: QuadricHand, camera: Camera, angles_rad, *, world_from_hand,
                 occlusion: bool = True, subset=None, bodies=None, placed=None, cam_from_body=None,
                 boxes=None, anchored: bool = False) -> Outline:
    """Contour samples with normals, depths and visibility for N poses (module docstring).
    ``angles_rad`` (N, 20) or (20,), ``world_from_hand`` (N, 4, 4) or (4, 4).
    ``occlusion=False`` skips the occlusion test (``visible`` is then ``valid``): for
    sigma points whose samples are read at indices chosen on the mean pose; ``subset``
    (sorted sample indices) computes those samples alone, in that order (then
    ``primitive``/``body`` are the subset's); ``bodies``: the poses' world_from_body
    (N, 16, 4, 4) where the caller has them (several cameras, one kinematics), ``placed``
    :meth:`QuadricHand.placed` of them in this camera likewise, and ``cam_from_body``
    (``camera.cam_from_world @ bodies``) too, and ``boxes`` the placed primitives'
    :func:`trackers.geometry.occlusion.conservative_boxes`. ``anchored``: the samples anchored
    to the primitives' bodies (module docstring, "Anchored samples"), for measurements that
    compare a sample's position between poses."""
    if cam_from_body is None:
        if bodies is None:
            bodies = model.body_poses(angles_rad, world_from_hand)  # (N, 16, 4, 4)
        cam_from_body = camera.cam_from_world @ bodies
    Q, planes, centre = placed if placed is not None else model.placed(cam_from_body)
    _check_camera_outside(model, Q, planes)
    ends = _axis_ends(model)  # axis ends of cones and cylinders, camera frame (zeros for the others)
    axis_cam = _axis_in_camera(np.ascontiguousarray(cam_from_body), model.body_of.astype(np.int64), ends)
    if subset is not None:
        subset = np.asarray(subset, np.int64)
        if not _strictly_increasing(subset):
            raise ValueError("subset: sample indices must be strictly increasing")
    anchor = np.asarray(cam_from_body)[..., :3, 0][:, model.body_of] if anchored else None
    X, n2, valid = contour_samples(model, Q, planes, centre=centre, axis_cam=axis_cam, subset=subset, anchor=anchor)
    owner = sample_owner(model) if subset is None else sample_owner(model)[subset]
    vis = (visibility(Q, planes, centre, bound=model.bound_m, X=X, valid=valid, owner=owner, ellipsoidal=model.ellipsoidal,
                      groups=model.groups, boxes=boxes) if occlusion else valid)
    uv, npx = _lens_kernel(X, n2, np.ascontiguousarray(camera.K, float), np.asarray(camera.dist, float),
                           float(camera.max_radius) if camera.has_distortion else np.inf, bool(camera.has_distortion))
    w, h = camera.size_px
    # inside the image (NaN and infinite pixels fail these comparisons, so they are left out too)
    inside = (uv[..., 0] >= -0.5) & (uv[..., 0] < w - 0.5) & (uv[..., 1] >= -0.5) & (uv[..., 1] < h - 0.5)
    valid = valid & inside
    return Outline(uv, npx, X, X[..., 2], valid, vis & valid, owner, model.body_of[owner])


@njit(cache=True)
def distort_point(x, y, dist):
    """The lens model of :meth:`models.camera.Camera.distort_normalized` (``dist`` ``k1 k2
    p1 p2 k3``) on one ideal normalised point, compiled: ``(x_d, y_d)``."""
    k1, k2, p1, p2, k3 = dist[0], dist[1], dist[2], dist[3], dist[4]
    r2 = x * x + y * y
    rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    return x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y


@njit(cache=True)
def _lens_kernel(X, n2, K, dist, max_radius, distorted):
    """Pixels (N, P, 2) and unit pixel normals (N, P, 2) of camera-frame samples ``X`` with
    normalised-image normals ``n2``: :meth:`models.camera.Camera.lens_to_pixels` per sample,
    and the normal carried through the lens by its Jacobian (the tangent mapped by
    ``K J_lens``, turned back to a normal on the side where ``K J_lens n`` points). NaN where
    the sample is not a point in front of the camera or lies beyond the lens's
    ``max_radius``. Checked against the NumPy camera model in tests/test_hand_projection.py."""
    N, P = X.shape[0], X.shape[1]
    uv = np.full((N, P, 2), np.nan)
    npx = np.full((N, P, 2), np.nan)
    k1, k2, p1, p2, k3 = dist[0], dist[1], dist[2], dist[3], dist[4]
    fx, s, cx, fy, cy = K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]
    for n in range(N):
        for p in range(P):
            z = X[n, p, 2]
            if not (z == z) or z == 0.0:
                continue
            x, y = X[n, p, 0] / z, X[n, p, 1] / z
            if distorted:
                if x * x + y * y > max_radius * max_radius:
                    continue
                r2 = x * x + y * y
                rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
                drad = k1 + r2 * (2 * k2 + 3 * k3 * r2)
                xd, yd = distort_point(x, y, dist)
                a = rad + 2 * x * x * drad + 2 * p1 * y + 6 * p2 * x  # d xd / dx
                b = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y  # d xd / dy = d yd / dx
                d = rad + 2 * y * y * drad + 6 * p1 * y + 2 * p2 * x  # d yd / dy
                c = b
            else:
                xd, yd, a, b, c, d = x, y, 1.0, 0.0, 0.0, 1.0
            uv[n, p, 0] = fx * xd + s * yd + cx
            uv[n, p, 1] = fy * yd + cy
            nx, ny = n2[n, p, 0], n2[n, p, 1]
            tx, ty = -ny, nx
            # J = [[fx, s], [0, fy]] @ [[a, b], [c, d]]
            j00, j01, j10, j11 = fx * a + s * c, fx * b + s * d, fy * c, fy * d
            dtu, dtv = j00 * tx + j01 * ty, j10 * tx + j11 * ty  # the tangent in pixels
            onu, onv = j00 * nx + j01 * ny, j10 * nx + j11 * ny  # the outward normal's image
            mx, my = dtv, -dtu
            if mx * onu + my * onv < 0:
                mx, my = -mx, -my
            L = mx * mx + my * my
            if L > 0:
                L = 1.0 / np.sqrt(L)
                npx[n, p, 0], npx[n, p, 1] = mx * L, my * L
    return uv, npx


def silhouette_mask(model: QuadricHand, camera: Camera, angles_rad, *, world_from_hand, margin_px: int = 2,
                    outline: Outline | None = None) -> np.ndarray:
    """The hand's filled image (H, W) bool for one pose: a pixel is set when the ray through
    its centre meets any primitive's truncated solid (the renderer's rule: a pixel shows a
    surface that covers its centre). Rays are cast inside the box of the outline samples
    (plus ``margin_px``; ``outline``: the pose's outline if the caller has it) and, per
    primitive, only inside its conservative box."""
    o = outline if outline is not None else hand_outline(model, camera, angles_rad, world_from_hand=world_from_hand, occlusion=False)
    w, h = camera.size_px
    mask = np.zeros((h, w), bool)
    uv = o.uv_px[0][o.valid[0]]
    if not len(uv):
        return mask
    u0, v0 = np.maximum(np.floor(uv.min(0)).astype(int) - margin_px, 0)
    u1, v1 = np.minimum(np.ceil(uv.max(0)).astype(int) + margin_px, [w - 1, h - 1])
    uu, vv = np.meshgrid(np.arange(u0, u1 + 1), np.arange(v0, v1 + 1))
    x = camera.rays_from_pixels(np.stack([uu, vv], -1).astype(float))  # (h', w', 2)
    d = np.concatenate([x, np.ones(x.shape[:-1] + (1,))], -1)
    bodies = model.body_poses(angles_rad, world_from_hand)
    Q, planes, centre = model.placed(camera.cam_from_world @ bodies)
    box = conservative_boxes(centre, model.bound_m)[0]
    hit = np.zeros(x.shape[:-1], bool)
    for m in range(len(model.primitives)):
        b = box[m]
        sel = ~hit & (x[..., 0] >= b[0]) & (x[..., 0] <= b[2]) & (x[..., 1] >= b[1]) & (x[..., 1] <= b[3])
        if sel.any():
            t = qd.ray_entry(Q[0, m], planes[0, m], np.zeros(3), direction=d[sel])
            hit[sel] = np.isfinite(t)
    mask[v0:v1 + 1, u0:u1 + 1] = hit
    return mask
