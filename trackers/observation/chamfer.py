"""Chamfer matching on a distance transform (report section 3.1.2.3, eqs. 3.61-3.62), and
the oriented variant with edge-orientation channels.

:func:`distance_transform` gives each pixel's Euclidean distance to the nearest edge pixel
(OpenCV's exact transform, ``DIST_MASK_PRECISE``). :func:`chamfer_cost` is (3.62): the mean
over the model points of ``min(DT(a)^2, tau)``, with the DT read bilinearly at the points'
sub-pixel positions and points outside the image counted as ``tau``; ``tau = inf`` gives
(3.61). :func:`oriented_transforms` splits the edges by gradient orientation (modulo pi)
into ``channels`` bins and transforms each; :func:`oriented_chamfer_cost` reads, for a model
point with normal ``n``, the transform of the bin of ``n``'s orientation, so an edge only
counts for model points of similar orientation.
"""

from __future__ import annotations

import cv2
import numpy as np

from .edges import bilinear


def edge_map(gray, low: float = 40, high: float = 100) -> np.ndarray:
    """Canny edges (H, W) bool of a grey image (uint8 or float 0..255)."""
    g = np.clip(np.asarray(gray, float), 0, 255).astype(np.uint8)
    return cv2.Canny(g, low, high, L2gradient=True) > 0


def distance_transform(edges) -> np.ndarray:
    """Distance (H, W) float32 in pixels from every pixel to the nearest edge pixel (inf-like
    1e6 when there is none)."""
    e = np.asarray(edges, bool)
    if not e.any():
        return np.full(e.shape, 1e6, np.float32)
    return cv2.distanceTransform((~e).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def chamfer_cost(dt, points, tau: float = np.inf) -> float:
    """(3.62) for model points (N, 2) in pixels."""
    pts = np.asarray(points, float)
    if not len(pts):
        return float(tau) if np.isfinite(tau) else np.inf
    h, w = dt.shape
    inside = (pts[:, 0] >= 0) & (pts[:, 0] <= w - 1) & (pts[:, 1] >= 0) & (pts[:, 1] <= h - 1)
    d2 = np.full(len(pts), float(tau))
    d2[inside] = np.minimum(bilinear(np.asarray(dt, float), pts[inside, 0], pts[inside, 1]) ** 2, tau)
    return float(d2.mean())


def oriented_transforms(gray, edges, channels: int = 6) -> np.ndarray:
    """Per-orientation distance transforms (channels, H, W): edge pixels binned by their
    gradient direction modulo pi (Sobel)."""
    g = np.asarray(gray, float)
    gx, gy = cv2.Sobel(g, cv2.CV_64F, 1, 0, ksize=3), cv2.Sobel(g, cv2.CV_64F, 0, 1, ksize=3)
    e = np.asarray(edges, bool)
    b = np.full(e.shape, -1, np.int64)  # the direction is needed at the edge pixels alone
    ang = np.mod(np.arctan2(gy[e], gx[e]), np.pi)
    b[e] = np.minimum((ang / np.pi * channels).astype(int), channels - 1)
    return np.stack([distance_transform(b == c) for c in range(channels)])


def oriented_chamfer_cost(dts, points, normals, *, tau: float = np.inf) -> float:
    """(3.62) with each point read in the channel of its normal's orientation."""
    C = dts.shape[0]
    pts, n = np.asarray(points, float), np.asarray(normals, float)
    ang = np.mod(np.arctan2(n[:, 1], n[:, 0]), np.pi)
    b = np.minimum((ang / np.pi * C).astype(int), C - 1)
    total, count = 0.0, 0
    for c in range(C):
        sel = b == c
        if sel.any():
            total += chamfer_cost(dts[c], pts[sel], tau) * sel.sum()
            count += int(sel.sum())
    return total / count if count else (float(tau) if np.isfinite(tau) else np.inf)
