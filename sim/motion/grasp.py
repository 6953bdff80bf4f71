"""Grasp programs: the trial protocol of the grasp study (report section 3.3), executed by
the physics.

Protocol of one trial. The hand waits open, palm up, in front of the object (``go_time_s``),
then reaches along a minimum-jerk path through a raised via-point to a pre-grasp pose (4 cm
short of the object for the side grasp, 6 cm above it for grasps from above), pre-shaping
the digits on the way; approaches; closes the digits (their position targets go beyond the
object, so the actuators press on it with the remaining error); lifts the palm by
``lift_m``; and holds. The object is held by contacts and friction only: nothing attaches it
to the hand.

Grasp types and where they apply (:data:`GRASPS`):

======== ==================================================================
cup       cylindrical (around the body, palm on its side, the handle towards the wrist),
          spherical (over the rim from above)
cylinder  cylindrical (around the side), spherical (over the top)
box       spherical (from above: thumb on one 120 x 80 face, the fingers on the other,
          across its 60 mm width; the box stands on a long narrow face)
matchbox  pinch (thumb and index tips across its 36 mm width)
======== ==================================================================

Hand shapes. The cylindrical and spherical grasps of the cup and the cylinder use the joint
targets of :data:`SHAPES`, tuned by hand against the physics, with the object placed as
:data:`PLACEMENTS` says. The pinch and the box's grasp are *opposition* grasps
(:data:`OPPOSITIONS`): their targets come from each participant's own kinematics by inverse
kinematics (:func:`opposition_shapes`), so a small hand and a large one both bring thumb and
partner to the object's faces.

Trial-to-trial variability, drawn from the trial's generator: via-point offsets (sd 1.5 cm),
phase durations (+-10 %), grasp height (sd 4 mm side, 2 mm from above) and approach
direction (sd 6 degrees).

Success (:func:`judge`) is checked, not assumed: the object rises at least 3 cm, stays within
5 mm of where it sat relative to the palm over the last 0.5 s, and at least three digits
(two for a pinch) touch it at the end. Measured over the default study set (20 trials x 5
participants of each case): see BENCHMARKS.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.hand.kinematics import forward_kinematics
from models.transforms import matrix_from_quat, quat_from_matrix
from models.hand.spec import DIGITS, JOINT_NAMES

from ..hand.ik import TIP_INDEX, solve_tips
from .trajectory import JointPath, PosePath, slerp

GRASPS = {"cup": ("cylindrical", "spherical"), "cylinder": ("cylindrical", "spherical"),
          "box": ("spherical",), "matchbox": ("pinch",)}
GRASP_TYPES = ("cylindrical", "spherical", "pinch")
LIFT_MIN_M, SLIP_MAX_M, HOLD_S = 0.03, 0.005, 0.5

#: Object extents the planner needs: (radius or half-width across the grasp, height), metres,
#: matching models/objects/.
_OBJECT_SIZE = {"cup": (0.040, 0.095), "cylinder": (0.030, 0.120), "box": (0.030, 0.080), "matchbox": (0.018, 0.016)}


def _quat_from_axes(x, y, z) -> np.ndarray:
    """(4,) orientation of a frame with axes x, y, z (world)."""
    return quat_from_matrix(np.column_stack([x, y, z]))


def _deg(d: dict) -> np.ndarray:
    return np.radians([d.get(n, 0.0) for n in JOINT_NAMES])


def _shape(thumb, fingers, splay=(8, 0, -6, -14)) -> dict:
    out = {}
    for k, j in enumerate(("abduction", "flexion0", "flexion1", "flexion2")):
        out[f"thumb_{j}"] = thumb[k]
    for d, s in zip(DIGITS[1:], splay):
        out[f"{d}_abduction"] = s
        for k, j in enumerate(("flexion0", "flexion1", "flexion2")):
            out[f"{d}_{j}"] = fingers[k]
    return out


_SPHERICAL_SPLAY, _SPHERICAL_CLOSED = (14, 2, -10, -22), _shape((40, 45, 50, 60), (60, 80, 60), (12, 2, -8, -18))

#: Joint targets in degrees: pre-shape (open for the grasp) and closed (beyond contact), per
#: grasp type; an ``(grasp, object)`` entry overrides its grasp type's for that object.
#:
#: The spherical pre-shape opens the hand the way a person does, a few centimetres beyond the
#: object (the maximum grip aperture of natural prehension exceeds the object's size by a
#: margin, Jeannerod 1984, "The timing of natural prehension movements"), not as wide as the
#: hand goes: thumb abducted and flexed at all three joints, fingers curved. With the object's
#: axis under the finger MCPs (:data:`PLACEMENTS`), the tips end 60-69 mm from it for the
#: 40 mm cup (the thumb's 63 mm: 23 mm outside the rim, which the tip sphere's 9 mm and the
#: trial's jitter need to clear it on the way down; a thumb at (55, 5, 25, 30) with the old
#: straight fingers knocked the cup over in 11 of 100 trials of check-grasps), the thumb 47 mm
#: for the 30 mm cylinder (at (60, 15, 25, 35) it held 16 of 40). The first version held
#: the thumb straight (abduction 55, nothing flexed) and the fingers nearly so: tips 83-108 mm
#: from the axis, thumb and index tips 148 mm apart over the 80 mm cup, a pose no one makes;
#: a pretrained hand-landmark detector drew that thumb at 0.62 of its length
#: (bench/bench_external_detector.py).
SHAPES = {
    "cylindrical": (_shape((55, -12, 0, 0), (0, 5, 5)), _shape((35, 40, 60, 60), (75, 95, 70), (4, 0, -3, -6))),
    "spherical": (_shape((60, 5, 20, 25), (30, 30, 15), _SPHERICAL_SPLAY), _SPHERICAL_CLOSED),
    ("spherical", "cylinder"): (_shape((60, 10, 25, 30), (30, 30, 15), _SPHERICAL_SPLAY), _SPHERICAL_CLOSED),
}


@dataclass(frozen=True)
class Opposition:
    """A grasp whose joint targets come from the participant's own inverse kinematics
    (:func:`opposition_shapes`): the tips of the thumb and of ``partner`` open ``open_m``
    wider than the object in the pre-shape and close ``squeeze_m`` narrower (the actuators
    press with the rest), from a person's pinch posture. With ``follow`` the other fingers close
    to put their tips where the partner's is (as near as they reach: a whole-hand grasp),
    otherwise they curl out of the way (:data:`_CURLED`)."""

    partner: str
    follow: bool
    open_m: float = 0.030
    squeeze_m: float = 0.014


OPPOSITIONS = {
    ("pinch", "matchbox"): Opposition("index", follow=False),
    # squeezing harder than the pinch keeps the 0.15 kg box from sagging in the fingers
    ("spherical", "box"): Opposition("middle", follow=True, squeeze_m=0.035),
}
#: Where the opposition's inverse kinematics starts, which with its weak pull towards the start
#: (``solve_tips``'s regulariser) sets the posture: a person's pinch seen from the side, the
#: thumb abducted and flexed at its base, its MCP and IP joints a little (not hooked), the partner
#: flexed most at its PIP. The first version started nearly straight and held the tips' line
#: parallel to the palm 50 mm below it: the thumb could only reach it hooked (MCP at its 60 degree
#: limit, IP 51-57), and a pretrained hand-landmark detector missed that thumb by twice the
#: other fingers' error (bench/bench_external_detector.py).
_OPPOSITION_START = _shape((60, 25, 20, 20), (10, 15, 10), (5, 0, -5, -10))
_PARTNER_START = (0, 35, 45, 18)
#: The other fingers of a pinch, curled out of the way of the object and of the table.
_CURLED = (0, 60, 80, 40)


def opposition_shapes(hand_spec, width_m: float, opp: Opposition) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Pre-shape and closed joint targets (radians) of an opposition grasp across
    ``width_m`` (see :class:`Opposition`), the point midway between the two tips (hand
    frame), which the planner puts at the object's centre, and the hand's pitch (radians).

    The pre-shape's tips are ``width_m + open_m`` apart in the hand's x-z plane (the partner
    ahead of the thumb, both at the same y), their midpoint drawn towards the partner's base
    line (weight 0.3) so that the partner does not cross under its neighbour; the rest of the
    posture is the start's (:data:`_OPPOSITION_START`), kept by the solver's pull towards it.
    The tips' line then leans out of the palm's plane by the pitch (the partner's tip nearer
    the palm than the thumb's): the planner turns the hand by it about its y axis, fingers
    down, so that the line lies level across the object, as a person's hand leans into a
    pinch from above. The closed shape keeps the pre-shape's midpoint and line, so the tips
    close on it from both sides; its target lies beyond the object's faces and may be out of
    reach (the actuators press towards it)."""
    y_base = hand_spec.digit(opp.partner).base_m[1]
    k = DIGITS.index(opp.partner)
    start = _deg(_OPPOSITION_START)
    start[4 * k:4 * k + 4] = np.radians(_PARTNER_START)
    if not opp.follow:
        for j, d in enumerate(DIGITS):
            if j and d != opp.partner:
                start[4 * j + 1:4 * j + 4] = np.radians(_CURLED[1:])

    def opened(t):
        d, mid = t[opp.partner] - t["thumb"], (t[opp.partner] + t["thumb"]) / 2
        return np.array([math.hypot(d[0], d[2]) - (width_m + opp.open_m), d[1], 0.3 * (mid[1] - y_base)])

    digits = ("thumb", opp.partner)
    pre = solve_tips(hand_spec, opened, digits, q0=start)
    pts = forward_kinematics(hand_spec, pre)["points"]
    tip, thumb = pts[TIP_INDEX[opp.partner]], pts[TIP_INDEX["thumb"]]
    mid, d = (tip + thumb) / 2, tip - thumb
    pitch = math.atan2(d[2], d[0])
    line = np.array([math.cos(pitch), 0.0, math.sin(pitch)])
    closed = solve_tips(hand_spec, lambda t: np.r_[t[opp.partner] - t["thumb"] - (width_m - opp.squeeze_m) * line,
                                                   (t[opp.partner] + t["thumb"]) / 2 - mid],
                        digits, q0=pre, tol_mm=None)
    if opp.follow:  # the other fingers' tips as close as they reach to the partner's
        tip = forward_kinematics(hand_spec, closed)["points"][TIP_INDEX[opp.partner]]
        for d in DIGITS[1:]:
            if d != opp.partner:
                closed = solve_tips(hand_spec, lambda t, d=d: t[d][[0, 2]] - tip[[0, 2]], (d,), q0=closed, tol_mm=None)
    return pre, closed, mid, pitch


@dataclass(frozen=True)
class Placement:
    """Where the object sits in the hand at the grasp.

    ``palm_frac``: the point of the palm's surface (as a fraction of the palm's length from
    the wrist) that is put against the object (side grasps) or above its top (grasps from
    above). ``height_frac``: side grasps hold the object at this fraction of its height,
    opposition grasps put their tips' midpoint there (their palm point is that midpoint).
    ``clearance_m``: the gap left between palm and object at the grasp pose (side) or above
    the object's top (from above)."""

    palm_frac: float
    clearance_m: float
    height_frac: float = 0.45


PLACEMENTS = {
    ("cylindrical", "cylinder"): Placement(0.65, 0.004),
    ("cylindrical", "cup"): Placement(0.80, 0.004),
    ("spherical", "cylinder"): Placement(1.0, 0.012),
    ("spherical", "cup"): Placement(1.0, 0.012),
    ("spherical", "box"): Placement(0.0, 0.0, height_frac=0.625),  # the tips 30 mm below its top
    ("pinch", "matchbox"): Placement(0.0, 0.0, height_frac=0.55),  # the tips' midpoint at 55 % of its height
}


def shapes_for(grasp: str, object_type: str) -> tuple[dict, dict]:
    return SHAPES.get((grasp, object_type), SHAPES[grasp])


@dataclass(frozen=True)
class GraspProgram:
    """What the hand does over time: palm pose path and joint targets."""

    grasp: str
    object_name: str
    go_time_s: float
    close_start_s: float
    lift_start_s: float
    hold_start_s: float
    palm: PosePath  # pose of the hand frame (the palm body) in the world
    joints: JointPath  # targets of the 20 position actuators
    via_time_s: float = math.nan  # when the palm passes the raised via-point
    pregrasp_time_s: float = math.nan  # when it reaches the pre-grasp pose

    def apply(self, scene, data):
        """Set the mocap target and the actuator targets for time ``data.time``."""
        h = scene.hand
        p, q = self.palm.at(data.time)
        data.mocap_pos[h.mocap_id] = p
        data.mocap_quat[h.mocap_id] = q
        data.ctrl[h.actuator_ids] = np.clip(self.joints.at(data.time), h.spec.limits_rad[:, 0], h.spec.limits_rad[:, 1])

    def summary(self) -> dict:
        return {"grasp": self.grasp, "object": self.object_name, "go_time_s": self.go_time_s,
                "close_start_s": self.close_start_s, "lift_start_s": self.lift_start_s,
                "hold_start_s": self.hold_start_s, "via_time_s": self.via_time_s,
                "pregrasp_time_s": self.pregrasp_time_s}


def plan(grasp: str, object_type: str, object_name: str, *, object_pos, object_yaw_rad: float, hand_spec,
         rng: np.random.Generator, go_time_s: float = 0.3, lift_m: float = 0.05,
         approach_deg: float = 90.0, speed: float = 1.0) -> GraspProgram:
    """Plan one trial of ``grasp`` on an object standing at ``object_pos`` (base centre).

    ``approach_deg``: the horizontal direction the hand comes from, measured like a yaw
    (90: from +y, the subject sitting on the +y side of the table). ``speed``: every phase
    takes ``1 / speed`` of its time (the trial's random draws are the same at any speed)."""
    if grasp not in GRASPS.get(object_type, ()):
        raise ValueError(f"a {grasp} grasp does not apply to a {object_type} "
                         f"(it takes: {', '.join(GRASPS.get(object_type, ())) or 'none'})")
    radius, height = _OBJECT_SIZE[object_type]
    ang = math.radians(approach_deg + rng.normal(0, 6))
    a = -np.array([math.cos(ang), math.sin(ang), 0.0])  # direction of travel, towards the object
    up = np.array([0.0, 0, 1])
    base = np.asarray(object_pos, float)
    p = hand_spec.palm
    jit = lambda sd: rng.normal(0, sd)  # noqa: E731
    if not speed > 0:
        raise ValueError(f"grasp speed must be positive, got {speed}")
    dur = lambda t: t * rng.uniform(0.9, 1.1) / speed  # noqa: E731  (the same draws at any speed)

    # grasp pose of the hand frame
    pl = PLACEMENTS[(grasp, object_type)]
    palm_point = np.array([pl.palm_frac * p.length_m, 0.0, -p.half_thickness_m])
    if grasp == "cylindrical":
        z_h = -a  # palm (-z) faces the object
        y_h = up  # thumb up
        x_h = np.cross(y_h, z_h)
        grip = base + up * (pl.height_frac * height + jit(0.004))
        target = grip - a * (radius + pl.clearance_m)
    else:  # from above: the palm faces down onto the object, the fingers point on across it
        z_h = up
        x_h = a
        y_h = np.cross(z_h, x_h)
        dz = jit(0.002)
        target = base + up * (height + pl.clearance_m + dz)
    if (grasp, object_type) in OPPOSITIONS:  # the tips' midpoint goes to the object's centre line
        pre, closed, palm_point, pitch = opposition_shapes(hand_spec, 2 * radius, OPPOSITIONS[(grasp, object_type)])
        target = base + up * (pl.height_frac * height + dz)
        x_h = math.cos(pitch) * a - math.sin(pitch) * up  # the fingers lean down by the pitch
        z_h = math.sin(pitch) * a + math.cos(pitch) * up
    else:
        pre, closed = (_deg(s) for s in shapes_for(grasp, object_type))
    Rg = np.column_stack([x_h, y_h, z_h])
    q_grasp = _quat_from_axes(x_h, y_h, z_h)
    pos_grasp = target - Rg @ palm_point
    # side grasps approach horizontally, grasps from above come down onto the object
    pos_pre = pos_grasp - a * 0.04 if grasp == "cylindrical" else pos_grasp + up * 0.06

    # start: open, palm up, fingers pointing at the object, 25 cm back and 6 cm above the table top
    z_s = -up
    x_s = a
    y_s = np.cross(z_s, x_s)
    q_start = _quat_from_axes(x_s, y_s, z_s)
    pos_start = base - a * 0.25 + up * 0.06 - np.column_stack([x_s, y_s, z_s]) @ np.array([p.length_m / 2, 0, 0])
    via = (pos_start + pos_pre) / 2 + up * (0.05 + jit(0.015)) + np.array([jit(0.015), jit(0.015), 0.0])
    if grasp != "cylindrical":  # pass above the object's top
        via[2] = max(via[2], pos_pre[2] + 0.02)
    q_via = slerp(q_start, q_grasp, 0.5)

    t0 = go_time_s
    t_via = t0 + dur(0.5)
    t_pre = t_via + dur(0.5)
    t_grasp = t_pre + dur(0.35)
    t_closed = t_grasp + dur(0.7)
    t_lifted = t_closed + dur(0.6)
    t_end = t_lifted + 5.0
    palm = PosePath((0.0, t0, t_via, t_pre, t_grasp, t_closed, t_lifted, t_end),
                    (pos_start, pos_start, via, pos_pre, pos_grasp, pos_grasp, pos_grasp + up * lift_m, pos_grasp + up * lift_m),
                    (q_start, q_start, q_via, q_grasp, q_grasp, q_grasp, q_grasp, q_grasp))
    open_q = _deg(_shape((40, 0, 0, 0), (0, 0, 0)))
    joints = JointPath((0.0, t0, t_pre, t_grasp, t_closed, t_end), (open_q, open_q, pre, pre, closed, closed))
    return GraspProgram(grasp, object_name, t0, t_grasp, t_closed, t_lifted, palm, joints, t_via, t_pre)


def digits_touching(model, data, object_body: int, *, digit_bodies: dict) -> list[str]:
    """Digits with at least one segment in contact with the object (and the palm as 'palm')."""
    touching = set()
    for i in range(data.ncon):
        c = data.contact[i]
        b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
        other = b2 if b1 == object_body else b1 if b2 == object_body else None
        if other is None:
            continue
        for name, bodies in digit_bodies.items():
            if other in bodies:
                touching.add(name)
    return sorted(touching)


def judge(program: GraspProgram, times, object_pos, *, palm_pos, palm_quat, touching_end: list[str]) -> dict:
    """Success of a trial from per-frame object and palm poses (see the module docstring).
    ``object_pos`` is the object's centre of mass (``data.xipos``): an object knocked over
    is not 'lifted' even though its base rises."""
    times = np.asarray(times)
    object_pos, palm_pos = np.asarray(object_pos), np.asarray(palm_pos)
    z0 = object_pos[0, 2]
    lift = float(object_pos[-1, 2] - z0)
    hold = times >= times[-1] - HOLD_S
    rel = []
    for p_o, p_p, q in zip(object_pos[hold], palm_pos[hold], np.asarray(palm_quat)[hold]):
        rel.append(matrix_from_quat(q).T @ (p_o - p_p))
    rel = np.array(rel)
    slip = float(np.linalg.norm(rel - rel[0], axis=1).max()) if len(rel) else math.inf
    digits = [d for d in touching_end if d != "palm"]
    need = 2 if program.grasp == "pinch" else 3
    reasons = []
    if lift < LIFT_MIN_M:
        reasons.append(f"lifted {lift * 100:.1f} cm < {LIFT_MIN_M * 100:.0f} cm")
    if slip > SLIP_MAX_M:
        reasons.append(f"slipped {slip * 1000:.1f} mm > {SLIP_MAX_M * 1000:.0f} mm relative to the palm")
    if len(digits) < need:
        reasons.append(f"{len(digits)} digits in contact < {need}")
    if times[-1] - program.hold_start_s < HOLD_S - 1e-9:
        reasons.append(f"the sequence ends {times[-1] - program.hold_start_s:.2f} s into the hold (< {HOLD_S} s)")
    return {"success": not reasons, "lift_m": lift, "slip_m": slip, "digits_in_contact": digits, "failure": reasons}
