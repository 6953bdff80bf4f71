"""Dynamic-programming matching of sampled contours (GRASP D3 report section 2.2): closed
against closed, and open against closed (the part of the closed contour that fits best),
with the point correspondences.

A variant of the cyclic elastic matching of Schmidt, Farin and Cremers (2007; the report's
[SFC07]), the choices made here:

- **Costs**: ``C[i, j]`` the distance of sample i of the first contour to sample j of the
  second (the descriptor distance, 0..1; any cost matrix can be given, e.g. the inner-distance
  shape context's).
- **Elastic path**: monotone along both contours with three moves: a match (i+1, j+1) weighing
  ``2 C``, and a step along one contour only, (i+1, j) or (i, j+1), weighing ``C + gap``
  (``gap`` 0.1: a sample left without its own partner is as costly as a poor match). The
  distance is the path's weight divided by ``m + n`` (for a match-only path between identical
  contours it is 0; it does not grow with the number of samples).
- **Closed against closed**: the second contour's starting sample is free (cyclic); every
  start is tried on a coarse grid (every ``stride``-th, 4) and the best few (3) are refined
  over their neighbours (the exact cyclic search is ``stride`` times slower for the same
  answer on the test shapes). Both contours run counter-clockwise (no mirror matching).
- **Open against closed**: the open contour's first sample may match any sample of the closed
  one, and its last sample ends anywhere not more than one turn further on (the closed
  contour is doubled to allow wrapping); the distance is normalised by ``m + span``, the span
  being the closed contour's samples covered. This is the partial matching of the report
  (Fig. 2.2): it returns where on the closed contour the open one lies.
- **Geometry of the correspondences** (:func:`similarity_residual`): the DP's costs are local
  (each sample's descriptor against one other), so two outlines made of the same pieces in
  different places, an arm along the torso or across it, can match cheaply. The residual of
  the least-squares similarity transform (rotation, scale, translation) that takes the matched
  samples of one contour onto their partners measures that layout; it is invariant to the same
  transforms as the descriptor. :mod:`.retrieval` adds it to the DP distance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

GAP = 0.1
STRIDE = 4
REFINE = 3


@numba.njit(cache=True)
def _dtw(C, shift, gap):
    """Elastic path from (0, shift) to (m-1, shift+n-1) over C's columns cyclically: (weight,
    back-pointer table)."""
    m, n = C.shape
    D = np.full((m, n), np.inf)
    B = np.zeros((m, n), np.int8)  # 0 match, 1 step in i, 2 step in j
    for i in range(m):
        for jj in range(n):
            c = C[i, (shift + jj) % n]
            if i == 0 and jj == 0:
                D[i, jj] = 2 * c
                continue
            best, arg = np.inf, 0
            if i > 0 and jj > 0 and D[i - 1, jj - 1] + 2 * c < best:
                best, arg = D[i - 1, jj - 1] + 2 * c, 0
            if i > 0 and D[i - 1, jj] + c + gap < best:
                best, arg = D[i - 1, jj] + c + gap, 1
            if jj > 0 and D[i, jj - 1] + c + gap < best:
                best, arg = D[i, jj - 1] + c + gap, 2
            D[i, jj], B[i, jj] = best, arg
    return D[m - 1, n - 1], B


@numba.njit(cache=True)
def _closed_cost(C, gap, stride, refine):
    m, n = C.shape
    starts = np.arange(0, n, stride)
    costs = np.empty(len(starts))
    for k in range(len(starts)):
        costs[k] = _dtw(C, starts[k], gap)[0]
    best, best_shift = np.inf, 0
    order = np.argsort(costs)
    for r in range(min(refine, len(order))):
        s0 = starts[order[r]]
        for d in range(-(stride - 1), stride):
            s = (s0 + d) % n
            c = costs[order[r]] if d == 0 else _dtw(C, s, gap)[0]
            if c < best:
                best, best_shift = c, s
    return best, best_shift


@numba.njit(cache=True)
def _open_dp(C, gap):
    """Open (rows) against closed (columns, doubled): (D last row, start column per cell of the
    last row, back-pointers)."""
    m, n = C.shape
    w = 2 * n
    D = np.full((m, w), np.inf)
    S = np.zeros((m, w), np.int64)
    B = np.zeros((m, w), np.int8)
    for i in range(m):
        for j in range(w):
            c = C[i, j % n]
            if i == 0:
                # free start here, or a step along the closed contour from the left
                D[0, j], S[0, j], B[0, j] = 2 * c, j, 3
                if j > 0 and D[0, j - 1] + c + gap < D[0, j] and j - S[0, j - 1] < n:
                    D[0, j], S[0, j], B[0, j] = D[0, j - 1] + c + gap, S[0, j - 1], 2
                continue
            best, arg, st = np.inf, 0, 0
            if j > 0 and j - S[i - 1, j - 1] < n and D[i - 1, j - 1] + 2 * c < best:
                best, arg, st = D[i - 1, j - 1] + 2 * c, 0, S[i - 1, j - 1]
            if D[i - 1, j] + c + gap < best:
                best, arg, st = D[i - 1, j] + c + gap, 1, S[i - 1, j]
            if j > 0 and j - S[i, j - 1] < n and D[i, j - 1] + c + gap < best:
                best, arg, st = D[i, j - 1] + c + gap, 2, S[i, j - 1]
            D[i, j], B[i, j], S[i, j] = best, arg, st
    return D, S, B


@dataclass
class Match:
    """A match: ``distance``, and ``pairs`` (P, 2): (sample of the first contour, sample of
    the second), in path order; for open-closed matching ``start``/``end``, the closed
    contour's first and last matched samples."""

    distance: float
    pairs: np.ndarray
    start: int = 0
    end: int = 0


def _backtrack(B, i, j, stop_open: bool):
    out = []
    while True:
        out.append((i, j))
        move = B[i, j]
        if (i == 0 and j == 0) or move == 3:
            break
        if move == 0:
            i, j = i - 1, j - 1
        elif move == 1:
            i -= 1
        else:
            j -= 1
        if i < 0 or j < 0:
            break
    return np.array(out[::-1], int)


def similarity_residual(p, q) -> float:
    """How far corresponding points ``p`` (P, 2) are from a similar copy of ``q`` (P, 2): the RMS
    residual of the least-squares similarity transform (rotation, uniform scale, translation;
    no reflection) from ``p`` onto ``q``, over the RMS distance of ``q`` from its centroid. In
    [0, 1]: 0 when ``q`` is a rotated, scaled, shifted ``p``; 1 when no transform does better
    than shrinking ``p`` to ``q``'s centroid. Symmetric in ``p`` and ``q`` (it is sqrt(1 -
    rho^2), rho the points' complex correlation)."""
    a = np.asarray(p, float)
    b = np.asarray(q, float)
    if a.shape != b.shape or a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"similarity_residual: expected two (P, 2) arrays of the same shape, got {a.shape} and {b.shape}")
    za = (a[:, 0] - a[:, 0].mean()) + 1j * (a[:, 1] - a[:, 1].mean())
    zb = (b[:, 0] - b[:, 0].mean()) + 1j * (b[:, 1] - b[:, 1].mean())
    na, nb = float(np.vdot(za, za).real), float(np.vdot(zb, zb).real)
    if na <= 0 or nb <= 0:
        return 1.0
    # the fit zb ~ c za (c complex: rotation and scale), its residual taken directly rather than
    # as sqrt(1 - rho^2), which loses half the digits near a perfect fit
    res = zb - (np.vdot(za, zb) / na) * za
    return float(min(1.0, np.sqrt(float(np.vdot(res, res).real) / nb)))


def match_closed(C, *, gap: float = GAP, stride: int = STRIDE, refine: int = REFINE, pairs: bool = True) -> Match:
    """Closed against closed matching of cost matrix ``C`` (m, n) (module docstring)."""
    C = np.ascontiguousarray(C, float)
    m, n = C.shape
    cost, shift = _closed_cost(C, float(gap), int(max(1, stride)), int(max(1, refine)))
    if not pairs:
        return Match(cost / (m + n), np.empty((0, 2), int), shift, shift)
    _, B = _dtw(C, shift, float(gap))
    path = _backtrack(B, m - 1, n - 1, False)
    path[:, 1] = (path[:, 1] + shift) % n
    return Match(cost / (m + n), path, shift, (shift + n - 1) % n)


def match_open(C, *, gap: float = GAP) -> Match:
    """Open (rows, m) against closed (columns, n) matching (module docstring)."""
    C = np.ascontiguousarray(C, float)
    m, n = C.shape
    D, S, B = _open_dp(C, float(gap))
    span = np.arange(2 * n) - S[m - 1] + 1
    norm = D[m - 1] / (m + span)
    j = int(np.argmin(norm))
    path = _backtrack(B, m - 1, j, True)
    start = int(S[m - 1, j])
    path[:, 1] %= n
    return Match(float(norm[j]), path, start % n, j % n)
