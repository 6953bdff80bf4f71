"""Inverse kinematics of the digits (sim/hand/ik.py) and the opposition grasps built on it."""

import numpy as np
import pytest

from sim.hand.ik import TIP_INDEX, IKError, solve_tips
from sim.hand.spec import participant_spec
from sim.motion.grasp import OPPOSITIONS, opposition_shapes
from models.hand.kinematics import forward_kinematics
from models.hand.spec import DIGITS, load_spec


def test_tips_reach_what_forward_kinematics_says_is_reachable():
    """Targets are the tips of random poses within the limits, so an exact answer exists;
    the solver starts from the open hand. 0.1 mm: the solver's 1e-10 tolerances leave far
    less, the rest is the regulariser's pull (2 mm/rad against residuals in mm)."""
    spec = load_spec()
    lim = spec.limits_rad
    rng = np.random.default_rng(3)
    for _ in range(5):
        q_true = rng.uniform(lim[:, 0], lim[:, 1])
        goal = forward_kinematics(spec, q_true)["points"]
        q = solve_tips(spec, lambda t, goal=goal: np.concatenate([t[d] - goal[TIP_INDEX[d]] for d in ("thumb", "index")]),
                       ("thumb", "index"), q0=np.zeros(20), regularize=0.0)
        got = forward_kinematics(spec, q)["points"]
        for d in ("thumb", "index"):
            assert np.linalg.norm(got[TIP_INDEX[d]] - goal[TIP_INDEX[d]]) < 1e-4
        assert (q >= lim[:, 0] - 1e-12).all() and (q <= lim[:, 1] + 1e-12).all()
        untouched = [k for k, d in enumerate(DIGITS) if d not in ("thumb", "index")]
        assert np.all(q.reshape(5, 4)[untouched] == 0)


def test_unreachable_target_is_refused():
    spec = load_spec()
    far = np.array([0.5, 0.0, 0.0])  # half a metre from the hand
    with pytest.raises(IKError, match="index: the targets are out of reach by"):
        solve_tips(spec, lambda t: t["index"] - far, ("index",), q0=np.zeros(20))
    q = solve_tips(spec, lambda t: t["index"] - far, ("index",), q0=np.zeros(20), tol_mm=None)
    assert np.isfinite(q).all()


@pytest.mark.parametrize("participant", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("key", sorted(OPPOSITIONS))
def test_opposition_tips_bracket_the_object(participant, key):
    """Checked by forward kinematics, independently of the solver. The pre-shape's tips open
    to width + open_m in the hand's x-z plane at the same y, 1 mm root mean square over the three
    components (the solver's acceptance), their line leaning by the returned pitch; closed, the
    tips lie on that line (3 mm) about the same midpoint (8 mm) and at least 10 mm nearer each
    other than the object's width. The pinch's closed tips are within 0.3 mm of both; the box's
    target, 35 mm inside its faces, lies beyond reach (the thumb's base at its flexion limit):
    the solver leaves the midpoint 3.0-5.4 mm and the line 1.4-2.4 mm off for participants
    1-5, and the actuators press towards it. The pre-shape is a
    person's: the thumb's MCP and IP flexed less than 35 degrees (the first version's IK, with the
    tips' line held parallel to the palm, hooked them at 60 and 51-57 degrees)."""
    spec = participant_spec(participant)
    opp = OPPOSITIONS[key]
    width = 0.036 if key[1] == "matchbox" else 0.06
    pre, closed, mid, pitch = opposition_shapes(spec, width, opp)
    line = np.array([np.cos(pitch), 0, np.sin(pitch)])
    pts = forward_kinematics(spec, pre)["points"]
    a, t = pts[TIP_INDEX[opp.partner]], pts[TIP_INDEX["thumb"]]
    miss = np.r_[np.hypot((a - t)[0], (a - t)[2]) - (width + opp.open_m), (a - t)[1], (a + t) / 2 - mid]
    assert np.sqrt(np.mean(miss[:2] ** 2)) < 1e-3 and np.allclose(miss[2:], 0, atol=1e-9), 1000 * miss
    assert np.isclose(np.arctan2((a - t)[2], (a - t)[0]), pitch) and 0.2 < pitch < 0.8  # fingers down 11-46 degrees
    assert np.degrees(pre[2]) < 35 and np.degrees(pre[3]) < 35, np.degrees(pre[:4])
    pts = forward_kinematics(spec, closed)["points"]
    a, t = pts[TIP_INDEX[opp.partner]], pts[TIP_INDEX["thumb"]]
    assert np.linalg.norm((a + t) / 2 - mid) < 8e-3
    assert np.linalg.norm(np.cross(a - t, line)) < 3e-3 and (a - t) @ line < width - 0.010
    lim = spec.limits_rad
    for q in (pre, closed):
        assert (q >= lim[:, 0] - 1e-12).all() and (q <= lim[:, 1] + 1e-12).all()
