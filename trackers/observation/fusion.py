"""Fusion of edge and colour cues (report section 3.1.2.6): the cues are stacked into one
observation, ``z = (z_edge, z_col)``; for a likelihood-based filter that is the sum of the
cues' log-likelihoods, each weighted to account for the pixel-wise independence the cues
assume but do not have (weights are the caller's, documented with the tracker)."""

from __future__ import annotations

import numpy as np


def stack(z_edge, z_col) -> np.ndarray:
    """The stacked observation vector (3.1.2.6)."""
    return np.concatenate([np.atleast_1d(np.asarray(z_edge, float)), np.atleast_1d(np.asarray(z_col, float))])


def fused_loglik(edge_loglik, colour_loglik, w_edge: float = 1.0, *, w_colour: float = 1.0):
    return w_edge * np.asarray(edge_loglik, float) + w_colour * np.asarray(colour_loglik, float)
