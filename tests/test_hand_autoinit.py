"""The hand trackers' automatic initialisation (``--init none``): the blob geometry against
closed forms, the epipolar pairing against projected points, and the whole search on a
rendered grasp with a skin histogram learned from another participant."""

import json

import numpy as np
import pytest
from conftest import REPO

from models.camera import look_at, make_stereo_rig
from sim import scenario
from sim.harness.scoring import score
from sim.harness.tracking import track, train_hand_skin_model
from sim.simulate import generate
from trackers.hand.autoinit import AutoInitialiser, InitialisationFailed, blob_ends, epipolar_px, largest_blobs
from trackers.hand.likelihood import HandLikelihood
from trackers.hand.model import QuadricHand


def test_blob_ends_lie_at_the_ends_of_the_major_axis():
    """An ellipse of semi-axes 80 and 20 px turned by 30 degrees: the two ends are the mean of
    the last 4 % of its pixels along the axis, which for an ellipse sits 0.93 semi-axes out
    (the centroid of the end cap, integrated numerically here); within 1.5 px (pixelation)."""
    import cv2

    mask = np.zeros((300, 400), np.uint8)
    cv2.ellipse(mask, (200, 150), (80, 20), 30, 0, 360, 1, -1)
    ends = blob_ends(mask > 0)
    # the cap's centroid along the axis, from the area share of an ellipse beyond x: numerically
    x = np.linspace(-1, 1, 200001)
    w = np.sqrt(1 - x ** 2)
    cdf = np.cumsum(w) / w.sum()
    cap = x[cdf >= 0.96]
    d = 80 * float((cap * w[cdf >= 0.96]).sum() / w[cdf >= 0.96].sum())
    axis = np.array([np.cos(np.radians(30)), np.sin(np.radians(30))])
    expect = np.array([[200, 150] - d * axis, [200, 150] + d * axis])
    if np.linalg.norm(ends[0] - expect[0]) > np.linalg.norm(ends[0] - expect[1]):
        expect = expect[::-1]
    np.testing.assert_allclose(ends, expect, atol=1.5)


def test_the_largest_blobs_come_first():
    prob = np.zeros((100, 100), np.float32)
    prob[10:20, 10:20] = 0.9  # 100 px
    prob[40:80, 40:60] = 0.9  # 800 px
    prob[90:95, 0:5] = 0.9  # 25 px: under min_area
    big, small = largest_blobs(prob, 3, min_area=50)
    assert big.sum() == 800 and big[50, 50] and small.sum() == 100
    assert largest_blobs(np.zeros((50, 50), np.float32), 2) == []


def test_the_epipolar_distance_is_zero_for_one_point_seen_twice():
    rig = make_stereo_rig(look_at((-0.95, 0, 1.3), (0, 0.05, 0.82)), (640, 480), 800.0, baseline_m=0.2, toe_in_deg=6.0)
    X = np.array([[0.0, 0.05, 0.85], [0.1, -0.1, 0.8]])
    uvl, _ = rig.left.project(X)
    uvr, _ = rig.right.project(X)
    np.testing.assert_allclose(epipolar_px(rig, uvl, uvr), 0, atol=1e-6)
    # 10 px across the (nearly horizontal) epipolar lines: 10 px off them, to the lines' slope
    np.testing.assert_allclose(epipolar_px(rig, uvl, uvr + [0.0, 10.0]), 10, atol=0.3)


@pytest.fixture(scope="module")
def two_grasps(tmp_path_factory):
    """Half a second of the study's cylinder grasp with the model's hand: participant 1 (the
    tracked one), and in one folder participants 2 and 4 (the skin histogram's training
    sequences: a lighter and a darker tone than participant 1's, whose tone is never seen)."""
    base = tmp_path_factory.mktemp("autoinit")
    out = {}
    for k in (1, 2, 4):
        scn = scenario.load(REPO / "scenarios/grasp/cylinder_cylindrical.yaml",
                            overrides=["subject.hand_appearance=model", f"subject.participant={k}", "duration_s=0.5"])
        out[k] = generate(scn, (base / "train" if k > 1 else base) / f"p{k}", log=lambda s: None)
    out["train"] = base / "train"
    return out


def test_init_none_finds_the_hand_within_the_goal(two_grasps, tmp_path):
    """``ukf-hand --init none`` with a skin table of other participants: its first estimate
    (frame 0) has the palm within the issue's 20 mm (measured: 9 mm), the results record the
    initialisation and its time, and tracking goes on from it. The orientation is within 15
    degrees or turned over (within 15 degrees of a half turn): the flat open hand's outline
    and silhouette are nearly those of the hand palm-up (trackers/hand/autoinit.py), and on
    this frame the likelihood prefers the turned hand (measured: 178 degrees, log-likelihood
    0.5 against -3.5 at the true pose). Any other orientation fails."""
    res = track("ukf-hand", two_grasps[1], tmp_path / "r.json", init="none", train=two_grasps["train"])
    doc = json.loads(res.read_text())
    assert doc["frames"][0]["frame"] == 0 and "initialisation" in doc["frames"][0]["info"]
    assert doc["train_sequence"] == str(two_grasps["train"].resolve())
    s = score(res, tmp_path / "s")
    assert s["init_frame"] == 0
    assert s["init_palm_error_mm"] < 20 and min(s["init_rotation_error_deg"], 180 - s["init_rotation_error_deg"]) < 15, s
    assert s["init_within_goal"] == float(s["init_rotation_error_deg"] < 15)
    assert s["init_time_s"] > 0 and s["frames"] == 15


def test_init_none_refuses_its_own_sequence_as_training(two_grasps, tmp_path):
    with pytest.raises(ValueError, match="must not be the sequence tracked"):
        track("ukf-hand", two_grasps[1], tmp_path / "r.json", init="none", train=two_grasps[1])
    with pytest.raises(ValueError, match="must not be the sequence tracked"):  # nor inside a training folder
        track("ukf-hand", two_grasps[1], tmp_path / "r.json", init="none", train=two_grasps[1].parent)
    assert not (tmp_path / "r.json").exists()


def test_no_skin_in_view_is_a_failed_initialisation(two_grasps):
    """A frame without the hand (grey images): no blob, so no hypothesis, and the tracker
    reports Lost until the hand appears."""
    from sim.dataset import Sequence
    from trackers.catalog import get_tracker
    from trackers.protocol import Lost

    skin = train_hand_skin_model(two_grasps["train"])
    seq = Sequence(two_grasps[1])
    grey = [np.full((480, 640, 3), 128, np.uint8)] * 2
    auto = AutoInitialiser(HandLikelihood(QuadricHand()), skin)
    with pytest.raises(InitialisationFailed, match="no skin blob"):
        auto.init(seq.rig, grey, np.random.default_rng(0))
    pf = get_tracker("pf-hand")
    pf.reset(seq.rig, {"skin_model": skin})

    class F:
        index, time_s, rig = 0, 0.0, None
        images = {"left": grey[0], "right": grey[1]}

    r = pf.step(F())
    assert isinstance(r, Lost) and r.reason.startswith("initialising")
    seq.close()
