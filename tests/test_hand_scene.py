"""A hand subject in a generated sequence: joint truth, per-segment parts, kinematic consistency."""

import copy

import numpy as np
import pytest
from conftest import REPO, TINY, write_scenario

from sim import scenario
from sim.dataset import Sequence
from sim.hand.spec import participant_spec
from sim.simulate import generate
from models.hand.kinematics import BODY_NAMES, POINT_NAMES, forward_kinematics


@pytest.fixture(scope="module")
def hand_seq(tmp_path_factory):
    doc = copy.deepcopy(TINY)
    doc["objects"] = [{"type": "cup", "position_m": [0.12, 0.0, 0.75]}]
    doc["rig"].update(size_px=[200, 150], focal_px=400.0, look_at_m=[-0.05, 0.05, 0.82])
    doc["subject"] = {"type": "hand", "participant": 3, "position_m": [-0.12, 0.06, 0.82], "euler_deg": [180, 0, 0],
                      "posture": "relaxed", "joints_deg": {"index_flexion1": 40}}
    doc["duration_s"] = 0.3
    tmp = tmp_path_factory.mktemp("hand")
    p = write_scenario(tmp / "hand.yaml", doc)
    return generate(scenario.load(p), tmp / "seq", log=lambda s: None)


def test_joint_truth_within_limits_and_posture_held(hand_seq):
    seq = Sequence(hand_seq)
    gt = seq.groundtruth
    spec = participant_spec(3)
    q = gt["hand_joints_rad"]
    assert q.shape == (len(seq), 20) and int(gt["hand_participant"]) == 3
    lim = spec.limits_rad
    assert (q >= lim[:, 0] - 1e-3).all() and (q <= lim[:, 1] + 1e-3).all()  # MuJoCo limits are soft: 1 mrad
    names = list(gt["hand_joint_names"])
    # the position actuators hold the requested angle against gravity to within 1 degree
    assert abs(np.degrees(q[-1, names.index("index_flexion1")]) - 40) < 1.0
    # the mocap weld holds the palm where the scenario put it (to 1 mm)
    assert np.abs(gt["hand_palm_pos_m"] - [-0.12, 0.06, 0.82]).max() < 1e-3
    seq.close()


def test_keypoints_follow_the_spec_kinematics(hand_seq):
    """Joint centres in the ground truth = NumPy forward kinematics of the stored angles and
    palm pose, from the participant's spec alone."""
    seq = Sequence(hand_seq)
    gt = seq.groundtruth
    spec = participant_spec(3)
    names = list(gt["keypoint_names"])
    idx = [names.index(f"hand/{p}") for p in POINT_NAMES]
    for f in range(len(seq)):
        W = np.eye(4)
        w, x, y, z = gt["hand_palm_quat_wxyz"][f]
        W[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
        W[:3, 3] = gt["hand_palm_pos_m"][f]
        fk = forward_kinematics(spec, gt["hand_joints_rad"][f], W)
        assert np.abs(fk["points"] - gt["keypoints_world_m"][f][idx]).max() < 1e-9
    seq.close()


def test_every_segment_is_a_part_with_pixels(hand_seq):
    seq = Sequence(hand_seq)
    gt = seq.groundtruth
    parts = list(gt["part_names"])
    for b in BODY_NAMES:
        assert f"hand/{b}" in parts
    counts = gt["part_pixel_count"][-1, 0]
    seen = [b for b in BODY_NAMES if counts[parts.index(f"hand/{b}")] > 0]
    assert "palm" in seen and len(seen) >= 10, seen
    img = seq.image("left", "parts", len(seq) - 1)
    assert np.array_equal(np.bincount(img.ravel(), minlength=len(parts)), counts)
    seq.close()


def test_sensor_stream_is_240_hz_and_triggers_the_cameras(hand_seq):
    seq = Sequence(hand_seq)
    gt = seq.groundtruth
    k, t = gt["sensor_sample"], gt["sensor_time_s"]
    n = len(seq)
    assert k.tolist() == list(range(8 * (n - 1) + 1))  # every sample from t = 0 to the last frame
    # on one clock: sample k at k / 240 s (MuJoCo's running sum of the step: 1e-12 s)
    assert np.abs(t - k / 240.0).max() < 1e-12
    trig = np.flatnonzero(gt["sensor_frame"] >= 0)
    assert k[trig].tolist() == [8 * i for i in range(n)] and gt["sensor_frame"][trig].tolist() == list(range(n))
    assert np.array_equal(t[trig], gt["time_s"])
    # at a trigger the sensor truth is the keypoint of the same site in that frame
    names = list(gt["keypoint_names"])
    idx = [names.index(f"hand/sensor_{s}") for s in gt["sensor_names"]]
    assert np.array_equal(gt["sensor_pos_m"][trig], gt["keypoints_world_m"][:, idx])
    # the measured stream: Liberty-like noise, 0.76 mm RMS overall (Monte-Carlo: 8 x 17 x 3 draws)
    err = gt["sensor_measured_pos_m"] - gt["sensor_pos_m"]
    rms = np.sqrt((err ** 2).sum(-1).mean())
    assert 0.6e-3 < rms < 0.92e-3, rms
    q, qm = gt["sensor_quat_wxyz"], gt["sensor_measured_quat_wxyz"]
    ang = 2 * np.degrees(np.arccos(np.clip(np.abs((q * qm).sum(-1)), 0, 1)))
    assert 0.08 < np.sqrt((ang ** 2).mean()) < 0.22
    seq.close()


def test_sensor_rate_must_divide_the_frame_period(tmp_path):
    doc = copy.deepcopy(TINY)
    doc["sensor_hz"] = 250
    with pytest.raises(scenario.ScenarioError, match="sensor_hz") as e:
        scenario.load(write_scenario(tmp_path / "s.yaml", doc))
    assert "physics steps" in str(e.value)  # 1/250 s is 3.84 steps of 1/960 s


#: One grasp per object of the study (and both of the cup's).
GRASP_MATRIX = [("cylinder", "cylindrical"), ("cup", "cylindrical"), ("cup", "spherical"), ("box", "spherical"),
                ("matchbox", "pinch")]


@pytest.mark.parametrize("obj,grasp", GRASP_MATRIX, ids=[f"{o}-{g}" for o, g in GRASP_MATRIX])
def test_a_physics_grasp_succeeds_and_respects_the_body(tmp_path, obj, grasp):
    """One trial of the study per object (participant 1, trial 0), executed by actuators and
    contacts."""
    import json

    src = write_scenario(tmp_path / "g.yaml", (REPO / "scenarios/grasp/cylinder_cylindrical.yaml").read_text())
    scn = scenario.load(src, overrides=["rig.size_px=[128,96]", "rig.focal_px=160", "noise.pixel_sigma=0",
                                        f"objects.0.type={obj}", f"objects.0.name={obj}",
                                        f"subject.grasp.type={grasp}", f"subject.grasp.object={obj}"])
    out = generate(scn, tmp_path / "g", log=lambda s: None)
    meta = json.loads((out / "meta.json").read_text())
    g = meta["scene_extras"]["grasp"]
    assert g["success"], g["failure"]
    assert g["lift_m"] >= 0.03 and g["slip_m"] <= 0.005 and len(g["digits_in_contact"]) >= (2 if grasp == "pinch" else 3)
    if obj == "cylinder":  # the physics-only check (check-grasps) reaches the same verdict: images do not touch physics
        from sim.simulate import grasp_trial

        v = grasp_trial(scn)
        assert (v["success"], v["lift_m"], v["slip_m"], v["digits_in_contact"]) == (True, g["lift_m"], g["slip_m"], g["digits_in_contact"])
    seq = Sequence(out)
    gt = seq.groundtruth
    assert bool(gt["grasp_success"])
    lim = participant_spec(1).limits_rad
    q = gt["hand_joints_rad"]
    assert (q >= lim[:, 0] - 2e-3).all() and (q <= lim[:, 1] + 2e-3).all()  # soft limits: 2 mrad
    # no contact between the hand and the object, or between digits, deeper than 2 mm
    bodies = list(gt["body_names"])
    hand_ids = {i for i, b in enumerate(bodies) if b.startswith("hand/")}
    obj = bodies.index(f"{obj}/{obj}")
    b = gt["contact_bodies"]
    sel = np.array([(x in hand_ids and y in hand_ids) or obj in (x, y) and (x in hand_ids or y in hand_ids) for x, y in b])
    assert sel.any() and gt["contact_dist_m"][sel].min() > -0.002
    seq.close()
