"""Minimum-jerk paths and grasp programs."""

import numpy as np
import pytest

from sim.motion.grasp import GRASPS, judge, plan
from sim.motion.trajectory import JointPath, PosePath, min_jerk, slerp
from models.hand.spec import load_spec


def test_min_jerk_profile():
    u = np.linspace(0, 1, 1001)
    s = min_jerk(u)
    assert s[0] == 0 and s[-1] == 1 and np.all(np.diff(s) >= 0)
    # zero velocity and acceleration at both ends (finite differences, h = 1e-3)
    v = np.gradient(s, u)
    a = np.gradient(v, u)
    assert abs(v[0]) < 1e-5 and abs(v[-1]) < 1e-5 and abs(a[1]) < 1e-1 and abs(a[-2]) < 1e-1
    assert np.isclose(v.max(), 15 / 8, atol=1e-4)  # closed-form peak speed of the quintic


def test_pose_path_passes_through_via_points_and_holds():
    q0 = np.array([1.0, 0, 0, 0])
    q1 = np.array([np.cos(0.5), 0, 0, np.sin(0.5)])
    path = PosePath((0.0, 1.0, 2.0), ([0, 0, 0], [1, 0, 0], [1, 1, 0]), (q0, q1, q0))
    for t, p in ((0.0, [0, 0, 0]), (1.0, [1, 0, 0]), (2.0, [1, 1, 0]), (5.0, [1, 1, 0]), (-1.0, [0, 0, 0])):
        assert np.allclose(path.at(t)[0], p)
    assert np.allclose(path.at(1.0)[1], q1)
    mid = slerp(q0, q1, 0.5)
    assert np.isclose(np.linalg.norm(mid), 1) and np.isclose(mid[3], np.sin(0.25))
    jp = JointPath((0.0, 1.0), (np.zeros(3), np.ones(3)))
    assert np.allclose(jp.at(0.5), 0.5) and np.allclose(jp.at(9), 1)
    with pytest.raises(ValueError):
        PosePath((0.0, 0.0), ([0, 0, 0], [1, 0, 0]), (q0, q0))


def test_plan_refuses_a_grasp_the_object_does_not_take():
    spec = load_spec()
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="pinch grasp does not apply to a cylinder"):
        plan("pinch", "cylinder", "c", object_pos=[0, 0, 0.75], object_yaw_rad=0.0, hand_spec=spec, rng=rng)
    assert set(GRASPS) == {"cup", "cylinder", "box", "matchbox"}


@pytest.mark.parametrize("obj", ["cup", "cylinder"])
@pytest.mark.parametrize("participant", [1, 2, 3, 4, 5])
def test_the_spherical_pre_shape_opens_a_few_centimetres_beyond_the_object(obj, participant):
    """The grasp from above arrives with the hand opened as a person opens it (the grasp
    module's docstring): at the moment the palm reaches its grasp pose, every digit's tip
    sphere clears the object (its centre farther from the object's axis than the radius plus
    the tip's own) and no tip centre is more than 50 mm outside the object (the first
    pre-shape, a straight thumb and nearly straight fingers, put the thumb 68 mm outside the
    cup and 78 mm outside the cylinder). Measured from the planned palm pose and joint
    targets by forward kinematics, in the world frame."""
    from models.hand.kinematics import forward_kinematics
    from sim.hand.ik import TIP_INDEX
    from sim.hand.spec import participant_spec
    from sim.motion.grasp import _OBJECT_SIZE
    from models.transforms import matrix_from_quat

    spec = participant_spec(participant)
    base = np.array([0.0, 0.0, 0.75])
    prog = plan("spherical", obj, obj, object_pos=base, object_yaw_rad=0.0, hand_spec=spec, rng=np.random.default_rng(3))
    t = prog.close_start_s  # the palm at its grasp pose, the digits still in the pre-shape
    pos, quat = prog.palm.at(t)
    world_from_hand = np.eye(4)
    world_from_hand[:3, :3], world_from_hand[:3, 3] = matrix_from_quat(quat), pos
    pts = forward_kinematics(spec, prog.joints.at(t), world_from_hand)["points"]
    radius = _OBJECT_SIZE[obj][0]
    for d, i in TIP_INDEX.items():
        outside = float(np.hypot(*(pts[i] - base)[:2])) - radius
        assert spec.digit(d).radii_m[-1] < outside < 0.050, (d, outside)


def test_trial_variability_comes_from_the_generator():
    spec = load_spec()
    a = plan("cylindrical", "cylinder", "c", object_pos=[0, 0, 0.75], object_yaw_rad=0.0, hand_spec=spec, rng=np.random.default_rng(1))
    b = plan("cylindrical", "cylinder", "c", object_pos=[0, 0, 0.75], object_yaw_rad=0.0, hand_spec=spec, rng=np.random.default_rng(1))
    c = plan("cylindrical", "cylinder", "c", object_pos=[0, 0, 0.75], object_yaw_rad=0.0, hand_spec=spec, rng=np.random.default_rng(2))
    assert a.summary() == b.summary() and np.allclose(a.palm.at(1.0)[0], b.palm.at(1.0)[0])
    assert not np.allclose(a.palm.at(1.0)[0], c.palm.at(1.0)[0])


def test_grasp_speed_divides_every_phase_and_keeps_the_draws():
    """subject.grasp.speed: the same trial at twice the speed reaches every phase in half the
    time after the go signal, at the same poses (the trial's draws do not depend on it)."""
    spec = load_spec()
    kw = dict(object_pos=[0, 0, 0.75], object_yaw_rad=0.0, hand_spec=spec, go_time_s=0.3)
    a = plan("cylindrical", "cylinder", "c", rng=np.random.default_rng(3), **kw)
    b = plan("cylindrical", "cylinder", "c", rng=np.random.default_rng(3), speed=2.0, **kw)
    for key in ("via_time_s", "pregrasp_time_s", "close_start_s", "lift_start_s", "hold_start_s"):
        assert b.summary()[key] - 0.3 == pytest.approx((a.summary()[key] - 0.3) / 2), key
    ta, tb = a.lift_start_s, b.lift_start_s
    assert np.allclose(a.palm.at(ta)[0], b.palm.at(tb)[0]) and np.allclose(a.joints.at(ta), b.joints.at(tb))
    with pytest.raises(ValueError, match="speed"):
        plan("cylindrical", "cylinder", "c", rng=np.random.default_rng(3), speed=0.0, **kw)


def test_judge_fails_a_dropped_object_and_passes_a_held_one():
    spec = load_spec()
    prog = plan("cylindrical", "cylinder", "c", object_pos=[0, 0, 0.75], object_yaw_rad=0.0, hand_spec=spec, rng=np.random.default_rng(0))
    t = np.arange(0, 4.0, 1 / 30)
    palm = np.array([[0, 0.1, 0.8 + 0.05 * (ti > prog.lift_start_s)] for ti in t])
    q = np.tile([1.0, 0, 0, 0], (len(t), 1))
    held = palm + [0, -0.1, -0.04]
    ok = judge(prog, t, held, palm_pos=palm, palm_quat=q, touching_end=["index", "middle", "ring", "thumb"])
    assert ok["success"], ok
    dropped = held.copy()
    dropped[t > t[-1] - 0.3, 2] -= 0.05  # falls out during the hold
    bad = judge(prog, t, dropped, palm_pos=palm, palm_quat=q, touching_end=["thumb"])
    assert not bad["success"] and len(bad["failure"]) == 3
