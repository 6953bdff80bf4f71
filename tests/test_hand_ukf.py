"""The 26-DOF UKF (ukf-hand) on a grasp, and the scores a grasp study reads: fingertip error
and the errors per phase of the trial."""

import numpy as np
import pytest
from conftest import REPO

from models.hand.kinematics import POINT_NAMES, forward_kinematics
from models.hand.spec import load_spec
from sim import scenario
from sim.dataset import Sequence
from sim.groundtruth import palm_pose
from sim.harness.metrics import DIGIT_NAMES, TIP_SEEN_SHARE, grasp_phase, hand_frame_errors, phase_summary, tips_seen
from sim.harness.scoring import score
from sim.harness.tracking import track
from sim.simulate import generate


def test_fingertip_error_and_phases_in_closed_form():
    """A palm moved 10 mm: every error is 10 mm. The index's distal joint bent alone: the
    palm is exact, and the fingertip error is the index tip's displacement over five."""
    spec = load_spec()
    q = np.radians(np.linspace(0, 30, 20))
    W = np.eye(4)
    truth = {"world_from_hand": W, "joints_rad": q, "points_m": forward_kinematics(spec, q, W)["points"]}
    moved = W.copy()
    moved[:3, 3] = [0.006, 0.0, 0.008]
    row = hand_frame_errors({"world_from_hand": moved, "joints_rad": q}, truth, [], spec=spec)
    assert row["palm_error_mm"] == pytest.approx(10) and row["fingertip_error_mm"] == pytest.approx(10)
    bent = q.copy()
    k = 4 + 3  # index (the second digit), flexion of its distal joint
    bent[k] += np.radians(40)
    row = hand_frame_errors({"world_from_hand": W, "joints_rad": bent}, truth, [], spec=spec)
    tip = POINT_NAMES.index("index_tip")
    d = np.linalg.norm(forward_kinematics(spec, bent, W)["points"][tip] - truth["points_m"][tip])
    assert row["palm_error_mm"] == 0 and row["fingertip_error_mm"] == pytest.approx(1000 * d / 5)
    grasp = {"close_start_s": 1.0, "lift_start_s": 2.0}
    assert [grasp_phase(t, grasp) for t in (0.0, 0.99, 1.0, 1.99, 2.0, 5.0)] == ["reach", "reach", "close", "close", "hold", "hold"]
    rows = [{"phase": "reach", "lost": False, "keypoint_error_mm": 2.0, "fingertip_error_mm": 4.0},
            {"phase": "reach", "lost": True}, {"phase": "hold", "lost": False, "keypoint_error_mm": 6.0, "fingertip_error_mm": 8.0}]
    ph = phase_summary(rows)
    assert ph["reach"] == {"frames": 2, "lost_frames": 1, "keypoint_error_mean_mm": 2.0, "fingertip_error_mean_mm": 4.0}
    assert ph["close"]["frames"] == 0 and ph["close"]["fingertip_error_mean_mm"] is None


def test_fingertip_error_split_by_the_tips_the_cameras_see():
    """The index's distal joint bent alone, the index hidden: the seen tips' error is zero, the
    hidden tips' error is the index tip's displacement (the only hidden tip); all seen: no
    hidden error (NaN), and the phase summary leaves NaN out of its means."""
    spec = load_spec()
    q = np.radians(np.linspace(0, 30, 20))
    W = np.eye(4)
    seen = np.array([True, False, True, True, True])
    truth = {"world_from_hand": W, "joints_rad": q, "points_m": forward_kinematics(spec, q, W)["points"], "tips_seen": seen}
    bent = q.copy()
    bent[4 + 3] += np.radians(40)
    row = hand_frame_errors({"world_from_hand": W, "joints_rad": bent}, truth, [], spec=spec)
    tip = POINT_NAMES.index("index_tip")
    d = np.linalg.norm(forward_kinematics(spec, bent, W)["points"][tip] - truth["points_m"][tip])
    assert row["tips_seen"] == 4 and row["fingertip_seen_error_mm"] == pytest.approx(0, abs=1e-9)
    assert row["fingertip_hidden_error_mm"] == pytest.approx(1000 * d)
    assert row["fingertip_error_mm"] == pytest.approx(1000 * d / 5)
    all_seen = hand_frame_errors({"world_from_hand": W, "joints_rad": bent}, truth | {"tips_seen": np.ones(5, bool)}, [], spec=spec)
    assert np.isnan(all_seen["fingertip_hidden_error_mm"]) and all_seen["tips_seen"] == 5
    ph = phase_summary([row | {"phase": "hold", "lost": False}, all_seen | {"phase": "hold", "lost": False}])["hold"]
    assert ph["fingertip_hidden_error_mean_mm"] == pytest.approx(1000 * d)
    assert ph["fingertip_seen_error_mean_mm"] == pytest.approx(np.mean([0, 1000 * d / 5]))


@pytest.fixture(scope="module")
def grasp_seq(tmp_path_factory):
    """The study's cylinder grasp (grasp-lab rig, 640x480, 4 s), rendered with the model's own
    quadric hand (the report's setting: no model mismatch)."""
    scn = scenario.load(REPO / "scenarios/grasp/cylinder_cylindrical.yaml", overrides=["subject.hand_appearance=model"])
    return generate(scn, tmp_path_factory.mktemp("grasp") / "g", log=lambda s: None)


def _frozen_fingertip_error(seq_dir) -> dict:
    """Per phase, the fingertip error of the true palm with the fingers held at their first
    angles: what a tracker with frozen fingers could reach at best."""
    s = Sequence(seq_dir)
    gt, spec = s.groundtruth, load_spec()
    names = list(gt["keypoint_names"])
    idx = [names.index(f"hand/{p}") for p in POINT_NAMES]
    grasp = s.meta["scene_extras"]["grasp"]
    out: dict = {}
    for i in range(1, len(s)):
        pts = forward_kinematics(spec, gt["hand_joints_rad"][0], palm_pose(gt, i))["points"]
        e = 1000 * np.linalg.norm(pts - gt["keypoints_world_m"][i][idx], axis=1)[3::4].mean()
        out.setdefault(grasp_phase(float(gt["time_s"][i]), grasp), []).append(e)
    s.close()
    return {k: float(np.mean(v)) for k, v in out.items()}


def test_the_26_dof_ukf_follows_the_closing_fingers_where_the_rigid_tracker_fails(grasp_seq, tmp_path):
    """Stated bounds: ukf-hand tracks all frames with a mean fingertip error under 50 mm, while
    ukf-rigid-hand loses more than half of them; in the hold its fingertips are within 0.9 of
    the error of fixed fingers on the true palm, which a tracker whose angles stay frozen cannot
    reach (it can at best hold the true palm: 1.0). Measured on generator version 6: 43.7 mm,
    96 of 119 frames lost by the rigid tracker, the hold at 0.79-0.86 of the frozen fingers'
    (0.79 in this process, 0.86 from the command line with one BLAS thread: the last digits of
    the arithmetic differ, and the filter amplifies them). On version 5, with the digits 7-9 mm
    longer: 26 mm and 0.47.

    Deterministic, but not robust: with ``max_points`` 140, 150, 155, 165, 170 or 180 instead
    of the default 160 the same sequence gives fingertip errors of 75, 64, 46, 137, 94 and 20
    mm with 57, 61, 72, 33, 6 and 80 frames lost (bench/bench_ukf_sensitivity.py), and
    splitting the cones' line pairs in another order (the same outline, other sample indices)
    moved it to 99 mm. Which edge samples the UKF keeps decides whether it follows the closing
    fingers (BENCHMARKS.md: it loses most of the study's grasp trials); this test pins the
    default."""
    hand = score(track("ukf-hand", grasp_seq, tmp_path / "hand.json"), tmp_path / "hand")
    rigid = score(track("ukf-rigid-hand", grasp_seq, tmp_path / "rigid.json"), tmp_path / "rigid")
    assert rigid["lost_frames"] > rigid["frames"] / 2, rigid["lost_frames"]
    assert hand["lost_frames"] == 0 and hand["fingertip_error_mean_mm"] < 50, hand["fingertip_error_mean_mm"]
    frozen = _frozen_fingertip_error(grasp_seq)
    assert set(hand["phases"]) == {"reach", "close", "hold"} and hand["phases"]["hold"]["frames"] > 20
    assert hand["phases"]["hold"]["fingertip_error_mean_mm"] < 0.9 * frozen["hold"], (hand["phases"], frozen)
    assert {"fingertip_seen_error_mean_mm", "fingertip_hidden_error_mean_mm", "tips_hidden_share"} <= set(hand)


def test_seen_tips_follow_the_part_images(grasp_seq):
    """tips_seen against a recount of the renderer's part images: a tip is seen in a frame when
    its distal segment's pixels, in some camera, reach TIP_SEEN_SHARE of that segment's largest
    count in the sequence. In this grasp from the side every digit is seen in most frames."""
    s = Sequence(grasp_seq)
    gt = s.groundtruth
    names = [str(n) for n in gt["part_names"]]
    ids = [names.index(f"hand/{d}_2") for d in DIGIT_NAMES]
    counts = np.array([[[(s.image(c, "parts", i) == k).sum() for k in ids] for c in s.camera_names] for i in range(len(s))])
    got = tips_seen(gt["part_pixel_count"], gt["part_names"])
    pixel_count = np.asarray(gt["part_pixel_count"])
    s.close()
    expected = (counts >= TIP_SEEN_SHARE * counts.max(axis=(0, 1))).any(axis=1)
    assert got.shape == (len(counts), 5) and np.array_equal(got, expected)
    assert got.mean(axis=0).min() > 0.8, got.mean(axis=0)
    assert tips_seen(pixel_count, [n for n in names if n != "hand/ring_2"]) is None


def test_joint_limits_bound_the_estimate():
    """The estimate's angles never leave the participant's range: the predicted and updated
    means are clipped (trackers/hand/ukf_hand.py), and clip() is the limits exactly."""
    from trackers.hand.ukf_hand import HandUKF

    t = HandUKF()
    lim = t.limits
    q = np.stack([lim[:, 0] - 0.3, lim[:, 1] + 0.3, lim.mean(1)])
    c = t.clip(q)
    assert np.allclose(c[0], lim[:, 0]) and np.allclose(c[1], lim[:, 1]) and np.allclose(c[2], q[2])
    x = np.zeros(52)
    x[6:26] = lim[:, 1] + 1.0
    assert np.allclose(t._clip_points(x)[6:26], lim[:, 1]) and np.all(t._clip_points(x)[26:] == 0)
