"""Edge search along contour normals (report section 3.1.2.2).

For each contour point ``x`` with unit normal ``n`` (pixels), the grey-level profile
``I(x + s n)`` is sampled at ``s = -L .. L`` in steps of :data:`STEP_PX` (bilinear), convolved
with a derivative-of-Gaussian kernel of scale ``sigma_px``, and the edge is put where the
absolute response is largest. The measurement is that offset ``s*`` along the normal, so
``n^T e = n^T x + s*``: the innovation component of the report, ``n^T (e - x)``, in pixels.
A point whose largest response is below ``min_response`` (grey levels per pixel) or lies
at the end of the search range has no edge (``found`` false); the tracker leaves it out.
The sub-sample position comes from a parabola through the peak and its neighbours.
"""

from __future__ import annotations

import numpy as np

STEP_PX = 0.5


def bilinear(img, u, v):
    """``img`` (H, W) at sub-pixel positions ``(u, v)`` (any shape), bilinearly; clamped at the border."""
    h, w = img.shape
    u = np.clip(u, 0, w - 1.000001)
    v = np.clip(v, 0, h - 1.000001)
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    fu, fv = u - u0, v - v0
    a = img[v0, u0] * (1 - fu) + img[v0, u0 + 1] * fu
    b = img[v0 + 1, u0] * (1 - fu) + img[v0 + 1, u0 + 1] * fu
    return a * (1 - fv) + b * fv


def dog_kernel(sigma_px: float, step_px: float = STEP_PX) -> np.ndarray:
    """Derivative of a unit-area Gaussian sampled every ``step_px``, over +-3 sigma (odd
    length, antisymmetric), scaled so that a unit step edge gives a peak response of 1."""
    half = int(np.ceil(3 * sigma_px / step_px))
    s = np.arange(-half, half + 1) * step_px
    k = s / sigma_px ** 2 * np.exp(-0.5 * (s / sigma_px) ** 2)  # correlating with it: rising edges respond positively
    return k / np.abs(np.convolve(np.where(s >= 0, 1.0, 0.0), k[::-1], mode="same")).max()


def search_edges(gray, uv, normals, *, half_length_px: float = 10.0, sigma_px: float = 1.5,
                 min_response: float = 8.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets (n,) of the strongest edge along each normal, whether one was found (n,), and
    the signed response there (n,) (module docstring). ``gray`` (H, W) float."""
    gray = np.asarray(gray, float)
    uv, normals = np.asarray(uv, float), np.asarray(normals, float)
    k = dog_kernel(sigma_px)
    pad = len(k) // 2
    s = np.arange(-half_length_px - pad * STEP_PX, half_length_px + pad * STEP_PX + 1e-9, STEP_PX)
    pts = uv[:, None, :] + s[None, :, None] * normals[:, None, :]
    prof = bilinear(gray, pts[..., 0], pts[..., 1])  # (n, S)
    # correlation with the derivative kernel: the response to a rising edge is positive
    resp = np.stack([np.convolve(p, k[::-1], mode="valid") for p in prof]) if len(prof) else np.zeros((0, 1))
    inner = s[pad:len(s) - pad]
    i = np.abs(resp).argmax(axis=1) if len(resp) else np.zeros(0, int)
    peak = resp[np.arange(len(resp)), i]
    found = (np.abs(peak) >= min_response) & (i > 0) & (i < resp.shape[1] - 1)
    # parabolic refinement
    j = np.clip(i, 1, resp.shape[1] - 2)
    a, b, c = (np.abs(resp[np.arange(len(resp)), j + d]) for d in (-1, 0, 1))
    den = a - 2 * b + c
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(np.abs(den) > 1e-12, 0.5 * (a - c) / den, 0.0)
    offset = inner[j] + np.clip(frac, -0.5, 0.5) * STEP_PX
    inside = np.isfinite(uv).all(1) & np.isfinite(normals).all(1)
    return np.where(found & inside, offset, np.nan), found & inside, peak
