"""Filter consistency: normalised estimation error squared (NEES), normalised innovation
squared (NIS), and their chi-square acceptance bounds (Bar-Shalom, Li, Kirubarajan 2001).

For R independent runs the run-averaged NEES at a step, times R, is chi-square with
``R n`` degrees of freedom when the filter is consistent; :func:`chi2_bounds` gives the
two-sided interval of the average.

One run's time average is another matter: a filter's estimation errors are correlated from
step to step even when it is consistent (only its innovations are white), so the average of
``K`` steps' NEES scatters more than ``K`` independent chi-square variables would.
:func:`time_average_bounds` widens the interval by the NEES series' own integrated
autocorrelation ``tau`` (:func:`integrated_autocorrelation`): the total of the ``K`` values,
divided by ``tau``, is taken as chi-square with ``D / tau`` degrees of freedom (``D`` the
steps' degrees of freedom summed): the same mean ``D``, the variance ``2 D tau`` of a
correlated sum (Satterthwaite's approximation). With ``tau = 1`` it is the independent
interval. Its limits: ``tau`` is estimated from the same run and comes out low over a few
hundred steps (7.9 against 9.5 for 200 steps of errors decaying by 0.9 a step, whose runs then
fall outside 8-10 % of the time rather than 5 %), and a filter whose error drifts slowly gets a
large ``tau`` and so a wide interval: a verdict of one run is weaker evidence than Monte Carlo
runs' (:func:`chi2_bounds`).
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


def tau_of_lag_sums(sums) -> float:
    """The integrated autocorrelation ``1 + 2 sum_k rho_k`` of lag product sums ``sums[k] =
    sum_i x_i x_(i+k)`` (k = 0, 1, ...), ``rho_k`` the lag-k sum over the lag-0 one; the sum
    stops at the first ``rho_k <= 0`` (Geyer's initial positive sequence, in its simplest
    form). 1 without data."""
    sums = np.asarray(sums, float)
    if len(sums) == 0 or sums[0] <= 0:
        return 1.0
    rho = sums[1:] / sums[0]
    stop = np.flatnonzero(rho <= 0)
    return 1.0 + 2.0 * float(rho[:stop[0] if len(stop) else len(rho)].sum())


def integrated_autocorrelation(x, max_lag: int | None = None) -> float:
    """``tau`` of a series (K,) about its own mean (:func:`tau_of_lag_sums`), lags up to
    ``max_lag`` (default ``K // 2``): about the number of consecutive values one fluctuation
    spans; ``K / tau`` is the series' number of independent values. 1 for fewer than 3 values."""
    x = np.asarray(x, float)
    if len(x) < 3:
        return 1.0
    x = x - x.mean()
    n = len(x) // 2 if max_lag is None else min(int(max_lag), len(x) - 1)
    return tau_of_lag_sums([float(x[:len(x) - k] @ x[k:]) for k in range(n + 1)])


def time_average_bounds(values, dofs, level: float = 0.95, *, correlated: bool = True) -> tuple[float, float, float]:
    """Two-sided ``level`` interval of the mean per degree of freedom, ``sum(values) /
    sum(dofs)``, of one run's chi-square statistics (the NEES of ``K`` consecutive steps, each
    with its ``dofs``) whose fluctuations are correlated in time (module docstring): returns
    (low, high, tau), ``tau`` the series' :func:`integrated_autocorrelation`, at least 1
    (``correlated=False``: 1, the values independent)."""
    v = np.asarray(values, float)
    D = float(np.sum(dofs))
    tau = max(1.0, integrated_autocorrelation(v)) if correlated else 1.0
    a = (1 - level) / 2
    return tau * chi2.ppf(a, D / tau) / D, tau * chi2.ppf(1 - a, D / tau) / D, tau
