"""Inner-distance shape context (Ling and Jacobs 2007, the report's [LJ07]): the baseline the
report's shape matcher is compared with on the MPEG-7 bull's-eye test (section 2.2).

- **Inner distance**: the length of the shortest path between two contour points that stays
  inside the shape: the shortest path in the graph of the contour's sample points whose edges
  are the straight segments lying inside the (closed) polygon. A segment counts as inside when
  every point along it, one pixel apart, falls in the polygon's raster dilated by one pixel
  (so that segments along the boundary itself are kept).
- **Inner angle**: the angle between the contour's tangent at the point and the first segment
  of that shortest path.
- **Descriptor**: per point, a histogram of the other points over 5 log-spaced inner-distance
  bins (from 1/8 to 2 of the mean inner distance, as Ling and Jacobs and Belongie et al.) and
  12 inner-angle bins, normalised to sum 1; histograms are compared by the chi-squared
  statistic; contours are matched by the dynamic programme of :mod:`.matching` over these costs
  (as Ling and Jacobs match with DP), on 100 evenly spaced points.
"""

from __future__ import annotations

import cv2
import numba
import numpy as np
from scipy.sparse.csgraph import shortest_path

DIST_BINS, ANGLE_BINS = 5, 12


def inner_distances(points) -> tuple[np.ndarray, np.ndarray]:
    """(n, n) inner distances between the points of a closed polygon (module docstring) and
    the predecessor matrix of the shortest paths (scipy's convention)."""
    p = np.asarray(points, float)
    n = len(p)
    lo = np.floor(p.min(0)) - 3
    hi = np.ceil(p.max(0)) + 3
    size = (hi - lo).astype(int) + 1
    mask = np.zeros((size[1], size[0]), np.uint8)
    cv2.fillPoly(mask, [np.round(p - lo).astype(np.int32)], 1)
    mask = cv2.dilate(mask, np.ones((3, 3), np.uint8))
    i, j = np.triu_indices(n, 1)
    seg = np.hypot(*(p[j] - p[i]).T)
    steps = np.maximum(2, np.ceil(seg).astype(int) + 1)
    smax = int(steps.max())
    t = np.linspace(0, 1, smax)
    inside = np.ones(len(i), bool)
    for chunk in np.array_split(np.arange(len(i)), max(1, len(i) // 4000)):
        a, b = p[i[chunk]] - lo, p[j[chunk]] - lo
        q = a[:, None, :] + (b - a)[:, None, :] * t[None, :, None]  # (c, smax, 2)
        qi = np.clip(np.round(q).astype(int), 0, [size[0] - 1, size[1] - 1])
        inside[chunk] = mask[qi[..., 1], qi[..., 0]].all(axis=1)
    graph = np.zeros((n, n))
    graph[i[inside], j[inside]] = seg[inside]
    graph = graph + graph.T
    d, pred = shortest_path(graph, method="D", directed=False, return_predecessors=True)
    return d, pred


def descriptors(points) -> np.ndarray:
    """(n, DIST_BINS * ANGLE_BINS) inner-distance shape contexts of a closed contour's points
    (evenly spaced, counter-clockwise)."""
    p = np.asarray(points, float)
    n = len(p)
    d, pred = inner_distances(p)
    if not np.isfinite(d).all():
        raise ValueError("inner-distance shape context: some contour points see no path inside the shape")
    tangent = np.roll(p, -1, 0) - np.roll(p, 1, 0)
    tang_ang = np.arctan2(tangent[:, 1], tangent[:, 0])
    # the first hop from i towards j is the node before i on the path from j to i
    first = pred.T.copy()
    idx = np.arange(n)
    first[idx, idx] = idx
    hop = p[first] - p[:, None, :]
    ang = np.mod(np.arctan2(hop[..., 1], hop[..., 0]) - tang_ang[:, None], 2 * np.pi)
    mean = d[np.triu_indices(n, 1)].mean()
    edges = np.geomspace(0.125, 2.0, DIST_BINS + 1) * mean
    db = np.clip(np.searchsorted(edges, d) - 1, 0, DIST_BINS - 1)
    ab = np.minimum((ang / (2 * np.pi) * ANGLE_BINS).astype(int), ANGLE_BINS - 1)
    h = np.zeros((n, DIST_BINS * ANGLE_BINS))
    off = ~np.eye(n, dtype=bool)
    rows = np.repeat(idx, n).reshape(n, n)
    np.add.at(h, (rows[off], (db * ANGLE_BINS + ab)[off]), 1.0)
    return h / h.sum(1, keepdims=True)


@numba.njit(cache=True)
def _chi2(a, b):
    out = np.zeros((a.shape[0], b.shape[0]))
    for i in range(a.shape[0]):
        for j in range(b.shape[0]):
            acc = 0.0
            for k in range(a.shape[1]):
                s = a[i, k] + b[j, k]
                if s > 0:
                    d = a[i, k] - b[j, k]
                    acc += d * d / s
            out[i, j] = 0.5 * acc
    return out


def chi2_costs(a, b) -> np.ndarray:
    """(len(a), len(b)) chi-squared statistics between histograms, 0..1."""
    return _chi2(np.ascontiguousarray(a, float), np.ascontiguousarray(b, float))
