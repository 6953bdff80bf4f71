"""Contours from segmentations, and their resampling (GRASP D3 report section 2.2).

Conventions: a contour is an (N, 2) float array of image points (x right, y down, pixels);
a closed contour does not repeat its first point. Closed contours run counter-clockwise as
seen on the screen (negative signed area in image coordinates, y down), so that "left of the
direction of travel" is the outside of the shape.
"""

from __future__ import annotations

import cv2
import numpy as np


def mask_contour(mask) -> np.ndarray:
    """The outer boundary of the largest connected region of ``mask`` (H, W; nonzero = inside),
    (N, 2) pixel centres, in the orientation of the module docstring. ValueError when the mask
    is empty."""
    m = (np.asarray(mask) != 0).astype(np.uint8)
    if m.ndim != 2:
        raise ValueError(f"mask contour: expected a 2-D mask, got shape {m.shape}")
    found, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not found:
        raise ValueError("mask contour: the mask is empty")
    c = max(found, key=cv2.contourArea).reshape(-1, 2).astype(float)
    if len(c) < 3:
        raise ValueError(f"mask contour: the largest region has only {len(c)} boundary pixels")
    return orient(c)


def signed_area(points) -> float:
    """Shoelace area of a closed polygon (positive when clockwise on the screen, y down)."""
    p = np.asarray(points, float)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def orient(points) -> np.ndarray:
    """The closed contour in the module's orientation (reversed if needed)."""
    p = np.asarray(points, float)
    return p[::-1].copy() if signed_area(p) > 0 else p.copy()


def arc_length(points, closed: bool = True) -> np.ndarray:
    """Cumulative arc length at each point (0 at the first), and for a closed contour one more
    entry: the perimeter."""
    p = np.asarray(points, float)
    seg = np.diff(np.vstack([p, p[:1]]) if closed else p, axis=0)
    return np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])


def resample(points, n: int, closed: bool = True) -> np.ndarray:
    """``n`` points evenly spaced in arc length along the contour, starting at its first point
    (an open contour: both ends kept)."""
    p = np.asarray(points, float)
    if n < 2 or len(p) < 2:
        raise ValueError(f"resample: need n >= 2 and at least 2 points, got n={n}, {len(p)} points")
    s = arc_length(p, closed)
    ring = np.vstack([p, p[:1]]) if closed else p
    total = s[-1]
    if not total > 0:
        raise ValueError("resample: the contour has zero length")
    at = np.linspace(0, total, n, endpoint=not closed)
    return np.stack([np.interp(at, s, ring[:, 0]), np.interp(at, s, ring[:, 1])], axis=1)


def at_arc(points, positions, closed: bool = True) -> np.ndarray:
    """Points at arc-length ``positions`` (pixels from the first point; wrapped on a closed
    contour)."""
    p = np.asarray(points, float)
    s = arc_length(p, closed)
    ring = np.vstack([p, p[:1]]) if closed else p
    q = np.asarray(positions, float)
    q = np.mod(q, s[-1]) if closed else np.clip(q, 0, s[-1])
    return np.stack([np.interp(q, s, ring[:, 0]), np.interp(q, s, ring[:, 1])], axis=-1)


def nearest_index(points, targets) -> np.ndarray:
    """For each target point (K, 2), the index of the nearest contour point."""
    p = np.asarray(points, float)
    t = np.asarray(targets, float).reshape(-1, 2)
    return np.argmin(((t[:, None, :] - p[None]) ** 2).sum(-1), axis=1)
