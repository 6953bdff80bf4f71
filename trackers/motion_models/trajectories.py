"""Grasp actions as the report's cRBM sees them (GRASP D3 report section 3.2.3): the positions
of three fingertips and the palm, a 12-D vector per frame, 100 frames per action, normalised.

The input is a 6-DOF tracker stream as the grasp study records it (a Polhemus Liberty at 240 Hz;
the testbed's ``check-grasps --sensors`` files). Choices the report leaves open, made here:

- **The four sensors**: ``thumb_tip``, ``index_tip``, ``middle_tip`` and ``palm`` (the back of
  the hand), in that order, x y z each in metres, in the tracker's (the world's) frame.
- **The action's window, found from the stream alone** (no trial events): the speed of each
  sensor is its displacement over ``detect_s`` (0.1 s) of positions smoothed by a centred moving
  average of the same width (the tracker's 0.44 mm per-axis noise makes a 240 Hz finite
  difference of about 0.2 m/s, more than a reach's onset; over 0.1 s it is about 2 mm/s); the
  action starts where the palm's speed first exceeds ``threshold`` (5 %) of its peak, and
  ends where the last of the four sensors last moves faster than that (the reach, the
  closing of the hand and the lift, up to the hold).
- **Resampling**: the positions smoothed over ``smooth_s`` (1/30 s), linearly interpolated at ``frames`` (100) instants
  spread evenly over the window, ends included. The smoothing window is about one output frame
  of a 2.5 s action, so it is also the resampling's anti-aliasing filter.
- **Normalisation** (:class:`Normaliser`): per dimension, zero mean and unit variance over all
  frames of the training actions; the same shift and scale are applied to test actions and
  inverted for generated ones (stored with the model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ACTION_SENSORS = ("thumb_tip", "index_tip", "middle_tip", "palm")
FRAMES = 100


def _smooth(pos: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average along axis 0 with edge samples repeated, same length."""
    if width <= 1:
        return pos.copy()
    lo, hi = width // 2, width - 1 - width // 2
    pad = np.concatenate([np.repeat(pos[:1], lo, 0), pos, np.repeat(pos[-1:], hi, 0)])
    c = np.cumsum(np.concatenate([np.zeros((1,) + pos.shape[1:]), pad]), axis=0)
    return (c[width:] - c[:-width]) / width


def action_window(time_s, pos, *, threshold: float = 0.05, detect_s: float = 0.1,
                  palm: int = -1) -> tuple[float, float]:
    """(start, end) time of the action in a stream ``pos`` (S, sensors, 3) sampled at
    ``time_s`` (S,) (module docstring); ``palm`` indexes the palm sensor. ValueError when the
    hand does not move."""
    t = np.asarray(time_s, float)
    p = np.asarray(pos, float)
    if t.ndim != 1 or p.ndim != 3 or p.shape[0] != len(t) or p.shape[2] != 3 or len(t) < 3:
        raise ValueError(f"action window: expected time (S,) and positions (S, sensors, 3), got {t.shape}, {p.shape}")
    dt = np.diff(t)
    if not (dt > 0).all():
        raise ValueError("action window: the sample times do not increase")
    w = max(1, min(len(t) - 1, int(round(detect_s / np.median(dt)))))
    ps = _smooth(p, w)
    speed = np.linalg.norm(ps[w:] - ps[:-w], axis=2) / (t[w:] - t[:-w])[:, None]  # (S - w, sensors)
    mid = 0.5 * (t[w:] + t[:-w])  # the instant each speed belongs to
    peak = speed[:, palm].max()
    if not peak > 1e-2:
        raise ValueError(f"action window: the palm does not move (peak speed {peak * 1000:.1f} mm/s)")
    level = threshold * peak
    start = int(np.argmax(speed[:, palm] > level))
    moving = np.nonzero(speed.max(1) > level)[0]
    return float(mid[start]), float(mid[moving[-1]])


def action_frames(time_s, pos, *, frames: int = FRAMES, threshold: float = 0.05, detect_s: float = 0.1,
                  smooth_s: float = 1 / 30, palm: int = -1) -> tuple[np.ndarray, tuple[float, float]]:
    """The action of a stream ``pos`` (S, sensors, 3) as (frames, 3 x sensors) (module
    docstring), and its window (start, end) in seconds."""
    t = np.asarray(time_s, float)
    p = np.asarray(pos, float)
    t0, t1 = action_window(t, p, threshold=threshold, detect_s=detect_s, palm=palm)
    ps = _smooth(p, max(1, int(round(smooth_s / np.median(np.diff(t))))))
    grid = np.linspace(t0, t1, frames)
    flat = ps.reshape(len(t), -1)
    out = np.stack([np.interp(grid, t, flat[:, k]) for k in range(flat.shape[1])], axis=1)
    return out, (t0, t1)


@dataclass
class Normaliser:
    """Per-dimension shift and scale (module docstring)."""

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, actions) -> "Normaliser":
        x = np.concatenate([np.asarray(a, float) for a in actions])
        std = x.std(0)
        if not (std > 0).all():
            raise ValueError(f"normaliser: dimensions {np.nonzero(~(std > 0))[0].tolist()} do not vary in the data")
        return cls(x.mean(0), std)

    def apply(self, x):
        return (np.asarray(x, float) - self.mean) / self.std

    def invert(self, z):
        return np.asarray(z, float) * self.std + self.mean
