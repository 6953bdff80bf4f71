"""Filter consistency: normalised estimation error squared (NEES), normalised innovation
squared (NIS), and their chi-square acceptance bounds (Bar-Shalom, Li, Kirubarajan 2001).

For R independent runs the run-averaged NEES at a step, times R, is chi-square with
``R n`` degrees of freedom when the filter is consistent; :func:`chi2_bounds` gives the
two-sided interval of the average.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2

from .covariance import solve_spd


def nees(error, P) -> np.ndarray:
    """e^T P^-1 e for errors (..., n) and covariances (..., n, n)."""
    e = np.asarray(error, float)
    return np.einsum("...i,...i->...", e, solve_spd(P, e[..., None], "NEES covariance")[..., 0])


def nis(v, S) -> np.ndarray:
    """v^T S^-1 v: the innovation's NEES."""
    return nees(v, S)


def chi2_bounds(dof: int, runs: int, level: float = 0.95) -> tuple[float, float]:
    """Two-sided ``level`` interval of the average over ``runs`` runs of a chi-square(dof)
    statistic."""
    a = (1 - level) / 2
    return chi2.ppf(a, dof * runs) / runs, chi2.ppf(1 - a, dof * runs) / runs
