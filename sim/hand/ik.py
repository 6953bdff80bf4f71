"""Inverse kinematics of the digits, from the specification alone (NumPy and SciPy).

:func:`solve_tips` finds joint angles within the limits that put chosen fingertips where the
caller asks, by bounded least squares (``scipy.optimize.least_squares``, trust-region
reflective) on the forward kinematics of :mod:`models.hand.kinematics`. Residuals are in
millimetres; a small pull towards the starting angles (``regularize`` mm per radian) makes
the answer unique where the digits are redundant and keeps it near the start, so that
interpolating between two solutions started from each other moves the digits smoothly.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.optimize import least_squares

from models.hand.kinematics import POINT_NAMES, forward_kinematics
from models.hand.spec import DIGITS, HandSpec

TIP_INDEX = {d: POINT_NAMES.index(f"{d}_tip") for d in DIGITS}


class IKError(ValueError):
    """No joint angles within the limits meet the targets (the message says by how much)."""


def solve_tips(spec: HandSpec, residual: Callable[[dict], np.ndarray], digits, *, q0, regularize: float = 2.0,
               tol_mm: float | None = 1.0) -> np.ndarray:
    """Joint angles (20,) for ``digits`` (the others keep ``q0``'s) that drive ``residual``
    to zero.

    ``residual(tips)`` receives ``{digit: tip position (3,) in the hand frame, metres}`` and
    returns metres. Raises :class:`IKError` when the best solution misses by more than
    ``tol_mm`` (root mean square over the residual's components); ``tol_mm=None`` returns
    the best solution, however far it misses."""
    q0 = np.asarray(q0, float)
    lim = spec.limits_rad
    cols = np.array([4 * DIGITS.index(d) + j for d in digits for j in range(4)])
    lo, hi = lim[cols, 0], lim[cols, 1]
    x0 = np.clip(q0[cols], lo + 1e-9, hi - 1e-9)

    def full(x):
        q = q0.copy()
        q[cols] = x
        return q

    def tips(x):
        pts = forward_kinematics(spec, full(x))["points"]
        return {d: pts[TIP_INDEX[d]] for d in DIGITS}

    def fun(x):
        return np.concatenate([1000.0 * np.asarray(residual(tips(x)), float), regularize * (x - x0)])

    sol = least_squares(fun, x0, bounds=(lo, hi), method="trf", xtol=1e-10, ftol=1e-10)
    miss = float(np.sqrt(np.mean((1000.0 * np.asarray(residual(tips(sol.x)))) ** 2)))
    if tol_mm is not None and miss > tol_mm:
        raise IKError(f"{'+'.join(digits)}: the targets are out of reach by {miss:.1f} mm (rms) within the joint limits")
    return full(sol.x)
