"""The eight 6-DOF tracker sensors of the grasp study (report section 3.3, Figure 3.20).

The Polhemus Liberty of the study records "eight carefully selected points on the subject's
hand (five fingers, wrist, thumb, and center of palm)" at 240 Hz. Sites (all on the dorsal
side, where such sensors are taped; frames are the frames of the segment they sit on):

- ``thumb_tip``, ``index_tip``, ``middle_tip``, ``ring_tip``, ``little_tip``: on the nail,
  60 % along the distal segment, 0.9 of its base radius above the axis (digit frame +z);
- ``thumb``: on the back of the thumb's proximal phalanx, half way along it;
- ``wrist``: the back of the wrist end of the palm (hand frame x = 0, z = thickness/2);
- ``palm``: the back of the hand at the centre of the palm (x = length/2).

Noise model of the "measured" stream: independent Gaussian errors per sample with the
Liberty's specified static accuracy, 0.76 mm RMS in position (per axis sd 0.76/sqrt(3) mm)
and 0.15 degrees RMS in orientation (a random rotation vector with per-axis sd
0.15/sqrt(3) degrees); the ground-truth stream has none.
"""

from __future__ import annotations

import math

import numpy as np

from models.hand.spec import DIGITS, HandSpec
from models.transforms import axis_angle_quat, quat_from_matrix, quat_mul

SENSOR_NAMES = ("thumb_tip", "index_tip", "middle_tip", "ring_tip", "little_tip", "thumb", "wrist", "palm")
SENSOR_HZ = 240.0
POSITION_RMS_M = 0.76e-3
ORIENTATION_RMS_DEG = 0.15


def sensor_sites(spec: HandSpec) -> list[tuple[str, str, tuple]]:
    """(sensor name, body, position in the body frame) of every sensor, SENSOR_NAMES order."""
    out = []
    for d in DIGITS:
        dg = spec.digit(d)
        out.append((f"{d}_tip", f"{d}_2", (0.6 * dg.lengths_m[2], 0.0, 0.9 * dg.radii_m[2])))
    th = spec.digit("thumb")
    out.append(("thumb", "thumb_1", (0.5 * th.lengths_m[1], 0.0, th.radii_m[1])))
    p = spec.palm
    out.append(("wrist", "palm", (0.0, 0.0, p.half_thickness_m)))
    out.append(("palm", "palm", (0.5 * p.length_m, 0.0, p.half_thickness_m)))
    return out


def read_sensors(data, site_ids) -> tuple[np.ndarray, np.ndarray]:
    """(8, 3) positions and (8, 4) quaternions (w, x, y, z) of the sensor sites."""
    pos = data.site_xpos[site_ids].copy()
    quat = np.array([quat_from_matrix(data.site_xmat[sid]) for sid in site_ids]).reshape(-1, 4)
    return pos, quat


def measure(pos, quat, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Apply the electromagnetic tracker's noise model to one sample."""
    p = pos + rng.normal(0.0, POSITION_RMS_M / math.sqrt(3), pos.shape)
    rv = rng.normal(0.0, math.radians(ORIENTATION_RMS_DEG) / math.sqrt(3), (len(quat), 3))
    q = np.array([quat_mul(axis_angle_quat(rv[k] / (np.linalg.norm(rv[k]) or 1.0), np.linalg.norm(rv[k])), quat[k])
                  for k in range(len(quat))]).reshape(-1, 4)
    return p, q
