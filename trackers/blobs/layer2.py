"""Layer 2 (report section 2.3.2): from pixel probabilities to blobs.

Hysteresis: pixels above ``t_max`` are seeds; pixels above ``t_min`` join a blob when they
are connected (8-neighbourhood) to a seed through such pixels; which is the connected
components of ``P > t_min`` that contain a seed. Components smaller than ``min_area``
pixels are dropped as noise.
"""

from __future__ import annotations

import cv2
import numpy as np


def blobs(prob, t_max: float = 0.6, t_min: float = 0.3, *, min_area: int = 30) -> tuple[np.ndarray, int]:
    """Label image (H, W) int32 (0: no blob, 1..n) and the number of blobs n."""
    if not t_min < t_max:
        raise ValueError(f"t_min ({t_min}) must be below t_max ({t_max})")
    weak = (np.asarray(prob) > t_min).astype(np.uint8)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(weak, connectivity=8)
    seeded = np.zeros(n, bool)
    seeded[lab[np.asarray(prob) > t_max]] = True
    seeded[0] = False
    keep = seeded & (stats[:, cv2.CC_STAT_AREA] >= min_area)
    new = np.zeros(n, np.int32)
    new[keep] = np.arange(1, keep.sum() + 1)
    return new[lab], int(keep.sum())
