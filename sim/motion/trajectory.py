"""Smooth paths: minimum-jerk time scaling through via-points, for positions and rotations.

Between consecutive via-points the path follows the minimum-jerk profile
``s(u) = 10 u^3 - 15 u^4 + 6 u^5`` of normalised time ``u`` (zero velocity and acceleration
at each via-point; Flash & Hogan 1985), positions linearly and orientations by spherical
linear interpolation in ``s``. Human reaches are close to this profile; stopping at
via-points is a simplification (the grand-averaged trajectories of Figure 3.23 pass through
their via-points smoothly), chosen so every segment is jerk-minimal on its own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def min_jerk(u):
    u = np.clip(u, 0.0, 1.0)
    return u ** 3 * (10 - 15 * u + 6 * u * u)


def slerp(q0, q1, s):
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    d = float(q0 @ q1)
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    th = np.arccos(d)
    return (np.sin((1 - s) * th) * q0 + np.sin(s * th) * q1) / np.sin(th)


@dataclass(frozen=True)
class PosePath:
    """Poses (position (3,), quaternion (4,) w x y z) at increasing times; held outside."""

    times_s: tuple
    positions_m: tuple
    quats_wxyz: tuple

    def __post_init__(self):
        if len(self.times_s) < 1 or np.any(np.diff(self.times_s) <= 0):
            raise ValueError("via-point times must increase")

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        ts = self.times_s
        if t <= ts[0]:
            return np.array(self.positions_m[0]), np.array(self.quats_wxyz[0])
        if t >= ts[-1]:
            return np.array(self.positions_m[-1]), np.array(self.quats_wxyz[-1])
        k = int(np.searchsorted(ts, t, side="right")) - 1
        s = float(min_jerk((t - ts[k]) / (ts[k + 1] - ts[k])))
        p = (1 - s) * np.asarray(self.positions_m[k]) + s * np.asarray(self.positions_m[k + 1])
        return p, slerp(self.quats_wxyz[k], self.quats_wxyz[k + 1], s)


@dataclass(frozen=True)
class JointPath:
    """Joint targets (n,) at increasing times, minimum-jerk between them; held outside."""

    times_s: tuple
    values: tuple

    def at(self, t: float) -> np.ndarray:
        ts = self.times_s
        if t <= ts[0]:
            return np.array(self.values[0])
        if t >= ts[-1]:
            return np.array(self.values[-1])
        k = int(np.searchsorted(ts, t, side="right")) - 1
        s = float(min_jerk((t - ts[k]) / (ts[k + 1] - ts[k])))
        return (1 - s) * np.asarray(self.values[k]) + s * np.asarray(self.values[k + 1])
