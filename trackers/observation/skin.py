"""Skin colour as a Gaussian in normalised (r, g) space and the silhouette log-likelihood
(report sections 3.1.2.4-3.1.2.5, eqs. 3.63-3.64).

``r = R / (R + G + B)``, ``g = G / (R + G + B)`` (black pixels, R + G + B = 0, are mapped to
(1/3, 1/3)). :class:`ColourGaussian` is fitted from a first-frame sample (a mask of skin
pixels, given as the tracker's declared initialisation: the report segments it by hand),
and the background likewise from the pixels outside that mask. :func:`silhouette_loglik`
is (3.64) without its last sum, which is the same for every pose: the sum over the pixels
inside the pose's silhouette of ``log p_skin - log p_bg``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


def rg_chromaticity(rgb) -> np.ndarray:
    """(..., 2) normalised (r, g) of an (..., 3) RGB array."""
    c = np.asarray(rgb, float)
    s = c.sum(-1, keepdims=True)
    out = np.where(s > 0, c[..., :2] / np.where(s > 0, s, 1), 1 / 3)
    return out


@dataclass(frozen=True)
class ColourGaussian:
    """A Gaussian in (r, g): mean (2,), covariance (2, 2)."""

    mean: np.ndarray
    cov: np.ndarray

    @classmethod
    def fit(cls, rgb, mask, min_var: float = 1e-6) -> ColourGaussian:
        """Maximum-likelihood fit to the pixels of ``rgb`` (H, W, 3) under ``mask`` (H, W); the
        variances are floored at ``min_var`` so a flat sample stays a proper density."""
        x = rg_chromaticity(np.asarray(rgb)[np.asarray(mask, bool)])
        if len(x) < 3:
            raise ValueError(f"a colour model needs at least 3 sample pixels, got {len(x)}")
        mean = x.mean(0)
        cov = np.cov(x.T, bias=True) + np.eye(2) * min_var
        return cls(mean, cov)

    def log_pdf(self, rgb) -> np.ndarray:
        d = rg_chromaticity(rgb) - self.mean
        Ci = np.linalg.inv(self.cov)
        return -0.5 * np.einsum("...i,ij,...j->...", d, Ci, d) - np.log(2 * np.pi) - 0.5 * np.log(np.linalg.det(self.cov))


def log_ratio_image(rgb, skin: ColourGaussian, background: ColourGaussian) -> np.ndarray:
    """``log p_skin(I(k)) - log p_bg(I(k))`` per pixel (H, W): computed once per frame.

    Compiled (numba), one pass over the pixels: the chromaticity is computed once for both
    models, and every operation is the one :meth:`ColourGaussian.log_pdf` performs, in its
    order (the quadratic form summed as ``d0 C00 d0 + d0 C01 d1 + d1 C10 d0 + d1 C11 d1``,
    NumPy's einsum order), so the result equals ``skin.log_pdf(rgb) - background.log_pdf(rgb)``
    bit for bit (tested)."""
    rgb = np.asarray(rgb)
    if rgb.dtype.kind not in "uif":
        rgb = rgb.astype(float)
    flat = np.ascontiguousarray(rgb.reshape(-1, 3))

    def consts(g):
        return (np.asarray(g.mean, float), np.ascontiguousarray(np.linalg.inv(g.cov), float),
                float(np.log(2 * np.pi)), float(0.5 * np.log(np.linalg.det(g.cov))))

    return _log_ratio_kernel(flat, *consts(skin), *consts(background)).reshape(rgb.shape[:-1])


@njit(cache=True)
def _log_ratio_kernel(c, m_s, ci_s, l2pi_s, hld_s, m_b, ci_b, l2pi_b, hld_b):
    out = np.empty(c.shape[0])
    third = 1 / 3
    for k in range(c.shape[0]):
        r, g, b = float(c[k, 0]), float(c[k, 1]), float(c[k, 2])
        s = r + g + b
        if s > 0:
            x0, x1 = r / s, g / s
        else:
            x0, x1 = third, third
        d0, d1 = x0 - m_s[0], x1 - m_s[1]
        q = d0 * ci_s[0, 0] * d0 + d0 * ci_s[0, 1] * d1 + d1 * ci_s[1, 0] * d0 + d1 * ci_s[1, 1] * d1
        ls = -0.5 * q - l2pi_s - hld_s
        d0, d1 = x0 - m_b[0], x1 - m_b[1]
        q = d0 * ci_b[0, 0] * d0 + d0 * ci_b[0, 1] * d1 + d1 * ci_b[1, 0] * d0 + d1 * ci_b[1, 1] * d1
        out[k] = ls - (-0.5 * q - l2pi_b - hld_b)
    return out


def silhouette_loglik(log_ratio, mask) -> float:
    """(3.64) up to its pose-independent last sum, for a silhouette ``mask`` (H, W)."""
    return float(np.asarray(log_ratio)[np.asarray(mask, bool)].sum())
