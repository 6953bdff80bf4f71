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
from numba import njit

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
    The chains are multiplied out by a compiled kernel (:func:`_chains`), the trackers'
    particles calling this for hundreds of poses at a time.
    """
    q = np.asarray(angles_rad, float)
    single = q.ndim == 1
    q = np.ascontiguousarray(q.reshape(-1, 20))
    n = len(q)
    W = np.ascontiguousarray(np.broadcast_to(np.eye(4) if world_from_hand is None else np.asarray(world_from_hand, float),
                                             (n, 4, 4)))
    rest, lengths = _chain_constants(spec)
    bodies, points = _chains(q, W, rest, lengths)
    if single:
        return {"bodies": bodies[0], "points": points[0]}
    return {"bodies": bodies, "points": points}


_CHAIN_CACHE: dict = {}


def _chain_constants(spec: HandSpec) -> tuple[np.ndarray, np.ndarray]:
    """(5, 4, 4) the digits' rest frames and (5, 3) their segment lengths, remembered per
    spec object (a spec is not changed once built)."""
    hit = _CHAIN_CACHE.get(id(spec))
    if hit is None or hit[0] is not spec:
        hit = (spec, np.stack([digit_rest(d) for d in spec.digits]), np.array([d.lengths_m for d in spec.digits], float))
        if len(_CHAIN_CACHE) > 64:
            _CHAIN_CACHE.clear()
        _CHAIN_CACHE[id(spec)] = hit
    return hit[1], hit[2]


@njit(cache=True)
def _chains(q, W, rest, lengths):
    """(N, 16, 4, 4) bodies and (N, 20, 3) points of the module docstring's chains: per digit
    ``W rest Rz(abduction) Ry(flexion0)``, then ``Trans(L x) Ry(flexion)`` twice, the tip
    ``L2`` along the last segment's x axis."""
    n = q.shape[0]
    bodies = np.zeros((n, 16, 4, 4))
    points = np.zeros((n, 20, 3))
    T = np.empty((4, 4))
    for i in range(n):
        bodies[i, 0] = W[i]
        for k in range(5):
            WR = W[i] @ rest[k]
            a, f = q[i, 4 * k], q[i, 4 * k + 1]
            ca, sa, cf, sf = np.cos(a), np.sin(a), np.cos(f), np.sin(f)
            # Rz(a) Ry(f)
            R = np.array([[ca * cf, -sa, ca * sf], [sa * cf, ca, sa * sf], [-sf, 0.0, cf]])
            for r in range(4):
                for c in range(3):
                    T[r, c] = WR[r, 0] * R[0, c] + WR[r, 1] * R[1, c] + WR[r, 2] * R[2, c]
                T[r, 3] = WR[r, 3]
            bodies[i, 1 + 3 * k] = T
            points[i, 4 * k] = T[:3, 3]
            for s in range(1, 3):
                L = lengths[k, s - 1]
                g = q[i, 4 * k + 1 + s]
                cg, sg = np.cos(g), np.sin(g)
                for r in range(4):
                    t0, t1, t2, t3 = T[r, 0], T[r, 1], T[r, 2], T[r, 3]
                    # T @ [[cg, 0, sg, L], [0, 1, 0, 0], [-sg, 0, cg, 0], [0, 0, 0, 1]]
                    T[r, 0] = t0 * cg - t2 * sg
                    T[r, 2] = t0 * sg + t2 * cg
                    T[r, 3] = t0 * L + t3
                    T[r, 1] = t1
                bodies[i, 1 + 3 * k + s] = T
                points[i, 4 * k + s] = T[:3, 3]
            L2 = lengths[k, 2]
            for c in range(3):
                points[i, 4 * k + 3, c] = T[c, 3] + T[c, 0] * L2
    return bodies, points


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
