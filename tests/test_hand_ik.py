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
    """Checked by forward kinematics, independently of the solver: pre-shape tips open to
    width + open_m along the hand's x axis, closed tips at width - squeeze_m about the same
    midpoint, which lies depth_m below the hand frame (0.5 mm: the solver's 1 mm rms
    acceptance is split over the residual's components)."""
    spec = participant_spec(participant)
    opp = OPPOSITIONS[key]
    width = 0.036 if key[1] == "matchbox" else 0.06
    pre, closed, mid = opposition_shapes(spec, width, opp)
    assert mid[2] == pytest.approx(-opp.depth_m, abs=5e-4)
    for q, sep in ((pre, width + opp.open_m), (closed, width - opp.squeeze_m)):
        pts = forward_kinematics(spec, q)["points"]
        a, t = pts[TIP_INDEX[opp.partner]], pts[TIP_INDEX["thumb"]]
        assert a - t == pytest.approx([sep, 0, 0], abs=5e-4)
        assert (a + t) / 2 == pytest.approx(mid, abs=5e-4)
        lim = spec.limits_rad
        assert (q >= lim[:, 0] - 1e-12).all() and (q <= lim[:, 1] + 1e-12).all()
