"""Rigid 6-DOF motion of the hand (the report's first tracking experiment, section 3.1.4).

The palm's drive target moves about its start pose by smooth sinusoids: translation
``a_i sin(2 pi f_i t)`` along the world axes and rotation ``b_i sin(2 pi f_i t)`` about the
hand's own x, y and z axes (intrinsic x-y-z), with frequencies ``f = (1, 1.31, 0.77) /
period_s`` so the six components never repeat together within a sequence. Each component
starts from zero with zero rate, eased in over the first ``ramp_s`` by a minimum-jerk
weight, so the first frame shows the start pose at rest (the tracker's manual
initialisation). The digits hold the posture of the scenario.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.transforms import axis_angle_quat, quat_mul

from .trajectory import min_jerk

FREQ_FACTORS = np.array([1.0, 1.31, 0.77])


@dataclass(frozen=True)
class RigidMotion:
    start_pos_m: np.ndarray
    start_quat: np.ndarray  # (w, x, y, z)
    translation_m: np.ndarray  # (3,) amplitudes
    rotation_rad: np.ndarray  # (3,) amplitudes about the hand's x, y, z
    period_s: float
    joints_rad: np.ndarray  # (20,) held
    ramp_s: float = 0.5

    def offsets(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        f = FREQ_FACTORS / self.period_s
        ease = min_jerk(min(max(t / self.ramp_s, 0.0), 1.0)) if self.ramp_s > 0 else 1.0
        s = np.sin(2 * np.pi * f * t) * ease
        return self.translation_m * s, self.rotation_rad * s[[1, 2, 0]]

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        dp, da = self.offsets(t)
        q = np.asarray(self.start_quat, float).copy()
        for k in range(3):  # intrinsic x, y, z: each turn about the hand's current axis
            q = quat_mul(q, axis_angle_quat(np.eye(3)[k], float(da[k])))
        return self.start_pos_m + dp, q / np.linalg.norm(q)

    def apply(self, scene, data):
        h = scene.hand
        p, q = self.pose(data.time)
        data.mocap_pos[h.mocap_id] = p
        data.mocap_quat[h.mocap_id] = q
        data.ctrl[h.actuator_ids] = self.joints_rad

    def summary(self) -> dict:
        return {"motion": "rigid", "translation_m": self.translation_m.tolist(),
                "rotation_deg": np.degrees(self.rotation_rad).tolist(), "period_s": self.period_s,
                "ramp_s": self.ramp_s}
