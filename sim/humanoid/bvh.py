"""BVH motion files onto the humanoid.

:func:`read_bvh` parses a BVH file (HIERARCHY and MOTION sections); every error names the
file and the line. :class:`BvhMotion` turns it into the humanoid's 30 joint angles and
root yaw at any time (linear interpolation between frames).

Conventions (the choices this importer makes):

- BVH axes are Y up, Z the way the character faces, X to its left; ours are z up, x
  forward, y left, so ``ours = C @ bvh`` with C mapping (X, Y, Z) to (y, z, x).
- The BVH rest pose (all channels zero) must be the humanoid's zero pose: upright, arms
  hanging, palms to the thighs. A file whose rest pose differs (a T-pose) is supported by
  ``rest_deg`` in the mapping: our angles of the BVH rest pose, composed in front of each
  frame's rotation.
- Joints map by name (:data:`DEFAULT_MAP`, or a mapping given by the caller). BVH joints
  without a counterpart (a clavicle, a second spine joint) fold into the next mapped joint
  below them: each mapped joint takes its rotation relative to the nearest mapped ancestor.
- Each rotation becomes our hinge angles by bounded least squares on the rotation matrix
  (exact for the 3-DOF joints within their limits; the nearest rotation the 1- and 2-DOF
  joints can make otherwise), clipped to the person's limits.
- The root keeps the hips' yaw about the vertical and drops their tilt (the humanoid's root
  turns about z only; its height comes from the feet, as for every motion).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from .mjcf import _axis
from models.humanoid.spec import JOINT_DOFS, JOINT_NAMES, HumanoidSpec
from models.specfile import read_text

C = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # ours_from_bvh

#: Our joint (``side_joint`` or trunk joint) -> BVH joint name, for CMU / Motionbuilder names.
DEFAULT_MAP = {"waist": "Spine", "neck": "Neck"} | {
    f"{s}_{j}": f"{s.capitalize()}{b}" for s in ("left", "right")
    for j, b in (("shoulder", "Arm"), ("elbow", "ForeArm"), ("wrist", "Hand"), ("hip", "UpLeg"), ("knee", "Leg"),
                 ("ankle", "Foot"))}


class BvhError(ValueError):
    """A malformed or unusable BVH file: the message names the file and the line or joint."""


@dataclass
class BvhJoint:
    name: str
    parent: int  # index, -1 for the root
    offset: np.ndarray
    channels: list  # e.g. ["Xposition", ..., "Zrotation", "Xrotation", "Yrotation"]
    first_channel: int = 0


@dataclass
class Bvh:
    joints: list
    frame_time_s: float
    frames: np.ndarray  # (F, channels)
    source: str

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise BvhError(f"{self.source}: no joint named {name!r} (joints: {', '.join(j.name for j in self.joints)})")

    def world_rotations(self, frame: np.ndarray) -> np.ndarray:
        """(J, 3, 3) BVH-frame rotation of every joint's segment at one frame's channels."""
        W = np.zeros((len(self.joints), 3, 3))
        for i, j in enumerate(self.joints):
            rot = [(c[0].lower(), frame[j.first_channel + k]) for k, c in enumerate(j.channels) if c.endswith("rotation")]
            R = Rotation.from_euler("".join(a.upper() for a, _ in rot), [v for _, v in rot], degrees=True).as_matrix() \
                if rot else np.eye(3)
            W[i] = R if j.parent < 0 else W[j.parent] @ R
        return W


def read_bvh(path) -> Bvh:
    path = Path(path)
    src = str(path)
    lines = read_text(path, "BVH file", BvhError, "BVH").splitlines()
    tokens = [(n + 1, t) for n, line in enumerate(lines) for t in line.split()]
    pos = 0

    def take(expect=None):
        nonlocal pos
        if pos >= len(tokens):
            raise BvhError(f"{src}: line {len(lines)}: the file ends early" + (f" (expected {expect})" if expect else ""))
        n, t = tokens[pos]
        pos += 1
        if expect is not None and t.upper() != expect.upper():
            raise BvhError(f"{src}: line {n}: expected {expect}, found {t!r}")
        return n, t

    def number():
        n, t = take()
        try:
            return float(t)
        except ValueError:
            raise BvhError(f"{src}: line {n}: expected a number, found {t!r}") from None

    take("HIERARCHY")
    joints: list[BvhJoint] = []
    stack: list[int] = []
    n_channels = 0
    take("ROOT")
    _, name = take()
    while True:
        take("{")
        take("OFFSET")
        offset = np.array([number() for _ in range(3)])
        chans: list = []
        n, t = tokens[pos]
        if t.upper() == "CHANNELS":
            take()
            k = int(number())
            chans = [take()[1] for _ in range(k)]
            for c in chans:
                if c.lower() not in {f"{a}{kind}" for a in "xyz" for kind in ("position", "rotation")}:
                    raise BvhError(f"{src}: line {n}: unknown channel {c!r}")
        joints.append(BvhJoint(name, stack[-1] if stack else -1, offset, chans, n_channels))
        n_channels += len(chans)
        stack.append(len(joints) - 1)
        while True:  # children, end sites and closing braces
            n, t = take()
            if t.upper() == "JOINT":
                _, name = take()
                break
            if t.upper() == "END":
                take("Site")
                take("{")
                take("OFFSET")
                [number() for _ in range(3)]
                take("}")
                continue
            if t == "}":
                stack.pop()
                if not stack:
                    break
                continue
            raise BvhError(f"{src}: line {n}: expected JOINT, End Site or }}, found {t!r}")
        if not stack:
            break
    take("MOTION")
    take("Frames:")
    n_frames = int(number())
    take("Frame")
    take("Time:")
    dt = number()
    if not dt > 0:
        raise BvhError(f"{src}: Frame Time: must be positive, got {dt:g}")
    values = [number() for _ in range(n_frames * n_channels)]
    if pos != len(tokens):
        raise BvhError(f"{src}: line {tokens[pos][0]}: more values than {n_frames} frames x {n_channels} channels")
    if n_frames < 1:
        raise BvhError(f"{src}: Frames: the file has no frames")
    return Bvh(joints, dt, np.array(values).reshape(n_frames, n_channels), src)


def _hinges(joint: str, side: str | None) -> list[np.ndarray]:
    return [np.array([float(v) for v in _axis(joint, d, side).split()]) for d in JOINT_DOFS[joint]]


def hinge_rotation(axes, angles_rad) -> np.ndarray:
    """R = R(a1, t1) R(a2, t2) ...: MuJoCo's composition of a body's hinges (first outermost)."""
    R = np.eye(3)
    for a, t in zip(axes, angles_rad):
        R = R @ Rotation.from_rotvec(a * t).as_matrix()
    return R


class BvhMotion:
    """A BVH file as the humanoid's motion (see the module docstring)."""

    def __init__(self, bvh: Bvh, spec: HumanoidSpec, mapping: dict | None = None, *, rest_deg: dict | None = None):
        self.bvh = bvh
        mapping = dict(DEFAULT_MAP if mapping is None else mapping)
        self.duration_s = (len(bvh.frames) - 1) * bvh.frame_time_s
        idx = {ours: bvh.index(name) for ours, name in mapping.items()}
        root = next(i for i, j in enumerate(bvh.joints) if j.parent < 0)
        mapped = set(idx.values())

        def mapped_parent(i):
            p = bvh.joints[i].parent
            while p >= 0 and p not in mapped and p != root:
                p = bvh.joints[p].parent
            return root if p < 0 else p

        lim = {n: np.radians(spec.limit(n)) for n in JOINT_NAMES}
        rest_deg = rest_deg or {}
        angles = np.zeros((len(bvh.frames), len(JOINT_NAMES)))
        yaw = np.zeros(len(bvh.frames))
        for f, frame in enumerate(bvh.frames):
            W = bvh.world_rotations(frame)
            R0 = C @ W[root] @ C.T
            yaw[f] = math.atan2(R0[1, 0], R0[0, 0])
            for ours, i in idx.items():
                side, joint = (ours.split("_", 1) if "_" in ours else (None, ours))
                axes = _hinges(joint, side)
                names = [f"{ours}_{d}" for d in JOINT_DOFS[joint]]
                rel = C @ (W[mapped_parent(i)].T @ W[i]) @ C.T
                if ours in rest_deg:
                    rel = hinge_rotation(axes, np.radians(rest_deg[ours])) @ rel
                lo = np.array([lim[n][0] for n in names])
                hi = np.array([lim[n][1] for n in names])
                x0 = np.clip(angles[f - 1, [JOINT_NAMES.index(n) for n in names]] if f else np.zeros(len(axes)),
                             lo, hi)
                sol = least_squares(lambda t, axes=axes, rel=rel: (hinge_rotation(axes, t) - rel).ravel(), x0, bounds=(lo, hi),
                                    xtol=1e-14, ftol=1e-14, gtol=1e-14)
                angles[f, [JOINT_NAMES.index(n) for n in names]] = sol.x
        self._angles = angles
        self._yaw = np.unwrap(yaw)

    def _interp(self, table, t):
        x = np.clip(t / self.bvh.frame_time_s, 0, len(table) - 1)
        i = min(int(x), len(table) - 2) if len(table) > 1 else 0
        w = x - i if len(table) > 1 else 0.0
        return table[i] * (1 - w) + table[min(i + 1, len(table) - 1)] * w

    def angles_deg(self, t: float) -> dict:
        return dict(zip(JOINT_NAMES, np.degrees(self._interp(self._angles, t))))

    def yaw_rad(self, t: float) -> float:
        return float(self._interp(self._yaw, t))
