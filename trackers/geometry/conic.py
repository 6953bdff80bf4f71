"""Projection of quadrics to conics and the drawing of conics (report eqs. 3.17-3.60).

Image points are homogeneous 3-vectors; a conic ``C`` (3x3 symmetric) holds the points with
``x^T C x = 0``. Everything takes stacks of matrices (leading axes broadcast).

- :func:`conic_general` is (3.26) for any camera ``P = [A a]``; :func:`conic_normalised` is
  (3.28) for ``P = [I 0]`` (the quadric given in the camera frame, points in normalised image
  coordinates). The two agree up to scale for ``P = [I 0]``; for a calibrated camera
  ``P = K [R t]`` they are related by the homography ``K`` (3.27).
- :func:`contour_depth` is (3.29): the depth of the contour-generator point behind an
  outline point; :func:`tangent_line` and :func:`outline_normal` are (3.30).
- :func:`factorise` brings a conic to its centred, axis-aligned form (3.34-3.52);
  :func:`ellipse_points` draws an ellipse from it (3.53).
- :func:`line_pair` splits the degenerate conic of a cone or cylinder into its two lines,
  and :func:`clip_generator_line` finds where a contour-generator line leaves the slab of
  the truncating planes (3.58-3.60).

Numerical choices (the report leaves them open). The rotation of (3.45) is computed as
``theta = atan2(2b, a - c) / 2``, the same angle without the division that fails for
``b = 0``. The line pair is read off the eigen-decomposition of ``C``: for a rank-2 conic
with eigenvalues ``l1 > 0 > l2`` and eigenvectors ``e1``, ``e2``, ``C = l1 e1 e1^T + l2 e2 e2^T``
factors into the lines ``sqrt(l1) e1 +- sqrt(-l2) e2``; equal signs mean imaginary lines (a
cone or cylinder seen from inside its infinite extent: no outline of its own).
"""

from __future__ import annotations

import numpy as np

from .quadric import GeometryError


def _parts(Q):
    Q = np.asarray(Q, float)
    return Q[..., :3, :3], Q[..., :3, 3], Q[..., 3, 3]


def conic_general(Q, P) -> np.ndarray:
    """(3.26): the outline conic of quadric ``Q`` (world frame) in camera ``P = [A a]`` (3x4)."""
    P = np.asarray(P, float)
    A, a = P[..., :3, :3], P[..., :3, 3]
    Ai = np.linalg.inv(A)
    c = -np.einsum("...ij,...j->...i", Ai, a)  # the camera centre
    Q33, q, q44 = _parts(Q)
    Qc = np.einsum("...ij,...j->...i", Q33, c)
    k = np.einsum("...i,...i->...", c, Qc) + 2 * np.einsum("...i,...i->...", c, q) + q44
    outer = lambda u, v: u[..., :, None] * v[..., None, :]  # noqa: E731
    # 2 q c^T Q33 enters the quadratic form only through its symmetric part
    M = outer(Qc, Qc) + outer(q, Qc) + outer(Qc, q) + outer(q, q) - k[..., None, None] * Q33
    return np.swapaxes(Ai, -1, -2) @ M @ Ai


def conic_normalised(Q_cam) -> np.ndarray:
    """(3.28): C = q q^T - q44 Q33 for a quadric in the camera frame (P = [I 0])."""
    Q33, q, q44 = _parts(Q_cam)
    return q[..., :, None] * q[..., None, :] - q44[..., None, None] * Q33


def contour_depth(Q_cam, x) -> np.ndarray:
    """(3.29): depth ``lambda_0 = -q44 / (q^T x)`` of the contour-generator point seen at the
    normalised image point ``x`` (homogeneous, third coordinate 1) on the conic of
    ``Q_cam``; the point itself is ``lambda_0 x``. On the conic this equals the double root
    ``-x^T q / (x^T Q33 x)`` of (3.20)."""
    _, q, q44 = _parts(Q_cam)
    return -q44 / np.einsum("...i,...i->...", q, np.asarray(x, float))


def tangent_line(C, x) -> np.ndarray:
    """(3.30): the tangent line ``l = C x`` at a point ``x`` of the conic."""
    return np.einsum("...ij,...j->...i", C, np.asarray(x, float))


def outline_normal(C, x) -> np.ndarray:
    """Unit normal (..., 2) of the conic at ``x``, from its tangent line (3.30), pointing to
    the side where ``x^T C x`` grows. Which side that is depends on the conic's scale (for a
    solid seen from outside, (3.28) is positive inside its image); callers orient it."""
    l = tangent_line(C, x)
    n = l[..., :2]
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def factorise(C, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(3.34-3.52): ``D`` (..., 3, 3) diagonal and ``V`` (..., 3, 3) with ``x = V x_hat``
    mapping the centred, aligned conic ``x_hat^T D x_hat = 0`` onto ``C`` (so ``C`` equals
    ``V^-T D V^-1`` up to scale). Needs a central conic (``a' c' != 0``: ellipses and
    hyperbolas); raises :class:`GeometryError` otherwise (``check=False``: returns non-finite
    entries there instead, for callers that mask them)."""
    C = np.asarray(C, float)
    a, b, c = C[..., 0, 0], C[..., 0, 1], C[..., 1, 1]
    d, f, g = C[..., 0, 2], C[..., 1, 2], C[..., 2, 2]
    th = 0.5 * np.arctan2(2 * b, a - c)  # (3.45); with x = R x' of (3.37)
    ct, st = np.cos(th), np.sin(th)
    a1 = a * ct ** 2 + 2 * b * ct * st + c * st ** 2
    c1 = a * st ** 2 - 2 * b * ct * st + c * ct ** 2
    d1 = d * ct + f * st
    f1 = -d * st + f * ct
    scale = np.maximum(np.abs(a1), np.abs(c1))
    if check and np.any(np.minimum(np.abs(a1), np.abs(c1)) <= 1e-12 * scale):
        raise GeometryError("the conic is not central (a parabola or a pair of parallel lines)")
    with np.errstate(divide="ignore", invalid="ignore"):
        g2 = g - d1 ** 2 / a1 - f1 ** 2 / c1  # (3.50), as the constant of the centred form
        tx, ty = -d1 / a1, -f1 / c1
    zero = np.zeros_like(a)
    D = np.stack([np.stack([a1, zero, zero], -1), np.stack([zero, c1, zero], -1),
                  np.stack([zero, zero, g2], -1)], -2)
    one = np.ones_like(a)
    R = np.stack([np.stack([ct, -st, zero], -1), np.stack([st, ct, zero], -1), np.stack([zero, zero, one], -1)], -2)
    T = np.stack([np.stack([one, zero, tx], -1), np.stack([zero, one, ty], -1),
                  np.stack([zero, zero, one], -1)], -2)
    return D, R @ T


def ellipse_points(C, t, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Points (..., n, 3) of the ellipse ``C`` at parameters ``t`` (n,), and a validity mask
    (...,) false where ``C`` is not a real ellipse. (3.53): with ``D = diag(a', c', g'')`` the
    radii are ``sqrt(-g''/a')`` and ``sqrt(-g''/c')``."""
    D, V = factorise(C, check)
    a1, c1, g2 = D[..., 0, 0], D[..., 1, 1], D[..., 2, 2]
    ok = (a1 * c1 > 0) & (g2 * a1 < 0) & np.isfinite(V).all((-1, -2))
    ra = np.sqrt(np.where(ok, -g2 / a1, 0.0))
    rb = np.sqrt(np.where(ok, -g2 / c1, 0.0))
    t = np.asarray(t, float)
    xh = np.stack([ra[..., None] * np.cos(t), rb[..., None] * np.sin(t), np.ones(ra.shape + t.shape)], -1)
    x = np.einsum("...ij,...nj->...ni", V, xh)
    return x, ok


def line_pair(C) -> tuple[np.ndarray, np.ndarray]:
    """The two lines (..., 2, 3) of a rank-2 conic, and whether they are real (...,)."""
    C = np.asarray(C, float)
    w, E = np.linalg.eigh(C)  # ascending eigenvalues
    # the two of largest magnitude carry the conic; the third vanishes for rank 2
    order = np.argsort(-np.abs(w), axis=-1)
    w = np.take_along_axis(w, order, -1)
    E = np.take_along_axis(E, order[..., None, :], -1)
    l1, l2 = w[..., 0], w[..., 1]
    real = l1 * l2 < 0
    pos, neg = np.where(l1 > 0, l1, l2), np.where(l1 > 0, l2, l1)
    e_pos = np.where((l1 > 0)[..., None], E[..., :, 0], E[..., :, 1])
    e_neg = np.where((l1 > 0)[..., None], E[..., :, 1], E[..., :, 0])
    sp, sn = np.sqrt(np.abs(pos))[..., None], np.sqrt(np.abs(neg))[..., None]
    lines = np.stack([sp * e_pos + sn * e_neg, sp * e_pos - sn * e_neg], -2)
    return lines, real


def clip_generator_line(X1, X2, Pi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(3.58-3.60): the points ``X1 + mu X2`` (homogeneous 4-vectors) of the line through two
    contour-generator points where it crosses the plane pair ``Pi``; returns the two
    homogeneous points (..., 2, 4) and whether they are real (...,). Solving
    ``mu^2 X2^T Pi X2 + 2 mu X1^T Pi X2 + X1^T Pi X1 = 0`` (3.60)."""
    X1, X2 = np.asarray(X1, float), np.asarray(X2, float)
    a = np.einsum("...i,...ij,...j->...", X2, Pi, X2)
    b = np.einsum("...i,...ij,...j->...", X1, Pi, X2)
    c = np.einsum("...i,...ij,...j->...", X1, Pi, X1)
    disc = b * b - a * c
    real = (disc >= 0) & (np.abs(a) > 0)
    sq = np.sqrt(np.maximum(disc, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        mu = np.stack([(-b - sq) / a, (-b + sq) / a], -1)
    pts = X1[..., None, :] + mu[..., :, None] * X2[..., None, :]
    return pts, real


def ellipse_plane_crossings(Q_cam, C, plane) -> tuple[np.ndarray, np.ndarray]:
    """(3.54-3.57): the parameters ``t`` (..., 2) where the contour generator of ``Q_cam``
    (camera frame), drawn as ``x(t) = V [a cos t, b sin t, 1]`` by :func:`ellipse_points`,
    crosses ``plane`` (..., 4) ``= [n, -d]``, and whether it does (...,).

    The generator point behind ``x`` is ``[x, zeta]`` with the inverse depth
    ``zeta = -q^T x / q44`` of (3.29), so it lies on the plane when ``k . x = 0`` with
    ``k = n + q d / q44`` (3.57); with ``k' = V^T k`` that is
    ``a k'_1 cos t + b k'_2 sin t + k'_3 = 0`` (3.56), solved by the sine addition formula:
    ``t = phi +- arccos(-k'_3 / R)``, ``R = |(a k'_1, b k'_2)|``, ``phi = atan2(b k'_2, a k'_1)``."""
    _, q, q44 = _parts(Q_cam)
    plane = np.asarray(plane, float)
    n, d = plane[..., :3], -plane[..., 3]
    k = n + q * (d / q44)[..., None]
    D, V = factorise(C, check=False)
    a1, c1, g2 = D[..., 0, 0], D[..., 1, 1], D[..., 2, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        ra, rb = np.sqrt(-g2 / a1), np.sqrt(-g2 / c1)
    kp = np.einsum("...ji,...j->...i", V, k)
    u, w = ra * kp[..., 0], rb * kp[..., 1]
    R = np.hypot(u, w)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = -kp[..., 2] / R
    ok = np.isfinite(ratio) & (np.abs(ratio) <= 1)
    phi = np.arctan2(w, u)
    half = np.arccos(np.clip(ratio, -1, 1))
    return np.stack([phi - half, phi + half], -1), ok
