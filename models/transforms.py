"""Rotations and rigid transforms, one function for each (quaternions are (w, x, y, z);
transforms are 4x4 and named ``a_from_b``). The quaternion arithmetic is MuJoCo's own
(``mju_mulQuat``, ``mju_mat2Quat``, ``mju_quat2Mat``), so what the simulator composes here is
what MuJoCo composes in its kinematics."""

from __future__ import annotations

import math

import mujoco
import numpy as np


def quat_mul(a, b) -> np.ndarray:
    """(4,) Hamilton product ``a * b`` (rotation b, then a) of two (4,) quaternions."""
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out


def axis_angle_quat(axis, angle_rad: float) -> np.ndarray:
    """(4,) quaternion of a rotation by ``angle_rad`` about the unit (3,) ``axis``:
    ``(cos(a/2), sin(a/2) axis)``, bit for bit what ``mju_axisAngle2Quat`` gives (tested)."""
    return np.concatenate([[math.cos(angle_rad / 2)], math.sin(angle_rad / 2) * np.asarray(axis, float)])


def quat_from_euler_xyz(euler_deg) -> np.ndarray:
    """(4,) unit quaternion of intrinsic x-y-z Euler angles (degrees): first about x, then
    about the new y, then the new z."""
    q = np.array([1.0, 0, 0, 0])
    for axis, ang in zip(np.eye(3), np.radians(euler_deg)):
        q = quat_mul(q, axis_angle_quat(axis, ang))
    return q


def quat_from_matrix(R) -> np.ndarray:
    """(4,) unit quaternion of a (3, 3) rotation matrix."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, float).ravel())
    return q


def matrix_from_quat(q) -> np.ndarray:
    """(3, 3) rotation matrix of a (4,) unit quaternion."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, float))
    return R.reshape(3, 3)


def transform(R, t) -> np.ndarray:
    """(4, 4) rigid transform with rotation (3, 3) ``R`` and translation (3,) ``t``."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def transform_from_pos_quat(pos, quat) -> np.ndarray:
    """(4, 4) ``world_from_body`` of a body at ``pos`` (3,) with orientation ``quat`` (4,)."""
    return transform(matrix_from_quat(quat), pos)
