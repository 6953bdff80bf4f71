"""Kalman filter (report Algorithm 1, eqs. 3.83-3.91) and extended Kalman filter (3.92-3.106).

Functions, not objects: a state is a :class:`Gaussian` (mean, covariance), the models are
arguments (matrices for the linear filter, functions and their Jacobians for the EKF), so
one algorithm serves every model. Everything broadcasts over leading batch axes (many
independent filters at once).

Update. The gain is ``K = P H^T S^-1`` (3.77, 3.88; the report's 3.89 writes ``R^-1``, a
misprint); the covariance update is the Joseph form ``(I - K H) P (I - K H)^T + K R K^T``
by default, algebraically equal to (3.91) and symmetric and positive definite under
rounding; ``joseph=False`` gives (3.91). ``residual(z, z_pred)`` replaces ``z - z_pred``
for measurements on a circle (angles): the innovation must be the short way round.
Covariances pass through :func:`trackers.filters.covariance.guard`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .covariance import check_finite, cho_solve, guard, guard_factor


@dataclass(frozen=True)
class Gaussian:
    """mean (..., n), cov (..., n, n)."""

    mean: np.ndarray
    cov: np.ndarray


@dataclass(frozen=True)
class Innovation:
    """The measurement update's innovation ``v`` (..., m) and its covariance ``S`` (..., m, m)."""

    v: np.ndarray
    S: np.ndarray


def _T(M):
    return np.swapaxes(M, -1, -2)


def _mv(M, v):
    return np.einsum("...ij,...j->...i", M, v)


def kf_predict(g: Gaussian, A, Q, *, u=None) -> Gaussian:
    """(3.83-3.84): ``x = A x (+ u)``, ``P = A P A^T + Q``."""
    check_finite("kf_predict", g.mean, g.cov, A, Q)
    x = _mv(A, g.mean) + (0 if u is None else u)
    return Gaussian(x, guard(A @ g.cov @ _T(A) + Q, "kf_predict: predicted covariance"))


def _update(g: Gaussian, v, H, R, joseph: bool, where: str):
    S, L = guard_factor(H @ g.cov @ _T(H) + R, f"{where}: innovation covariance")  # (3.87)
    PHt = g.cov @ _T(H)  # (3.88)
    K = _T(cho_solve(L, _T(PHt)))  # (3.77)
    x = g.mean + _mv(K, v)  # (3.90)
    if joseph:
        n = g.mean.shape[-1]
        IKH = np.eye(n) - K @ H
        P = IKH @ g.cov @ _T(IKH) + K @ R @ _T(K)
    else:
        P = g.cov - K @ S @ _T(K)  # (3.91)
    return Gaussian(x, guard(P, f"{where}: updated covariance")), Innovation(v, S)


def kf_update(g: Gaussian, z, H, *, R, joseph: bool = True, residual=None) -> tuple[Gaussian, Innovation]:
    """(3.85-3.91) for ``z = H x + w``, ``w ~ N(0, R)``."""
    check_finite("kf_update", g.mean, g.cov, z, H, R)
    zp = _mv(H, g.mean)  # (3.85)
    v = residual(z, zp) if residual else z - zp  # (3.86)
    return _update(g, v, H, R, joseph, "kf_update")


def ekf_predict(g: Gaussian, f, F, *, Q, L=None) -> Gaussian:
    """(3.100, 3.103): ``x = f(x)``, ``P = F P F^T + L Q L^T`` with ``F = df/dx`` and
    ``L = df/dv`` (identity if None) evaluated at the estimate."""
    check_finite("ekf_predict", g.mean, g.cov)
    Fx = F(g.mean)
    x = f(g.mean)
    Lq = Q if L is None else L(g.mean) @ Q @ _T(L(g.mean))
    check_finite("ekf_predict: model output", x, Fx)
    return Gaussian(x, guard(Fx @ g.cov @ _T(Fx) + Lq, "ekf_predict: predicted covariance"))


def ekf_update(g: Gaussian, z, h, *, Hj, R, M=None, joseph: bool = True, residual=None) -> tuple[Gaussian, Innovation]:
    """(3.104-3.106): ``z_pred = h(x)``, linearised with ``H = dh/dx`` and ``M = dh/dw``
    (identity if None) at the predicted estimate."""
    check_finite("ekf_update", g.mean, g.cov, z)
    Hx = Hj(g.mean)
    zp = h(g.mean)
    check_finite("ekf_update: model output", zp, Hx)
    Rm = R if M is None else M(g.mean) @ R @ _T(M(g.mean))
    v = residual(z, zp) if residual else z - zp
    return _update(g, v, Hx, Rm, joseph, "ekf_update")
