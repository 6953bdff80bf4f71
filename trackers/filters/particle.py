"""Particle filters: SIR with log-weights, four resampling schemes, and the annealed
particle filter (Deutscher, Blake, Reid 2000, cited by the ICRA paper).

Particles are an array (..., N, n); weights are kept as log-weights (..., N) so that
likelihoods far below the floating-point range (a log-likelihood of -1000 for every
particle) neither underflow to zero nor give NaN: normalisation subtracts the maximum
first (log-sum-exp). All randomness comes from the ``rng`` the caller passes.

Resampling (:data:`RESAMPLERS`) returns the indices of the particles that survive, for
normalised weights ``w`` (N,):

- ``multinomial``: N independent draws from ``w``;
- ``stratified``: one uniform draw in each of the N strata ``[k/N, (k+1)/N)``;
- ``systematic``: one uniform offset ``u``, points ``(k + u)/N``;
- ``residual``: ``floor(N w)`` copies of each, the rest drawn multinomially from what
  is left.

:func:`sir_step` resamples when the effective sample size ``1 / sum w^2`` falls below
``ess_fraction * N`` (after resampling the weights are equal).

:func:`annealed_step` runs M layers with likelihood exponents ``betas`` (increasing, the
last 1): in each layer the particles are weighted by ``beta_m log p(z | x)``, resampled,
and diffused by Gaussian noise of the layer's scale (the ``noise_scales``, decreasing),
so that the population settles into the likelihood's main peak instead of being drawn to
its first local maximum.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .covariance import FilterError


def normalise_log_weights(logw) -> np.ndarray:
    """Normalised log-weights (log-sum-exp). All ``-inf`` is an error: no particle is possible."""
    logw = np.asarray(logw, float)
    if np.isnan(logw).any():
        raise FilterError("particle weights: NaN log-likelihood")
    m = logw.max(axis=-1, keepdims=True)
    if np.isneginf(m).any():
        raise FilterError("particle weights: every particle has zero likelihood (all log-weights are -inf)")
    return logw - (m + np.log(np.exp(logw - m).sum(axis=-1, keepdims=True)))


def effective_sample_size(logw) -> np.ndarray:
    w = np.exp(normalise_log_weights(logw))
    return 1.0 / (w * w).sum(axis=-1)


def resample_multinomial(w, rng) -> np.ndarray:
    N = len(w)
    return np.minimum(np.searchsorted(np.cumsum(w), rng.random(N), side="right"), N - 1)


def resample_stratified(w, rng) -> np.ndarray:
    N = len(w)
    u = (np.arange(N) + rng.random(N)) / N
    return np.minimum(np.searchsorted(np.cumsum(w), u, side="right"), N - 1)


def resample_systematic(w, rng) -> np.ndarray:
    N = len(w)
    u = (np.arange(N) + rng.random()) / N
    return np.minimum(np.searchsorted(np.cumsum(w), u, side="right"), N - 1)


def resample_residual(w, rng) -> np.ndarray:
    N = len(w)
    copies = np.floor(N * w).astype(int)
    idx = np.repeat(np.arange(N), copies)
    rest = N - len(idx)
    if rest:
        r = N * w - copies
        idx = np.concatenate([idx, resample_multinomial(r / r.sum(), rng)[:rest]])
    return idx


RESAMPLERS = {"multinomial": resample_multinomial, "stratified": resample_stratified,
              "systematic": resample_systematic, "residual": resample_residual}


def sir_step(particles, logw, propagate, *, loglik, rng, resample: str = "systematic", ess_fraction: float = 0.5):
    """One SIR step for one filter (particles (N, n), logw (N,)): propagate (``propagate(
    particles, rng)``), weight by ``loglik(particles)`` (N,), resample when the ESS is low.
    Returns (particles, normalised log-weights, whether it resampled)."""
    if resample not in RESAMPLERS:
        raise ValueError(f"unknown resampling scheme {resample!r} (one of: {', '.join(RESAMPLERS)})")
    x = propagate(particles, rng)
    ll = np.asarray(loglik(x), float)
    if ll.shape != (len(x),):
        raise FilterError(f"particle likelihood: expected {len(x)} log-likelihoods, got shape {ll.shape}")
    logw = normalise_log_weights(np.asarray(logw, float) + ll)
    N = len(x)
    if 1.0 / np.exp(2 * logw).sum() < ess_fraction * N:
        idx = RESAMPLERS[resample](np.exp(logw), rng)
        return x[idx], np.full(N, -np.log(N)), True
    return x, logw, False


def weighted_mean_cov(particles, logw):
    """Mean (n,) and covariance (n, n) of a weighted particle set."""
    w = np.exp(normalise_log_weights(logw))
    mean = w @ particles
    d = particles - mean
    return mean, (w[:, None] * d).T @ d


def annealed_step(particles, propagate, loglik, *, rng, betas, noise_scales, resample: str = "systematic"):
    """One annealed-particle-filter step (module docstring): ``propagate`` moves the
    particles by the dynamics, then each layer m weights with ``betas[m] * loglik``,
    resamples and adds ``N(0, diag(noise_scales[m])^2)``. Returns the particles after the
    last layer's weighting (resampled, equally weighted) and the last layer's normalised
    log-weights before resampling (for the estimate)."""
    betas = np.asarray(betas, float)
    if betas.ndim != 1 or not len(betas) or np.any(np.diff(betas) < 0) or betas[-1] != 1.0:
        raise ValueError("annealing exponents must increase and end at 1")
    if len(noise_scales) != len(betas):
        raise ValueError("one noise scale per annealing layer")
    x = propagate(particles, rng)
    for m, beta in enumerate(betas):
        logw = normalise_log_weights(beta * np.asarray(loglik(x), float))
        if m == len(betas) - 1:
            return x, logw
        x = x[RESAMPLERS[resample](np.exp(logw), rng)]
        x = x + rng.normal(size=x.shape) * np.asarray(noise_scales[m], float)
    raise AssertionError("unreachable")


def annealing_exponent(loglik, survival: float, *, upper: float = 1.0, iterations: int = 40) -> float:
    """Deutscher et al.'s adaptive annealing rate: the exponent ``beta`` in ``(0, upper]`` at
    which the weights ``exp(beta * loglik)`` keep an effective sample size of ``survival * N``
    (the ESS falls monotonically as ``beta`` grows; bisection on ``log beta``, compiled: a
    particle filter asks for it in every partition of every layer). ``upper`` when even that
    keeps more than ``survival * N``."""
    ll = np.asarray(loglik, float)
    N = len(ll)
    if not 0 < survival < 1:
        raise ValueError(f"annealing survival rate must lie in (0, 1), got {survival}")
    normalise_log_weights(ll)  # NaN or no possible particle: the errors of the weights
    return float(_annealing_bisection(np.ascontiguousarray(ll), float(survival * N), float(upper), int(iterations)))


@njit(cache=True)
def _ess_at(ll, beta, top):
    """The effective sample size ``(sum w)^2 / sum w^2`` of ``w = exp(beta (ll - max))``."""
    s = 0.0
    s2 = 0.0
    for x in ll:
        w = np.exp(beta * (x - top))
        s += w
        s2 += w * w
    return s * s / s2


@njit(cache=True)
def _annealing_bisection(ll, target, upper, iterations):
    top = ll.max()
    if _ess_at(ll, upper, top) >= target:
        return upper
    lo, hi = np.log(upper) - 40.0, np.log(upper)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if _ess_at(ll, np.exp(mid), top) >= target:
            lo = mid
        else:
            hi = mid
    return np.exp(lo)
