"""Parametrised human motions, played kinematically (no motion-capture files).

A motion is a function of its own time ``tau`` (seconds from its start) giving joint angles
in degrees (:data:`models.humanoid.spec.JOINT_NAMES`; missing joints are 0, the upright stance)
and a root yaw. :class:`MotionSequence` plays a list of them one after the other; each
motion blends in from where the previous one ended over ``blend_s`` with a minimum-jerk
weight, so angles and their rates are continuous. Angles are clipped to the person's limits.

Library (:data:`LIBRARY`; parameters with their defaults in :data:`PARAMS`):

============= ===========================================================================
stance        relaxed upright stance, arms hanging slightly away from the body (the ICRA
              paper's initialisation pose)
wave          one arm (or both) raised sideways, the forearm swinging at ``rate_hz``
reach         one arm reaching forward-sideways to ``yaw_deg`` and ``pitch_deg``
point         one arm pointing, straight at shoulder height, to ``yaw_deg``
cross_arms    both forearms crossing in front of the chest (left above right)
fold_arms     arms folded: forearms horizontal in front of the belly, hands at the elbows
knee_bend     both knees bending to ``depth_deg`` and back, ``rate_hz`` times a second
one_leg       standing on one leg, the other's calf folded up behind (``side``: the lifted leg)
turn          turning in place by ``yaw_deg`` over the motion's duration
walk_on_spot  alternate hip and knee lifts at ``rate_hz`` steps a second, arms swinging
hands_face    the left hand, then the right, raised before the face and swept across it at
              ``rate_hz``
hands_chest   the right hand held before the chest, the left one (nearer the camera)
              sweeping over it at ``rate_hz``
============= ===========================================================================

The last two are the skin-blob motions of section 2.3: seen from the front, the face and
hand regions touch, overlap and separate again.

``speed`` multiplies every rate and shortens every ramp (fast motions: speed > 1).

``bvh`` plays a BVH file (``file``; :mod:`sim.humanoid.bvh`) at ``speed`` times its own
rate, holding its last frame to the end of the segment; the root turns by the file's hips
yaw relative to its first frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.humanoid.spec import JOINT_NAMES, HumanoidSpec

PARAMS = {"arm": "right", "side": "left", "yaw_deg": 0.0, "pitch_deg": 0.0, "depth_deg": 60.0,
          "rate_hz": 1.0, "speed": 1.0}
ARMS = ("left", "right", "both")
SIDES = ("left", "right")


def smooth(x):
    """Minimum-jerk weight: 0 at x <= 0, 1 at x >= 1, zero rate and acceleration at both ends."""
    x = min(max(x, 0.0), 1.0)
    return x * x * x * (10 - 15 * x + 6 * x * x)


def _stance() -> dict:
    return {"left_shoulder_abduction": 6, "right_shoulder_abduction": 6, "left_elbow_flexion": 10,
            "right_elbow_flexion": 10}


def _ramp(tau, duration, speed, ramp_s=0.6):
    """0 -> 1 over the first ramp, 1 -> 0 over the last (the motion returns to the stance)."""
    r = ramp_s / speed
    r = min(r, duration / 2)
    return smooth(tau / r) * smooth((duration - tau) / r)


def _arms(arm):
    return SIDES if arm == "both" else (arm,)


def _wave(tau, dur, p):
    a = _stance()
    k = _ramp(tau, dur, p["speed"])
    for s in _arms(p["arm"]):
        a[f"{s}_shoulder_abduction"] = 6 + k * 124
        a[f"{s}_shoulder_flexion"] = k * 15
        a[f"{s}_shoulder_rotation"] = k * 70
        a[f"{s}_elbow_flexion"] = 10 + k * (55 + 30 * math.sin(2 * math.pi * p["rate_hz"] * p["speed"] * tau))
    return a


def _reach(tau, dur, p, straight=False):
    """The arm raised forward to shoulder height (plus ``pitch_deg``), then swung horizontally
    by ``yaw_deg`` towards its own side (negative: across the body): with the shoulder flexed
    by 90 degrees its abduction is that horizontal swing."""
    a = _stance()
    k = _ramp(tau, dur, p["speed"])
    s = p["arm"] if p["arm"] != "both" else "right"
    a[f"{s}_shoulder_flexion"] = k * (90.0 + (0.0 if straight else p["pitch_deg"]))
    a[f"{s}_shoulder_abduction"] = 6 + k * (p["yaw_deg"] - 6)
    a[f"{s}_elbow_flexion"] = 10 * (1 - k) + (0 if straight else 5) * k
    return a


def _arms_in_front(tau, dur, p, table, abduction):
    """Both forearms brought across the front: per side (shoulder flexion, rotation, elbow
    flexion) in degrees at full ramp."""
    a = _stance()
    k = _ramp(tau, dur, p["speed"])
    for s, fl, rot, el in table:
        a[f"{s}_shoulder_flexion"] = k * fl
        a[f"{s}_shoulder_abduction"] = 6 + k * abduction
        a[f"{s}_shoulder_rotation"] = k * rot
        a[f"{s}_elbow_flexion"] = 10 + k * el
    return a


def _cross(tau, dur, p):
    # the left forearm crosses above the right; the right hand stays below the left forearm
    return _arms_in_front(tau, dur, p, (("left", 88, -60, 100), ("right", 45, -45, 95)), 4)


def _fold(tau, dur, p):
    # the left forearm above the right, both clear of the belly
    return _arms_in_front(tau, dur, p, (("left", 55, -70, 95), ("right", 30, -52, 85)), 10)


def _knee_bend(tau, dur, p):
    a = _stance()
    k = _ramp(tau, dur, p["speed"])
    c = 0.5 - 0.5 * math.cos(2 * math.pi * p["rate_hz"] * p["speed"] * tau)
    d = k * c * p["depth_deg"]
    for s in SIDES:
        a[f"{s}_hip_flexion"] = d * 0.8
        a[f"{s}_knee_flexion"] = d * 1.6
        a[f"{s}_ankle_flexion"] = -d * 0.7
        a[f"{s}_shoulder_flexion"] = d * 0.6
    a["waist_flexion"] = d * 0.3
    return a


def _one_leg(tau, dur, p):
    a = _stance()
    k = _ramp(tau, dur, p["speed"])
    s = p["side"]
    a[f"{s}_knee_flexion"] = k * 100
    a[f"{s}_hip_flexion"] = k * 5
    other = "right" if s == "left" else "left"
    a[f"{other}_shoulder_abduction"] = 6 + k * 20
    return a


def _turn(tau, dur, p):
    return _stance()


def _walk(tau, dur, p):
    a = _stance()
    k = _ramp(tau, dur, p["speed"], 0.4)
    ph = 2 * math.pi * p["rate_hz"] * p["speed"] * tau / 2  # a step per half cycle
    for s, sign in (("left", 1), ("right", -1)):
        lift = max(0.0, sign * math.sin(ph))
        a[f"{s}_hip_flexion"] = k * 40 * lift
        a[f"{s}_knee_flexion"] = k * 70 * lift
        a[f"{s}_shoulder_flexion"] = -k * 20 * sign * math.sin(ph)
    return a


def _sweep_arm(a, s, k, k_sweep, sweep, flexion, elbow):
    """One arm raised by ``k`` to (shoulder ``flexion``, ``elbow``), its hand swept towards and
    past the mid-line by internal rotation (``sweep`` 0..1, weighted by ``k_sweep``)."""
    a[f"{s}_shoulder_flexion"] = k * flexion
    a[f"{s}_shoulder_abduction"] = 6 + k * 4
    a[f"{s}_shoulder_rotation"] = -k * 10 - k_sweep * 55 * sweep
    a[f"{s}_elbow_flexion"] = 10 + k * elbow


def _hands_face(tau, dur, p):
    """The left hand, then the right, raised before the face (shoulder flexed 62 degrees, the
    forearm up) and swept across it by horizontal adduction at ``rate_hz``."""
    a = _stance()
    half = dur / 2
    for s, t0 in (("left", 0.0), ("right", half)):
        x = tau - t0
        if 0 <= x <= half:
            k = _ramp(x, half, p["speed"], 0.5)
            sweep = smooth(2 * k - 1) * (0.5 - 0.5 * math.cos(2 * math.pi * p["rate_hz"] * p["speed"] * x))
            a[f"{s}_shoulder_flexion"] = k * 62
            a[f"{s}_shoulder_abduction"] = 6 + k * 6 - 48 * sweep
            a[f"{s}_elbow_flexion"] = 10 + k * 105
    return a


def _hands_chest(tau, dur, p):
    """The right hand held before the chest, the left hand nearer the camera sweeping over it."""
    a = _stance()
    k = _ramp(tau, dur, p["speed"])
    w = 2 * math.pi * p["rate_hz"] * p["speed"] * tau
    _sweep_arm(a, "right", k, k, 0.45, 15, 80)
    _sweep_arm(a, "left", k, smooth(2 * k - 1), 0.5 - 0.5 * math.cos(w), 65, 15)
    return a


LIBRARY = {"stance": lambda t, d, p: _stance(), "wave": _wave, "reach": _reach,
           "point": lambda t, d, p: _reach(t, d, p, straight=True), "cross_arms": _cross, "fold_arms": _fold,
           "knee_bend": _knee_bend, "one_leg": _one_leg, "turn": _turn, "walk_on_spot": _walk,
           "hands_face": _hands_face, "hands_chest": _hands_chest}


@dataclass(frozen=True)
class Segment:
    kind: str
    duration_s: float
    params: dict


class MotionSequence:
    """Motions played one after another (see the module docstring).

    ``angles_rad(t)`` gives the 30 joint angles at time ``t`` (before the first motion: its
    start; after the last: its end) and ``yaw_rad(t)`` the root's yaw, which every ``turn``
    adds to (smoothly over its duration)."""

    def __init__(self, segments, spec: HumanoidSpec, blend_s: float = 0.3):
        self.segments = tuple(segments)
        self.blend_s = blend_s
        self.starts = np.concatenate([[0.0], np.cumsum([s.duration_s for s in self.segments])])
        lim = np.array([spec.limit(n) for n in JOINT_NAMES], float)
        self._lo, self._hi = lim[:, 0], lim[:, 1]
        from .bvh import BvhMotion, read_bvh

        self._bvh = {i: BvhMotion(read_bvh(s.params["file"]), spec) for i, s in enumerate(self.segments)
                     if s.kind == "bvh"}

    @property
    def duration_s(self) -> float:
        return float(self.starts[-1])

    def _raw(self, i, tau) -> np.ndarray:
        seg = self.segments[i]
        tau = min(max(tau, 0.0), seg.duration_s)
        if seg.kind == "bvh":
            a = self._bvh[i].angles_deg(tau * seg.params["speed"])
        else:
            a = LIBRARY[seg.kind](tau, seg.duration_s, seg.params)
        unknown = set(a) - set(JOINT_NAMES)
        if unknown:
            raise KeyError(f"motion {seg.kind} sets unknown joints {sorted(unknown)}")
        return np.array([a.get(n, 0.0) for n in JOINT_NAMES])

    def angles_deg(self, t: float) -> np.ndarray:
        if not self.segments:
            return np.clip(np.array([_stance().get(n, 0.0) for n in JOINT_NAMES]), self._lo, self._hi)
        i = int(np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.segments) - 1))
        tau = t - self.starts[i]
        q = self._raw(i, tau)
        if i > 0 and tau < self.blend_s:
            w = smooth(tau / self.blend_s)
            q = (1 - w) * self._raw(i - 1, self.segments[i - 1].duration_s) + w * q
        return np.clip(q, self._lo, self._hi)

    def angles_rad(self, t: float) -> np.ndarray:
        return np.radians(self.angles_deg(t))

    def yaw_rad(self, t: float) -> float:
        yaw = 0.0
        for i, (seg, t0) in enumerate(zip(self.segments, self.starts)):
            if seg.kind == "turn":
                yaw += math.radians(seg.params["yaw_deg"]) * smooth((t - t0) / seg.duration_s)
            elif seg.kind == "bvh" and t > t0:
                b, sp = self._bvh[i], seg.params["speed"]
                yaw += b.yaw_rad(min(t - t0, seg.duration_s) * sp) - b.yaw_rad(0.0)
        return yaw
