"""Local ascent of a likelihood from one pose: the refinement step of ``pf-hand``.

A particle filter with tens of particles over 26 DOF places its estimate, the particles' mean,
some millimetres and degrees from the likelihood's peak even where the peak sits at the true
pose (``grasp-testbed probe`` shows it does on rendered frames): the samples are too sparse to
resolve it. A few steps of deterministic ascent from the mean close most of that gap, as the
"smart particle filter" of Bray, Koller-Meier and Van Gool (2004) follows each particle with a
local descent; here only the estimate is, which costs ``2 n + 4`` poses (the probes and the
candidates below) per iteration instead of a descent per particle.

Each iteration (:func:`coordinate_ascent`):

1. The objective at ``x`` and at ``x +- step_i e_i`` along every coordinate ``i`` (one batch).
2. Per coordinate the parabola through the three values; its peak's offset, clipped to one
   step (a coordinate whose three values are not concave moves one step towards the higher
   side).
3. Candidates: all coordinates moved to their peaks together, the same move halved and
   quartered (the coordinates are coupled: the palm's rotation and position, two digits that
   overlap in the image), and the best single probe of step 1. The best candidate is taken if
   it beats ``x``; otherwise every step is halved.

The choice of coordinate-wise parabolas over a full Newton step: the objective here (the
truncated oriented chamfer and the silhouette at a reduced resolution) is piecewise smooth at the
scale of a pixel, so a Hessian from finite differences is noise; the parabolas' steps, clipped
and checked by the candidates, need only the diagonal and never step past what was measured.
"""

from __future__ import annotations

from typing import Callable

import numpy as np


def coordinate_ascent(objective: Callable[[np.ndarray], np.ndarray], x, step, iterations: int,
                      project: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None) -> dict:
    """Ascend ``objective`` (a batch of poses (M, n) -> values (M,)) from ``x`` (n,) for
    ``iterations`` iterations (module docstring), with initial steps ``step`` (n,).

    ``project(P, x)``: maps moved poses ``P`` (M, n), each a move from ``x``, to valid ones
    (pf-hand: the palm's rotation turned about the pivot, the joint angles clipped to their
    limits); identity when omitted.

    Returns ``x`` (the pose reached), ``start`` and ``value`` (the objective before and at
    it; ``value >= start``), ``evaluations`` (poses evaluated) and ``accepted`` (iterations
    that moved)."""
    x = np.asarray(x, float).copy()
    d = np.broadcast_to(np.asarray(step, float), x.shape).copy()
    if iterations < 0 or np.any(d <= 0):
        raise ValueError(f"coordinate_ascent: needs iterations >= 0 and positive steps (got {iterations}, {step})")
    proj = project or (lambda P, _x: P)
    n = len(x)
    j = np.arange(n)
    start = value = float(objective(x[None])[0])
    evaluations, accepted = 1, 0
    for _ in range(iterations):
        P = np.repeat(x[None], 2 * n, 0)
        P[j, j] += d
        P[n + j, j] -= d
        P = proj(P, x)
        f = np.asarray(objective(P), float)
        fp, fm = f[:n], f[n:]
        curv = fp + fm - 2.0 * value
        concave = curv < 0
        peak = np.where(concave, d * (fm - fp) / np.where(concave, 2.0 * curv, 1.0), np.where(fp > fm, d, -d))
        move = np.clip(peak, -d, d)
        C = x[None] + np.array([1.0, 0.5, 0.25])[:, None] * move
        C = np.vstack([proj(C, x), P[int(np.argmax(f))][None]])
        fc = np.asarray(objective(C), float)
        evaluations += len(P) + len(C)
        k = int(np.argmax(fc))
        if fc[k] > value:
            x, value = C[k].copy(), float(fc[k])
            accepted += 1
        else:
            d = d * 0.5
    return {"x": x, "start": start, "value": value, "evaluations": evaluations, "accepted": accepted}
