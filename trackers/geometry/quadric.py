"""Quadrics as 4x4 symmetric matrices (report section 3.1.1.2, eqs. 3.1-3.16).

A point ``X = [x, y, z, 1]`` lies on quadric ``Q`` when ``X^T Q X = 0`` (3.1). Sign
convention: every constructor here makes ``X^T Q X < 0`` *inside* the solid (the ellipsoid
of (3.4) has ``-1`` in its corner; the cone of (3.6) is negative inside both nappes; the
cylinder of (3.8) inside its tube), so a solid is ``{X : X^T Q X <= 0}``.

Truncation (3.15-3.16). A pair of planes ``pi_1, pi_2`` is ``Pi = (pi_1 pi_2^T + pi_2 pi_1^T) / 2``
(3.9-3.10, halved so that ``X^T Pi X = (pi_1 . X)(pi_2 . X)``). :func:`slab` orients both
planes' normals inwards, so ``X^T Pi X >= 0`` exactly between them, as (3.16) writes it. A
truncated solid is ``{X^T Q X <= 0 and X^T Pi X >= 0}``; :func:`ray_entry` keeps the two planes
apart (a slab) to intersect rays with it.

Transforms (3.11-3.13): a quadric moved by the rigid (or any invertible) ``H`` (points
``X' = H X``) is ``Q' = H^-T Q H^-1``; a plane moves as ``pi' = H^-T pi``. Every function takes
stacks of matrices (leading axes broadcast), so a whole particle set moves at once.
"""

from __future__ import annotations

import numpy as np
from numba import njit, vectorize


class GeometryError(ValueError):
    """A geometric request that has no answer (a camera inside a solid, a degenerate shape)."""


def ellipsoid(a: float, b: float, c: float) -> np.ndarray:
    """x^2/a^2 + y^2/b^2 + z^2/c^2 = 1 (3.3-3.4)."""
    return np.diag([1 / a ** 2, 1 / b ** 2, 1 / c ** 2, -1.0])


def sphere(r: float) -> np.ndarray:
    return ellipsoid(r, r, r)


def cone_y(a: float, b: float, c: float) -> np.ndarray:
    """x^2/a^2 - y^2/b^2 + z^2/c^2 = 0, apex at the origin, axis y (3.5-3.6): rank 3."""
    return np.diag([1 / a ** 2, -1 / b ** 2, 1 / c ** 2, 0.0])


def cylinder_y(a: float, b: float) -> np.ndarray:
    """x^2/a^2 + z^2/b^2 = 1, axis y (3.7-3.8): rank 3."""
    return np.diag([1 / a ** 2, 0.0, 1 / b ** 2, -1.0])


def plane_pair(pi1, pi2) -> np.ndarray:
    """(pi_1 pi_2^T + pi_2 pi_1^T) / 2: rank 2 (3.9-3.10; halved, see the module docstring)."""
    p1, p2 = np.asarray(pi1, float), np.asarray(pi2, float)
    return (p1[..., :, None] * p2[..., None, :] + p2[..., :, None] * p1[..., None, :]) / 2


def slab(axis: int, lo: float, hi: float) -> np.ndarray:
    """The two planes (2, 4) bounding ``lo <= X[axis] <= hi``, normals inwards."""
    p1, p2 = np.zeros(4), np.zeros(4)
    p1[axis], p1[3] = 1.0, -lo
    p2[axis], p2[3] = -1.0, hi
    return np.stack([p1, p2])


def transform(Q, H) -> np.ndarray:
    """Q' = H^-T Q H^-1 (3.13): the quadric after the points move by ``H`` (..., 4, 4)."""
    Hi = np.linalg.inv(np.asarray(H, float))
    return np.swapaxes(Hi, -1, -2) @ np.asarray(Q, float) @ Hi


def transform_planes(planes, H) -> np.ndarray:
    """Planes (..., k, 4) after the points move by ``H`` (..., 4, 4): pi' = H^-T pi."""
    Hi = np.linalg.inv(np.asarray(H, float))
    return np.einsum("...ji,...kj->...ki", Hi, np.asarray(planes, float))


def quadric_value(Q, X) -> np.ndarray:
    """X^T Q X for points X (..., 3) or homogeneous (..., 4)."""
    X = np.asarray(X, float)
    if X.shape[-1] == 3:
        X = np.concatenate([X, np.ones(X.shape[:-1] + (1,))], -1)
    return np.einsum("...i,...ij,...j->...", X, Q, X)


def in_slab(planes, X, tol: float = 0.0) -> np.ndarray:
    """Whether points X (..., 3) lie between the slab's planes (..., 2, 4), within ``tol`` (m
    for unit normals)."""
    X = np.asarray(X, float)
    Xh = np.concatenate([X, np.ones(X.shape[:-1] + (1,))], -1)
    s = np.einsum("...ki,...i->...k", planes, Xh)
    return (s >= -tol).all(-1)


def ray_entry(Q, planes, origin, *, direction) -> np.ndarray:
    """Where rays ``origin + t direction`` (t >= 0) first enter the truncated solid
    ``{X^T Q X <= 0} and slab``; ``inf`` where they miss it. Broadcasts over leading axes:
    ``Q`` (..., 4, 4), ``planes`` (..., 2, 4) or None, ``origin`` and ``direction`` (..., 3).

    The quadric's inside along the ray is where ``A t^2 + 2 B t + C <= 0`` (3.20 with the ray
    written from its origin): one interval between the roots when ``A > 0``, the two outer
    rays when ``A < 0``, everything or nothing when there are no real roots, a half-line
    when ``A`` vanishes. Each piece is cut to ``t >= 0`` and to the slab; the entry is the
    smallest ``t`` left. A ray starting inside the solid enters at ``t = 0``."""
    Q = np.asarray(Q, float)
    o = np.asarray(origin, float)
    d = np.asarray(direction, float)
    oh = np.concatenate([o, np.ones(o.shape[:-1] + (1,))], -1)
    dh = np.concatenate([d, np.zeros(d.shape[:-1] + (1,))], -1)
    Qd = np.einsum("...ij,...j->...i", Q, dh)
    A = np.einsum("...i,...i->...", dh, Qd)
    B = np.einsum("...i,...i->...", oh, Qd)
    C = np.einsum("...i,...ij,...j->...", oh, Q, oh)
    so = sd = None
    if planes is not None:
        P = np.asarray(planes, float)
        so = np.einsum("...ki,...i->...k", P, oh)
        sd = np.einsum("...ki,...i->...k", P, dh)
    return entry_from_coefficients(A, B, C, so=so, sd=sd)


@njit(cache=True)
def entry_scalar(A, B, C, so0, sd0, so1, sd1, eps=1e-12):
    """One ray's entry (see :func:`ray_entry`) from its coefficients: the quadric along the
    ray is ``A t^2 + 2 B t + C``, the slab's planes ``so_k + t sd_k`` (NaN ``so0``: no slab).
    Compiled (numba): the occlusion test calls it for every sample and solid."""
    lo, hi = 0.0, np.inf
    if not np.isnan(so0):
        for so, sd in ((so0, sd0), (so1, sd1)):  # so + t sd >= 0
            if sd > eps:
                lo = max(lo, -so / sd)
            elif sd < -eps:
                hi = min(hi, -so / sd)
            elif so < 0:
                return np.inf
    if lo > hi:
        return np.inf
    scale = max(abs(A), abs(B), abs(C)) + 1e-300
    a, b, c = A / scale, B / scale, C / scale
    best = np.inf
    if abs(a) > 1e-12:
        disc = b * b - a * c
        if disc >= 0:
            sq = np.sqrt(disc)
            qq = -(b + (sq if b >= 0 else -sq))
            r1 = qq / a
            r2 = c / qq if qq != 0 else r1
            rmin, rmax = min(r1, r2), max(r1, r2)
            if a > 0:  # between the roots
                l, h = max(lo, rmin), min(hi, rmax)
                if l <= h:
                    best = l
            else:  # outside the roots
                if lo <= min(hi, rmin):
                    best = lo
                else:
                    l = max(lo, rmax)
                    if l <= hi:
                        best = l
        elif a < 0:  # inside everywhere along the line
            best = lo
    elif b > 0:  # 2 b t + c <= 0: t <= -c / 2b
        if lo <= min(hi, -c / (2 * b)):
            best = lo
    elif b < 0:  # t >= -c / 2b
        l = max(lo, -c / (2 * b))
        if l <= hi:
            best = l
    elif c <= 0:
        best = lo
    return best


_entry_ufunc = vectorize(["float64(float64, float64, float64, float64, float64, float64, float64)"],
                         cache=True)(lambda A, B, C, so0, sd0, so1, sd1: entry_scalar(A, B, C, so0, sd0, so1, sd1))


def entry_from_coefficients(A, B, C, *, so=None, sd=None) -> np.ndarray:
    """:func:`ray_entry` from the rays' coefficients (arrays; ``so``, ``sd`` (..., 2) or None):
    :func:`entry_scalar` element-wise."""
    A, B, C = (np.asarray(v, float) for v in (A, B, C))
    if so is None:
        nan = np.full(np.broadcast(A, B, C).shape, np.nan)
        return _entry_ufunc(A, B, C, nan, nan, nan, nan)
    so, sd = np.asarray(so, float), np.asarray(sd, float)
    return _entry_ufunc(A, B, C, so[..., 0], sd[..., 0], so[..., 1], sd[..., 1])
