"""Forward kinematics of the 26-DOF hand from the specification alone (NumPy, no MuJoCo).

Chain of every digit (report eq. 3.14: a product of rigid transforms), from the hand frame:
``T_base = Trans(base_m) Rz(yaw) Rx(roll)`` (the rest frame), then ``Rz(abduction)
Ry(flexion0)`` gives segment 0; ``Trans(L0 x) Ry(flexion1)`` segment 1; ``Trans(L1 x)
Ry(flexion2)`` segment 2; the tip is ``Trans(L2 x)`` of segment 2. Angles in radians,
:data:`models.hand.spec.JOINT_NAMES` order. Vectorised over any number of poses.

Segment geometry (:func:`cone_between`): each segment is the truncated cone tangent to the
spheres at its two ends (report eqs. 3.31-3.33), so spheres and cones form one smooth
surface.
"""

from __future__ import annotations

import math

import numpy as np

from .spec import DIGITS, HandSpec

#: Rigid bodies of the hand, in a fixed order: the palm, then 3 segments per digit.
BODY_NAMES = ("palm",) + tuple(f"{d}_{k}" for d in DIGITS for k in range(3))
#: Joint centres and tips, per digit: base, joint 1, joint 2, tip.
POINT_NAMES = tuple(f"{d}_{p}" for d in DIGITS for p in ("base", "joint1", "joint2", "tip"))


def rot_x(a):
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(a):
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(a):
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def homogeneous(R, t) -> np.ndarray:
    R = np.asarray(R, float)
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1
    return T


def digit_rest(digit) -> np.ndarray:
    """4x4 hand_from_digit-rest frame of one digit."""
    yaw, roll = np.radians(digit.rest_deg)
    return homogeneous(rot_z(yaw) @ rot_x(roll), digit.base_m)


def forward_kinematics(spec: HandSpec, angles_rad, world_from_hand=None) -> dict:
    """Frames of every body and point.

    ``angles_rad``: (20,) or (N, 20). ``world_from_hand``: (4, 4) or (N, 4, 4), identity by
    default. Returns ``{"bodies": (N, 16, 4, 4) world_from_body in BODY_NAMES order,
    "points": (N, 20, 3) in POINT_NAMES order}`` (without the N axis for a single pose).
    """
    q = np.asarray(angles_rad, float)
    single = q.ndim == 1
    q = q.reshape(-1, 20)
    n = len(q)
    W = np.broadcast_to(np.eye(4) if world_from_hand is None else np.asarray(world_from_hand, float), (n, 4, 4))
    bodies = np.zeros((n, len(BODY_NAMES), 4, 4))
    points = np.zeros((n, len(POINT_NAMES), 3))
    bodies[:, 0] = W
    for k, d in enumerate(spec.digits):
        abd, f0, f1, f2 = (q[:, 4 * k + j] for j in range(4))
        L = d.lengths_m
        T = W @ digit_rest(d) @ homogeneous(rot_z(abd) @ rot_y(f0), np.zeros((n, 3)))
        bodies[:, 1 + 3 * k] = T
        points[:, 4 * k] = T[:, :3, 3]
        for s, (flex, length) in enumerate(((f1, L[0]), (f2, L[1])), start=1):
            T = T @ homogeneous(rot_y(flex), np.tile([length, 0, 0], (n, 1)))
            bodies[:, 1 + 3 * k + s] = T
            points[:, 4 * k + s] = T[:, :3, 3]
        points[:, 4 * k + 3] = T[:, :3, 3] + T[:, :3, 0] * L[2]
    if single:
        return {"bodies": bodies[0], "points": points[0]}
    return {"bodies": bodies, "points": points}


def cone_between(r_a: float, r_b: float, length: float) -> tuple[float, float, float, float]:
    """The truncated cone tangent to a sphere of radius ``r_a`` at x = 0 and one of radius
    ``r_b`` at x = ``length``: returns ``(x0, x1, radius0, radius1)``, where it touches the
    spheres. With ``sin(phi) = (r_a - r_b) / length`` the tangent circles lie at
    ``x0 = r_a sin(phi)``, ``x1 = length + r_b sin(phi)`` with radii ``r cos(phi)``."""
    s = (r_a - r_b) / length
    if abs(s) >= 1:
        raise ValueError("the spheres' radii differ by more than the segment length")
    c = math.sqrt(1 - s * s)
    return r_a * s, length + r_b * s, r_a * c, r_b * c
