"""The harness and the report's UKF hand tracker on a short synthetic sequence."""

import json

import numpy as np
import pytest
from conftest import REPO

from sim import cli, scenario
from sim.groundtruth import palm_pose
from sim.harness.metrics import compare
from sim.harness.scoring import score
from sim.harness.tracking import track
from sim.simulate import generate
from trackers.hand.rigid_ukf import pose_matrix, pose_vector
from models.camera import StereoRig
from trackers.protocol import Estimate, Lost
from trackers.registry import TRACKERS, register

#: The report's experiment: the tracker against a rendering of its own quadric model (the
#: realistic default hand's model mismatch is measured by the baseline and the studies instead)
SMALL = ["rig.size_px=[512,384]", "rig.focal_px=550", "duration_s=1.2", "subject.hand_appearance=model"]


@pytest.fixture(scope="module")
def white_seq(tmp_path_factory):
    scn = scenario.load(REPO / "scenarios/tracking/white_rigid.yaml", overrides=SMALL)
    return generate(scn, tmp_path_factory.mktemp("trk") / "white", log=lambda s: None)


def test_rigid_motion_moves_the_palm_and_holds_the_digits(white_seq):
    """The palm follows the rigid programme (it starts at rest: the first frames barely
    move) and the digits keep their posture (the actuators hold it to 1 degree)."""
    from sim.dataset import Sequence

    seq = Sequence(white_seq)
    gt = seq.groundtruth
    p = gt["hand_palm_pos_m"]
    assert np.linalg.norm(p[1] - p[0]) < 2e-4 and np.linalg.norm(p[-1] - p[0]) > 0.01
    q = gt["hand_joints_rad"]
    assert np.degrees(np.abs(q - q[0]).max()) < 1.0
    seq.close()


def test_the_ukf_tracks_the_rigid_hand_and_the_scores_say_so(white_seq, tmp_path):
    """36 frames at 512x384: mean palm error under 10 mm, nothing lost; the results record
    the declared initialisation; scores, plot and a baseline comparison come out."""
    res = track("ukf-rigid-hand", white_seq, tmp_path / "res.json")
    doc = json.loads(res.read_text())
    assert doc["init"] == "first-frame-truth" and "frame 0" in doc["init_note"]
    s = score(res, tmp_path / "scores")
    assert s["lost_frames"] == 0 and s["palm_error_mean_mm"] < 10 and s["share_under_20mm"] == 1.0
    assert (tmp_path / "scores" / "errors.png").is_file() and (tmp_path / "scores" / "scores.json").is_file()
    assert compare(s, s) == []
    better = dict(s, palm_error_mean_mm=s["palm_error_mean_mm"] - 5, lost_frames=0)
    assert any(w.startswith("palm_error_mean_mm") for w in compare(s, better))
    # the CLI's regression mode exits non-zero against a better baseline
    base = tmp_path / "base.json"
    base.write_text(json.dumps({"summary": better}))
    assert cli.main(["score", str(res), "-o", str(tmp_path / "s2"), "--baseline", str(base)]) == 1  # a regression
    assert cli.main(["score", str(res), "-o", str(tmp_path / "s3"), "--baseline", str(tmp_path / "scores" / "scores.json")]) == 0
    other = tmp_path / "other.json"  # a baseline of another tracker is not a baseline of this one
    other.write_text(json.dumps({"summary": dict(s, tracker="skin-blobs")}))
    assert cli.main(["score", str(res), "-o", str(tmp_path / "s4"), "--baseline", str(other)]) == 2


def test_a_tracker_gets_no_path_to_the_ground_truth(white_seq, tmp_path):
    """A spy tracker records everything the harness hands it: frames hold index, time,
    images and the rig at that frame (odometry; None without it), the rig is calibrated
    cameras; no string anywhere names the sequence folder or its ground truth, so a tracker
    has no path to it."""
    seen = []

    @register("spy-for-test")
    class Spy:
        kind, needs = "hand", "hand"

        def reset(self, rig, init):
            seen.append(("reset", rig, init))

        def step(self, frame):
            seen.append(("step", frame))
            return Lost("a spy does not track")

    try:
        track("spy-for-test", white_seq, tmp_path / "spy.json")
        n_odometry = len(seen)
        res = track("spy-for-test", white_seq, tmp_path / "spy2.json", odometry=False)
    finally:
        TRACKERS.pop("spy-for-test")
    frames = [s[1] for s in seen[:n_odometry] if s[0] == "step"]
    assert frames and all(set(vars(f)) == {"index", "time_s", "images", "rig"} for f in frames)
    assert all(isinstance(img, np.ndarray) for f in frames for img in f.images.values())
    assert isinstance(seen[0][1], StereoRig) and all(isinstance(f.rig, StereoRig) for f in frames)
    assert all(f.rig is None for s in seen[n_odometry:] if s[0] == "step" for f in [s[1]])
    assert json.loads(res.read_text())["odometry"] is False

    def strings(obj, depth=0):
        if depth > 4:
            return
        if isinstance(obj, str):
            yield obj
        elif isinstance(obj, dict):
            for k, v in obj.items():
                yield from strings(k, depth + 1)
                yield from strings(v, depth + 1)
        elif isinstance(obj, (list, tuple)):
            for v in obj:
                yield from strings(v, depth + 1)
        elif hasattr(obj, "__dict__"):
            yield from strings(vars(obj), depth + 1)

    everything = list(strings(seen))
    assert not any(str(white_seq) in s or "groundtruth" in s for s in everything)
    init = seen[0][2]
    assert set(init) == {"world_from_hand", "joints_rad", "time_s"}


def test_a_tracker_started_far_from_the_hand_reports_lost(white_seq):
    """Initialised 25 cm beside the hand, the edge search finds no outline: the tracker says
    it lost track instead of returning a confident wrong pose."""
    from sim.dataset import Sequence
    from trackers.catalog import get_tracker

    seq = Sequence(white_seq)
    gt = seq.groundtruth
    W = palm_pose(gt, 0)
    W[:3, 3] += [0.0, 0.25, 0.0]
    t = get_tracker("ukf-rigid-hand")
    t.reset(seq.rig, {"world_from_hand": W, "joints_rad": gt["hand_joints_rad"][0], "time_s": 0.0})
    out = [t.step(seq.frame(i)) for i in range(1, 4)]
    assert any(isinstance(o, Lost) for o in out)
    seq.close()


def test_lost_track_hysteresis_counts_its_frames():
    """TrackHealth (trackers.hand.track_health): lost after ``lost_frames`` bad frames in a
    row, claimed again only after as many good ones with edges along at least
    ``reacquire_fraction`` of the samples; a single bad frame while tracking or a single good
    one while lost changes nothing."""
    from trackers.hand.track_health import TrackHealth

    h = TrackHealth(3, reacquire_fraction=0.5)
    seq = [True, False, True, False, False, False, True, True, False, True, True, True, True]
    claims = [h.judge(g, 0.9) for g in seq]
    assert claims == [True, True, True, True, True, False, False, False, False, False, False, True, True]
    # frames that fit on edges along too few of the outline samples do not count towards it
    h = TrackHealth(3, reacquire_fraction=0.5)
    claims = [h.judge(g, share) for g, share in [(False, 0.9)] * 3 + [(True, 0.3)] * 5 + [(True, 0.6)] * 3]
    assert claims == [True, True, False] + [False] * 5 + [False, False, True]
    # while tracking, a frame that fits on few edges (the hand half occluded) is a good frame
    h = TrackHealth(3, reacquire_fraction=0.5)
    assert all(h.judge(True, 0.25) for _ in range(5))


def _track_through_blank_frames(seq_dir, name, blank):
    """(frame, output, true palm position) of ``name`` from the true first pose, the frames
    in ``blank`` (a range) replaced by one grey level: the sensor's blank, no hand."""
    from dataclasses import replace

    from sim.dataset import Sequence
    from trackers.catalog import get_tracker

    seq = Sequence(seq_dir)
    gt = seq.groundtruth
    t = get_tracker(name)
    t.reset(seq.rig, {"world_from_hand": palm_pose(gt, 0), "joints_rad": gt["hand_joints_rad"][0], "time_s": 0.0})
    out = []
    for i in range(1, len(gt["time_s"])):
        f = seq.frame(i)
        if i in blank:
            f = replace(f, images={k: np.full_like(v, 128) for k, v in f.images.items()})
        out.append((i, t.step(f), palm_pose(gt, i)[:3, 3]))
    seq.close()
    return out


def _palm_error(o, p) -> float:
    return float(np.linalg.norm(o.world_from_hand[:3, 3] - p))


@pytest.mark.parametrize("name", ["ukf-rigid-hand", "ukf-hand"])
def test_an_edge_tracker_coasts_through_blank_frames_and_re_acquires(white_seq, name):
    """trackers.hand.track_health on the 36-frame white-background sequence.

    Frames 22-27 blank (the hand moves 9 mm meanwhile): all Lost, so are frames 28 and 29 (the
    hysteresis asks for three frames that fit), then every frame is claimed again within 10 mm
    (measured 0.4-5.2 mm; a palm tracked throughout is 1-3 mm off). Frames 8-19 blank (the hand
    moves 53 mm, beyond the edge search's reach): the tracker may stay lost, but no frame it
    claims is more than 15 mm off. Without the hysteresis the rigid UKF claimed frame 20 at 42 mm
    and kept claiming to 156 mm."""
    short = _track_through_blank_frames(white_seq, name, range(22, 28))
    assert all(isinstance(o, Lost) for i, o, _ in short if 22 <= i < 30), [(i, type(o).__name__) for i, o, _ in short]
    back = [_palm_error(o, p) for i, o, p in short if i >= 30]
    assert all(isinstance(o, Estimate) for i, o, _ in short if i >= 30) and max(back) < 0.010, back
    long = _track_through_blank_frames(white_seq, name, range(8, 20))
    claimed = [(i, _palm_error(o, p)) for i, o, p in long if i >= 8 and isinstance(o, Estimate)]
    assert all(e < 0.015 for _, e in claimed), claimed


def test_pose_vectors_and_matrices_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(20):
        v = np.concatenate([rng.normal(size=3), rng.uniform(-1.2, 1.2, 3)])
        assert pose_vector(pose_matrix(v)) == pytest.approx(v, abs=1e-9)


def test_score_computes_the_nees_of_what_the_tracker_claims(white_seq, tmp_path):
    """A tracker that never moves from its initial pose and claims a 5 mm / 0.05 rad
    covariance: score's per-frame NEES equals the closed form e^T P^-1 e on the true pose
    error, and its NIS per degree of freedom is passed through."""
    from scipy.spatial.transform import Rotation

    from sim.dataset import Sequence

    P = np.diag([0.005 ** 2] * 3 + [0.05 ** 2] * 3)

    @register("still-for-test")
    class Still:
        kind, needs = "hand", "hand"

        def reset(self, rig, init):
            self.init = init

        def step(self, frame):
            return Estimate(self.init["world_from_hand"], self.init["joints_rad"], pose_cov=P, nis=12.0, nis_dof=4)

    try:
        res = track("still-for-test", white_seq, tmp_path / "still.json")
    finally:
        TRACKERS.pop("still-for-test")
    score(res, tmp_path / "s")
    rows = json.loads((tmp_path / "s" / "scores.json").read_text())["frames"]
    seq = Sequence(white_seq)
    gt = seq.groundtruth
    W0 = palm_pose(gt, 0)
    for r in rows:
        Wt = palm_pose(gt, r["frame"])
        e = np.concatenate([Wt[:3, 3] - W0[:3, 3], Rotation.from_matrix(W0[:3, :3].T @ Wt[:3, :3]).as_rotvec()])
        assert r["nees"] == pytest.approx(float(e @ np.linalg.solve(P, e)), rel=1e-9)
        # the marginals: P is diagonal, so each block's NEES is its share of the sum
        assert r["nees_position"] == pytest.approx(float(e[:3] @ e[:3]) / 0.005 ** 2, rel=1e-9)
        assert r["nees_rotation"] == pytest.approx(float(e[3:] @ e[3:]) / 0.05 ** 2, rel=1e-9)
        assert r["nis_per_dof"] == 3.0
    assert rows[-1]["nees"] > rows[1]["nees"]  # the hand moves away from where the tracker stays
    seq.close()
    summary = json.loads((tmp_path / "s" / "scores.json").read_text())["summary"]
    # NIS 12 on 4 dof every frame is far above chi-square(4)'s mean; the NEES grows with the motion
    assert summary["nis_consistency"] == "overconfident" and summary["nees_consistency"] == "overconfident"
    assert summary["nees_position_mean"] == pytest.approx(np.mean([r["nees_position"] for r in rows]))
    assert summary["nees_position_consistency"] in ("overconfident", "underconfident", "consistent")
    assert summary["kind"] == "hand" and summary["tracker"] == "still-for-test" and len(summary["scenario_sha256"]) == 64


def test_a_users_tracker_by_import_path(white_seq, tmp_path, monkeypatch):
    """A tracker outside this repository, given as package.module:Class with parameters on the
    command line, runs and is scored like a shipped one; a class that does not declare what
    it is, a missing class and an unknown parameter are refused in one line."""
    (tmp_path / "my_trackers.py").write_text(
        "from trackers.protocol import Estimate\n"
        "class Still:\n"
        "    kind, needs = 'hand', 'hand'\n"
        "    def __init__(self, lag=0):\n"
        "        self.params = {'lag': lag}\n"
        "    def reset(self, rig, init):\n"
        "        self.init = init\n"
        "    def step(self, frame):\n"
        "        return Estimate(self.init['world_from_hand'], self.init['joints_rad'])\n"
        "class Vague:\n"
        "    def reset(self, rig, init): pass\n"
        "    def step(self, frame): pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "r.json"
    assert cli.main(["track", "my_trackers:Still", str(white_seq), "-o", str(out), "--param", "lag=3"]) == 0
    doc = json.loads(out.read_text())
    assert doc["tracker"] == "my_trackers:Still" and doc["params"] == {"lag": 3} and len(doc["frames"]) == 35
    assert cli.main(["score", str(out), "-o", str(tmp_path / "s")]) == 0
    for bad in ("my_trackers:Vague", "my_trackers:Nothing", "no_such_module:X"):
        assert cli.main(["track", bad, str(white_seq), "-o", str(tmp_path / "b.json")]) == 2
    assert cli.main(["track", "my_trackers:Still", str(white_seq), "-o", str(tmp_path / "b.json"),
                     "--param", "speed=2"]) == 2
    assert not (tmp_path / "b.json").exists()


def test_the_nees_marginals_use_their_own_blocks_of_a_correlated_covariance():
    """hand_frame_errors with a covariance whose position and rotation are correlated: the
    marginal NEES is each block's error against that block alone (e_p^T P_pp^-1 e_p), not the
    conditional (Schur complement) form, and the two marginals differ from the total."""
    from scipy.spatial.transform import Rotation

    from models.hand.kinematics import forward_kinematics
    from models.hand.spec import load_spec
    from sim.harness.metrics import hand_frame_errors

    spec = load_spec()
    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6)) * np.r_[[0.004] * 3, [0.04] * 3][:, None]
    P = A @ A.T + np.diag([1e-6] * 3 + [1e-4] * 3)
    Wt = np.eye(4)
    Wt[:3, 3] = [0.1, 0.2, 0.5]
    W = Wt.copy()
    W[:3, 3] += [0.003, -0.002, 0.004]
    W[:3, :3] = Wt[:3, :3] @ Rotation.from_rotvec([0.02, -0.03, 0.01]).as_matrix()
    q = np.zeros(20)
    truth = {"world_from_hand": Wt, "joints_rad": q, "points_m": forward_kinematics(spec, q, Wt)["points"]}
    row = hand_frame_errors({"world_from_hand": W, "joints_rad": q, "pose_cov": P}, truth, [], spec=spec)
    e = np.concatenate([Wt[:3, 3] - W[:3, 3], Rotation.from_matrix(W[:3, :3].T @ Wt[:3, :3]).as_rotvec()])
    assert row["nees"] == pytest.approx(e @ np.linalg.solve(P, e), rel=1e-9)
    assert row["nees_position"] == pytest.approx(e[:3] @ np.linalg.solve(P[:3, :3], e[:3]), rel=1e-9)
    assert row["nees_rotation"] == pytest.approx(e[3:] @ np.linalg.solve(P[3:, 3:], e[3:]), rel=1e-9)
    assert abs(row["nees_position"] + row["nees_rotation"] - row["nees"]) > 1e-3 * row["nees"]
