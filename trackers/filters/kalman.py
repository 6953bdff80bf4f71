"""Kalman filter (report Algorithm 1, eqs. 3.83-3.91), extended Kalman filter (3.92-3.106),
a whole-sequence filter with the measurements' log-likelihood (:func:`kf_filter`) and the
Rauch-Tung-Striebel smoother (:func:`rts_smooth`).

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
    """The measurement update's innovation ``v`` (..., m), its covariance ``S`` (..., m, m) and
    the log-likelihood of the measurement, ``log N(v; 0, S)`` (...,) (the Gaussian's log
    density at the innovation: what FilterPy's ``log_likelihood`` and pykalman's
    ``loglikelihood`` sum over a sequence)."""

    v: np.ndarray
    S: np.ndarray
    loglik: np.ndarray | float | None = None


def gaussian_loglik(v, L) -> np.ndarray:
    """``log N(v; 0, L L^T)`` for innovations (..., m) and lower Cholesky factors (..., m, m)."""
    y = np.linalg.solve(L, np.asarray(v)[..., None])[..., 0]  # L y = v, so y^T y = v^T S^-1 v
    m = np.shape(v)[-1]
    logdet = 2 * np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum(-1)
    return -0.5 * ((y * y).sum(-1) + logdet + m * np.log(2 * np.pi))


def _matrix(M, x):
    """A model's Jacobian: a constant matrix, or a function of the estimate."""
    return M(x) if callable(M) else np.asarray(M, float)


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
    return Gaussian(x, guard(P, f"{where}: updated covariance")), Innovation(v, S, gaussian_loglik(v, L))


def kf_update(g: Gaussian, z, H, *, R, joseph: bool = True, residual=None) -> tuple[Gaussian, Innovation]:
    """(3.85-3.91) for ``z = H x + w``, ``w ~ N(0, R)``."""
    check_finite("kf_update", g.mean, g.cov, z, H, R)
    zp = _mv(H, g.mean)  # (3.85)
    v = residual(z, zp) if residual else z - zp  # (3.86)
    return _update(g, v, H, R, joseph, "kf_update")


def ekf_predict(g: Gaussian, f, F, *, Q, L=None) -> Gaussian:
    """(3.100, 3.103): ``x = f(x)``, ``P = F P F^T + L Q L^T`` with ``F = df/dx`` and
    ``L = df/dv`` (identity if None) evaluated at the estimate; ``F`` and ``L`` are functions of
    the estimate or constant matrices (a model linear in some parts)."""
    check_finite("ekf_predict", g.mean, g.cov)
    Fx = _matrix(F, g.mean)
    x = f(g.mean)
    Lq = Q if L is None else _matrix(L, g.mean) @ Q @ _T(_matrix(L, g.mean))
    check_finite("ekf_predict: model output", x, Fx)
    return Gaussian(x, guard(Fx @ g.cov @ _T(Fx) + Lq, "ekf_predict: predicted covariance"))


def ekf_update(g: Gaussian, z, h, *, Hj, R, M=None, joseph: bool = True, residual=None) -> tuple[Gaussian, Innovation]:
    """(3.104-3.106): ``z_pred = h(x)``, linearised with ``H = dh/dx`` and ``M = dh/dw``
    (identity if None) at the predicted estimate; ``Hj`` and ``M`` are functions of the
    estimate or constant matrices."""
    check_finite("ekf_update", g.mean, g.cov, z)
    Hx = _matrix(Hj, g.mean)
    zp = h(g.mean)
    check_finite("ekf_update: model output", zp, Hx)
    Rm = R if M is None else _matrix(M, g.mean) @ R @ _T(_matrix(M, g.mean))
    v = residual(z, zp) if residual else z - zp
    return _update(g, v, Hx, Rm, joseph, "ekf_update")


@dataclass(frozen=True)
class FilterRun:
    """A Kalman filter over a whole sequence (:func:`kf_filter`): per step the predicted and
    the filtered Gaussian, and the measurement's log-likelihood (0 where it was missing)."""

    predicted: list
    filtered: list
    logliks: np.ndarray

    @property
    def loglik(self) -> float:
        """The log-likelihood of all measurements, ``sum_t log p(z_t | z_0..t-1)``."""
        return float(np.sum(self.logliks))


def kf_filter(zs, *, A, Q, H, R, x0, P0, u=None, d=None) -> FilterRun:
    """Filter a sequence of measurements ``zs`` (T, m) with the linear-Gaussian model of
    pykalman: ``x_0 ~ N(x0, P0)``, ``x_t+1 = A x_t + u_t + w`` (``w ~ N(0, Q)``; ``u`` (T-1, n)
    or (T, n) or (n,) or None; step t uses row t-1, as pykalman), ``z_t = H x_t + d_t + v``
    (``v ~ N(0, R)``; ``d`` (m,) or (T, m) or None). The first measurement updates
    ``x_0`` itself (no prediction before it). A row of ``zs`` with a NaN, or masked in a numpy
    masked array, is missing: that step only predicts. Joseph-form updates (module docstring)."""
    mask = np.ma.getmaskarray(zs).any(-1) if np.ma.isMaskedArray(zs) else None
    Z = np.ma.getdata(zs).astype(float)
    if Z.ndim != 2 or not len(Z):
        raise ValueError(f"kf_filter: measurements must be (T, m) with T >= 1, got shape {Z.shape}")
    missing = ~np.isfinite(Z).all(-1) if mask is None else (mask | ~np.isfinite(Z).all(-1))
    T, m, n = len(Z), Z.shape[1], len(np.asarray(x0))
    U = np.zeros((T, n)) if u is None else np.asarray(u, float)
    if U.shape == (n,):
        U = np.broadcast_to(U, (T, n))
    if U.ndim != 2 or U.shape[1] != n or len(U) < T - 1:
        raise ValueError(f"kf_filter: transition offsets u must be (n,) or (T-1, n) or (T, n) with n = {n}, "
                         f"got shape {U.shape}")
    D = np.zeros((T, m)) if d is None else np.asarray(d, float)
    if D.shape == (m,):
        D = np.broadcast_to(D, (T, m))
    if D.shape != (T, m):
        raise ValueError(f"kf_filter: observation offsets d must be (m,) or (T, m) with m = {m}, got shape {D.shape}")
    pred, filt, ll = [], [], np.zeros(T)
    g = Gaussian(np.asarray(x0, float), np.asarray(P0, float))
    for t in range(T):
        if t:
            g = kf_predict(filt[-1], A, Q, u=U[t - 1])
        pred.append(g)
        if not missing[t]:
            g, inn = kf_update(g, Z[t] - D[t], H, R=R)
            ll[t] = inn.loglik
        filt.append(g)
    return FilterRun(pred, filt, ll)


def rts_smooth(run: FilterRun, A) -> list:
    """Rauch-Tung-Striebel smoother: the Gaussians ``p(x_t | z_0..T-1)`` of a :func:`kf_filter`
    run of the model with transition matrix ``A``. With ``G_t = P_t|t A^T P_t+1|t^-1``:
    ``x_t|T = x_t|t + G_t (x_t+1|T - x_t+1|t)``, ``P_t|T = P_t|t + G_t (P_t+1|T - P_t+1|t) G_t^T``."""
    A = np.asarray(A, float)
    if not run.filtered:
        return []
    out = [run.filtered[-1]]
    for t in range(len(run.filtered) - 2, -1, -1):
        f, p_next, s_next = run.filtered[t], run.predicted[t + 1], out[0]
        _, L = guard_factor(p_next.cov, "rts_smooth: predicted covariance")
        G = _T(cho_solve(L, A @ f.cov))  # P_t|t A^T P_t+1|t^-1 (P symmetric)
        x = f.mean + _mv(G, s_next.mean - p_next.mean)
        P = f.cov + G @ (s_next.cov - p_next.cov) @ _T(G)
        out.insert(0, Gaussian(x, guard(P, "rts_smooth: smoothed covariance")))
    return out
