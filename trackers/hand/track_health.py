"""When the edge trackers (``ukf-rigid-hand``, ``ukf-hand``) say Lost, and when they claim the
hand again: a hysteresis on their own evidence, never on the truth.

A frame *fits* when the edge search found enough edges and the update's evidence fits
(normalised innovation under ``lost_nis``, the post-fit residuals' robust spread under
``lost_residual_px``: the trackers' docstrings). A frame without enough edges (fewer than
``lost_fraction`` of the outline samples searched) gets no update and does not fit; a frame
whose edges do not fit is judged after its update.

- Tracking: the tracker reports each frame's estimate until ``lost_frames`` frames in a row
  do not fit; then it is lost. A frame without enough edges is reported Lost at once (there
  is no measurement behind its prediction), without ending the tracking state.
- Lost: the tracker reports Lost until ``lost_frames`` frames in a row fit *and* find an edge
  along at least ``reacquire_fraction`` (default 0.5) of the outline samples searched. A hand
  that is tracked finds edges along 89-97 % of them (the report's white-background sequence,
  1024x768); a filter that wandered off the hand fits a few background or inner edges well
  (NIS and spread in bounds) on 20-40 %: before this rule, the rigid UKF on the clutter
  background came back for single frames with 48-73 edges of 240 and its palm metres from the
  hand (19 frames claimed more than 40 mm off, report's clutter scene at 1024x768), and after
  12 blank frames it claimed the hand 44 mm off with 70 of 240.
- Coasting: while lost, a frame that gets no update keeps the last estimate's pose and sets its
  rates (and accelerations) to zero (:func:`coast`), its covariance growing with the process
  noise up to a cap: a wider prior about where the hand was last seen for when the evidence
  comes back. The cap is five times the initial standard deviation of each pose coordinate
  (10 mm, 0.1 rad, 0.15 rad for a finger angle with the trackers' defaults) and the initial one
  of each rate: the edge search reaches 6 mm from the predicted outline, so a wider prior
  would only spread the sigma points over edges of other surfaces. Extrapolating the last velocity instead carried the estimate metres away over the 40
  frames without edges of the same clutter run. The first ``lost_frames`` frames without a
  measurement, before the loss, still follow the velocity: a short gap in a fast motion.
"""

from __future__ import annotations

import numpy as np

from ..filters.kalman import Gaussian


class TrackHealth:
    """The lost / tracking state of one track (module docstring); ``lost_frames`` >= 1."""

    def __init__(self, lost_frames: int, reacquire_fraction: float = 0.5):
        self.lost_frames = max(1, int(lost_frames))
        self.reacquire_fraction = float(reacquire_fraction)
        self.bad = 0
        self.good = 0
        self.lost = False

    def judge(self, fits: bool, found_share: float = 0.0) -> bool:
        """Count a frame (whether it ``fits``, and the share of the outline samples searched
        that found an edge); True when the tracker claims this frame's estimate."""
        good = fits and (not self.lost or found_share >= self.reacquire_fraction)
        if good:
            self.good, self.bad = self.good + 1, 0
        else:
            self.bad, self.good = self.bad + 1, 0
        if not self.lost and self.bad >= self.lost_frames:
            self.lost = True
        elif self.lost and self.good >= self.lost_frames:
            self.lost = False
        return not self.lost

    def without_measurement(self, g: Gaussian, n_pose: int, max_var) -> Gaussian:
        """Count a frame that got no update (too few edges) and return the state to keep:
        ``g``, coasted (:func:`coast`) once the track is lost."""
        self.judge(False)
        return coast(g, n_pose, max_var) if self.lost else g

    def why_lost(self, detail: str) -> str:
        """The Lost reason for a frame :meth:`judge` did not claim."""
        if self.bad:
            return f"the edges do not fit for {self.bad} frames ({detail})"
        return f"re-acquiring: {self.good} of {self.lost_frames} frames fit ({detail})"


def coast(g: Gaussian, n_pose: int, max_var) -> Gaussian:
    """``g`` with every rate (and acceleration) of the state's first ``n_pose`` coordinates
    set to zero (the state is ``[pose, rates, ...]`` in blocks of ``n_pose``) and each
    standard deviation capped at ``sqrt(max_var)`` (the covariance's rows and columns
    scaled, so its correlations are kept and it stays positive semi-definite): the wider
    prior of the module docstring. Uncapped, 6 frames of ukf-hand's coasting spread its 20
    finger angles by about 0.3 rad and the first update after a blank gap ran a sigma
    point's finger into the camera."""
    x = np.array(g.mean, float)
    x[n_pose:] = 0.0
    P = np.array(g.cov, float)
    scale = np.minimum(1.0, np.sqrt(np.asarray(max_var, float) / np.maximum(np.diag(P), 1e-300)))
    return Gaussian(x, P * scale[:, None] * scale[None, :])
