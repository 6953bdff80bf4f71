"""Covariance guards shared by the Gaussian filters.

Every covariance a filter returns goes through :func:`guard`: it is symmetrised, checked to
be finite, and given a Cholesky factor. A matrix that is not positive definite (rounding in
an update, a degenerate model) is repaired by the documented fallback: its eigenvalues are
raised to at least ``floor`` (relative to the largest, :data:`EIG_FLOOR_REL`; absolute
:data:`EIG_FLOOR_ABS` for a zero matrix), which is the nearest positive-definite matrix in
the Frobenius norm with that floor. A matrix with NaN or infinite entries raises
:class:`FilterError` naming the step: a filter never returns a silent NaN.
"""

from __future__ import annotations

import numpy as np

EIG_FLOOR_REL = 1e-12
EIG_FLOOR_ABS = 1e-15


class FilterError(ArithmeticError):
    """A filter cannot continue (non-finite input or state); the message names the step."""


def symmetrise(P: np.ndarray) -> np.ndarray:
    return (P + np.swapaxes(P, -1, -2)) / 2


def check_finite(where: str, *arrays):
    for a in arrays:
        if not np.all(np.isfinite(a)):
            raise FilterError(f"{where}: non-finite values (NaN or inf) in the filter's input or state")


def guard_factor(P: np.ndarray, where: str = "covariance") -> tuple[np.ndarray, np.ndarray]:
    """(guarded ``P``, its lower Cholesky factor), with one factorisation when ``P`` is fine."""
    P = symmetrise(np.asarray(P, float))
    check_finite(where, P)
    try:
        return P, np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        pass
    w, V = np.linalg.eigh(P)
    floor = np.maximum(EIG_FLOOR_REL * np.abs(w).max(axis=-1, keepdims=True), EIG_FLOOR_ABS)
    w = np.maximum(w, floor)
    P = symmetrise((V * w[..., None, :]) @ np.swapaxes(V, -1, -2))
    return P, np.linalg.cholesky(P)


def guard(P: np.ndarray, where: str = "covariance") -> np.ndarray:
    """Symmetric, positive-definite version of ``P`` (..., n, n) (module docstring)."""
    return guard_factor(P, where)[0]


def sqrt_psd(P: np.ndarray, where: str = "covariance") -> np.ndarray:
    """Lower Cholesky factor ``L`` with ``L L^T = P`` (after :func:`guard`)."""
    return guard_factor(P, where)[1]


def cho_solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``(L L^T)^-1 B`` by two triangular solves (SciPy's for a single matrix)."""
    if L.ndim == 2:
        from scipy.linalg import cho_solve as _cho

        return _cho((L, True), B, check_finite=False)
    Y = np.linalg.solve(L, B)
    return np.linalg.solve(np.swapaxes(L, -1, -2), Y)


def solve_spd(S: np.ndarray, B: np.ndarray, where: str = "innovation covariance") -> np.ndarray:
    """``S^-1 B`` for a symmetric positive-definite ``S`` (guarded), by Cholesky."""
    return cho_solve(sqrt_psd(S, where), B)
