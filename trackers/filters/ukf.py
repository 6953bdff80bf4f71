"""Unscented Kalman filter (report section 3.1.3.5, Algorithm 2, eqs. 3.115-3.135).

Sigma points. :func:`julier_weights` are the report's (3.116): ``2n + 1`` points
``x, x -+ sigma_i`` with ``sigma_i`` the columns of ``sqrt((n + kappa) P)`` (Cholesky), weight
``kappa / (n + kappa)`` for the centre and ``1 / (2 (n + kappa))`` for the others, the same
weights for mean and covariance. :func:`merwe_weights` are the scaled variant (Van der
Merwe's ``alpha``, ``beta``, ``kappa``: ``lambda = alpha^2 (n + kappa) - n``; the covariance
weight of the centre gets ``1 - alpha^2 + beta``). Point order follows (3.115): the centre,
then the minus points, then the plus points.

Steps. :func:`ukf_predict` propagates the sigma points through the process model
``f(points)`` (vectorised: (..., 2n+1, n) in, same out) and adds ``Q`` (3.126-3.128).
:func:`ukf_update` maps points of the predicted state through ``h`` (3.129-3.132; the
report's (3.123) and (3.132) write ``Z - x_hat``: read ``Z - z_hat``), then (3.133-3.135). It
uses the propagated points when given (the report's algorithm) and otherwise draws fresh
points from the predicted Gaussian (which then carries ``Q``); both are common, the second
is exact for linear models and is the default.

Residual hooks. ``residual_x(a, b)``/``residual_z(a, b)`` replace ``a - b`` (angles: the short
way round) and ``mean_x(points, weights)``/``mean_z`` replace the weighted sum (a mean of
angles); defaults are the Euclidean ones. Everything broadcasts over leading batch axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .covariance import check_finite, cho_solve, guard, guard_factor, sqrt_psd
from .kalman import Gaussian, Innovation, gaussian_loglik


@dataclass(frozen=True)
class SigmaWeights:
    """Scale ``c`` (points at ``x -+ sqrt(c P)`` columns), mean weights ``wm`` and covariance
    weights ``wc`` (2n + 1,)."""

    c: float
    wm: np.ndarray
    wc: np.ndarray


def julier_weights(n: int, kappa: float = 0.0) -> SigmaWeights:
    """(3.116). ``kappa`` must make ``n + kappa > 0``; ``kappa = 3 - n`` matches the fourth
    moment of a Gaussian (Julier 1997)."""
    if n + kappa <= 0:
        raise ValueError(f"kappa = {kappa} needs n + kappa > 0 (n = {n})")
    w = np.full(2 * n + 1, 1.0 / (2 * (n + kappa)))
    w[0] = kappa / (n + kappa)
    return SigmaWeights(n + kappa, w, w.copy())


def merwe_weights(n: int, alpha: float = 1e-3, beta: float = 2.0, *, kappa: float = 0.0) -> SigmaWeights:
    """Scaled sigma points (Van der Merwe 2004)."""
    lam = alpha ** 2 * (n + kappa) - n
    if n + lam <= 0:
        raise ValueError(f"alpha = {alpha}, kappa = {kappa} give n + lambda <= 0 (n = {n})")
    wm = np.full(2 * n + 1, 1.0 / (2 * (n + lam)))
    wc = wm.copy()
    wm[0] = lam / (n + lam)
    wc[0] = lam / (n + lam) + 1 - alpha ** 2 + beta
    return SigmaWeights(n + lam, wm, wc)


def sigma_points(g: Gaussian, w: SigmaWeights, where: str = "sigma points") -> np.ndarray:
    """(3.115): points (..., 2n+1, n)."""
    L = sqrt_psd(w.c * g.cov, where)  # columns are the sigma_i
    cols = np.swapaxes(L, -1, -2)  # (..., n, n): row i = sigma_i
    x = g.mean[..., None, :]
    return np.concatenate([x, x - cols, x + cols], axis=-2)


def _wmean(points, wm):
    return np.einsum("k,...kn->...n", wm, points)


def _weighted_outer(wc, a, b):
    """``sum_k wc_k a_k b_k^T`` over the points' axis (-2): (..., i, j). A weighted matrix product
    (BLAS), not a three-operand einsum, which numpy evaluates as a plain loop: the UKF step of
    bench/bench_tracking.py's stand-in (18-D state, 240-D observation) took 3.8 ms with the
    einsum and takes 1.7 ms so, one core."""
    return np.swapaxes(a * wc[:, None], -1, -2) @ b


def unscented_transform(points, w: SigmaWeights, noise=None, *, mean_fn=None, residual=None):
    """Mean (..., m), covariance (..., m, m) and residuals (..., 2n+1, m) of transformed
    points, plus ``noise`` (additive covariance)."""
    mean = mean_fn(points, w.wm) if mean_fn else _wmean(points, w.wm)
    d = residual(points, mean[..., None, :]) if residual else points - mean[..., None, :]
    cov = _weighted_outer(w.wc, d, d)
    if noise is not None:
        cov = cov + noise
    return mean, cov, d


def ukf_predict(g: Gaussian, f, Q, *, w: SigmaWeights, mean_x=None, residual_x=None) -> tuple[Gaussian, np.ndarray]:
    """(3.126-3.128): the predicted Gaussian and the propagated points."""
    check_finite("ukf_predict", g.mean, g.cov, Q)
    X = f(sigma_points(g, w, "ukf_predict: state covariance"))
    check_finite("ukf_predict: process model output", X)
    mean, cov, _ = unscented_transform(X, w, Q, mean_fn=mean_x, residual=residual_x)
    return Gaussian(mean, guard(cov, "ukf_predict: predicted covariance")), X


def _gain(g: Gaussian, X, Z, R, w: SigmaWeights, where: str, residual_x=None, mean_z=None, residual_z=None):
    """The unscented update's predicted measurement, innovation covariance (and its factor),
    cross-covariance (3.132) and gain (3.133) for sigma points ``X`` of ``g`` and their
    predictions ``Z``: ``(zp, S, L, Pxz, K)``. ``where`` names the caller in errors."""
    zp, S, dz = unscented_transform(Z, w, R, mean_fn=mean_z, residual=residual_z)
    S, L = guard_factor(S, f"{where}: innovation covariance")
    dx = residual_x(X, g.mean[..., None, :]) if residual_x else X - g.mean[..., None, :]
    Pxz = _weighted_outer(w.wc, dx, dz)  # (3.132)
    K = np.swapaxes(cho_solve(L, np.swapaxes(Pxz, -1, -2)), -1, -2)  # (3.133)
    return zp, S, L, Pxz, K


def ukf_update(g: Gaussian, z, h, *, R, w: SigmaWeights, points=None, mean_x=None, residual_x=None, mean_z=None,
               residual_z=None, R_true=None) -> tuple[Gaussian, Innovation]:
    """(3.129-3.135). ``points``: the propagated sigma points of :func:`ukf_predict` (the
    report's algorithm) or None (fresh points from ``g``). ``R_true``: where the gain is
    computed with a noise ``R`` other than the one the measurement has, the covariance of the
    estimate that gain makes (the Joseph form, in the unscented filter's terms ``P - K S K^T +
    K (R_true - R) K^T``); the mean is the same. The same for an error covariance other than
    ``g``'s: :func:`error_covariance`."""
    check_finite("ukf_update", g.mean, g.cov, z, R)
    X = sigma_points(g, w, "ukf_update: predicted covariance") if points is None else points
    Z = h(X)
    check_finite("ukf_update: observation model output", Z)
    zp, S, L, _, K = _gain(g, X, Z, R, w, "ukf_update", residual_x, mean_z, residual_z)
    v = residual_z(z, zp) if residual_z else z - zp
    x = g.mean + np.einsum("...ij,...j->...i", K, v)  # (3.134)
    P = g.cov - K @ S @ np.swapaxes(K, -1, -2)  # (3.135)
    if R_true is not None:
        P = P + K @ (np.asarray(R_true, float) - R) @ np.swapaxes(K, -1, -2)
    return Gaussian(x, guard(P, "ukf_update: updated covariance")), Innovation(v, S, gaussian_loglik(v, L))


def error_covariance(P_err, g: Gaussian, X, Z, *, R, R_true, w: SigmaWeights, residual_x=None) -> np.ndarray:
    """The error covariance after an update whose gain comes from ``g`` and the noise ``R``
    (the filter's own update, :func:`ukf_update` with ``points=X`` and ``Z = h(X)``) when the
    error before it has covariance ``P_err`` and the measurement's noise is ``R_true``: the
    covariance analysis of a filter with a mis-specified model (Gelb 1974, "Applied Optimal
    Estimation", section 7.2), ``(I - K H) P_err (I - K H)^T + K R_true K^T``, with the
    unscented filter's statistical linearisation ``H = Pxz^T P^-1`` (exact for a linear
    model). With ``P_err = g.cov`` and ``R_true = R`` it is :func:`ukf_update`'s covariance."""
    check_finite("error_covariance", P_err, g.cov, Z)
    _, _, _, Pxz, K = _gain(g, X, Z, R, w, "error_covariance", residual_x)
    _, Lp = guard_factor(g.cov, "error_covariance: predicted covariance")
    H = cho_solve(Lp, Pxz).T  # Pxz^T P^-1 (P symmetric)
    A = np.eye(len(g.mean)) - K @ H
    return guard(A @ P_err @ A.T + K @ np.asarray(R_true, float) @ K.T, "error_covariance: updated covariance")

