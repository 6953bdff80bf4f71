"""Keypoint results (a detector's or tracker's named keypoints, 2D and/or 3D) scored as the field
reports them: MPJPE, 2D error, PCK and its AUC, per keypoint and per visibility class, checked on
results whose errors are known by construction."""

import json

import numpy as np
import pytest
from conftest import REPO

from sim import cli, scenario
from sim.dataset import Sequence
from sim.simulate import generate

HAND = [f"hand/{d}_tip" for d in ("thumb", "index", "middle", "ring", "little")] + ["hand/wrist"]


@pytest.fixture(scope="module")
def seq_dir(tmp_path_factory):
    scn = scenario.load(REPO / "scenarios/tracking/white_rigid.yaml",
                        overrides=["rig.size_px=[256,192]", "rig.focal_px=275", "duration_s=0.3"])
    return generate(scn, tmp_path_factory.mktemp("kp") / "seq", log=lambda s: None)


def _results(seq_dir, path, offset_m=(0.0, 0.0, 0.0), offset_px=(0.0, 0.0), lost=(), names=HAND):
    seq = Sequence(seq_dir)
    gt = seq.groundtruth
    kn = [str(n) for n in gt["keypoint_names"]]
    frames = []
    for i in range(len(seq)):
        if i in lost:
            frames.append({"frame": i, "step_s": 0.0, "lost": "planted"})
            continue
        k3 = {n: (gt["keypoints_world_m"][i, kn.index(n)] + offset_m).tolist() for n in names}
        k2 = {c: {n: (gt["keypoints_uv_px"][i, ci, kn.index(n)] + offset_px).tolist() for n in names
                  if gt["keypoints_in_image"][i, ci, kn.index(n)]} for ci, c in enumerate(seq.camera_names)}
        frames.append({"frame": i, "step_s": 0.001, "keypoints_3d_m": k3, "keypoints_2d_px": k2})
    n = len(seq)
    seq.close()
    path.write_text(json.dumps({"tracker": "planted", "kind": "keypoints", "sequence": str(seq_dir), "frames": frames}))
    return path, n


def _score(path, out):
    assert cli.main(["score", str(path), "-o", str(out)]) == 0
    return json.loads((out / "scores.json").read_text())["summary"]


def test_exact_keypoints_score_perfectly(seq_dir, tmp_path):
    s = _score(_results(seq_dir, tmp_path / "r.json")[0], tmp_path / "s")
    assert s["mpjpe_mm"] == pytest.approx(0, abs=1e-9) and s["pck3d_20mm"] == 1.0 and s["pck3d_auc_20_50mm"] == 1.0
    assert s["error2d_mean_px"] == pytest.approx(0, abs=1e-9) and s["pck2d_10px"] == 1.0
    assert set(s["per_keypoint_3d"]) == set(HAND) and s["kind"] == "keypoints"


def test_known_offsets_give_known_scores(seq_dir, tmp_path):
    """15 mm off in 3D: MPJPE 15, PCK 0 at 10 mm and all but the lost frame from 20 mm on; (3, 4)
    px off in 2D: 5 px everywhere, PCK 0 at 4 px and all from 6 px (exactly 5 is left alone:
    rounding puts the errors either side of it); a lost frame fails at every threshold."""
    path, n = _results(seq_dir, tmp_path / "r.json", offset_m=(0.015, 0, 0), offset_px=(3.0, 4.0), lost=(2,))
    s = _score(path, tmp_path / "s")
    assert s["mpjpe_mm"] == pytest.approx(15.0, abs=1e-6)
    assert s["pck3d"]["10"] == 0.0 and s["pck3d"]["20"] == pytest.approx((n - 1) / n)
    assert s["pck3d_20mm"] == pytest.approx((n - 1) / n) and s["lost_frames"] == 1
    assert s["error2d_mean_px"] == pytest.approx(5.0, abs=1e-9)
    assert s["pck2d"]["4"] == 0.0 and s["pck2d"]["6"] == pytest.approx(s["pck2d"]["30"]) and s["pck2d"]["6"] < 1.0
    vis = s["per_visibility_3d"]
    assert sum(v["pairs"] for v in vis.values()) == n * len(HAND)


def test_bad_keypoint_results_are_one_line(seq_dir, tmp_path):
    path, _ = _results(seq_dir, tmp_path / "r.json", names=HAND[:1])
    doc = json.loads(path.read_text())
    doc["frames"][0]["keypoints_3d_m"]["hand/sixth_finger"] = [0, 0, 0]
    path.write_text(json.dumps(doc))
    assert cli.main(["score", str(path), "-o", str(tmp_path / "s")]) == 2
    doc["frames"][0]["keypoints_3d_m"] = [1, 2, 3]
    path.write_text(json.dumps(doc))
    assert cli.main(["score", str(path), "-o", str(tmp_path / "s")]) == 2


def test_a_keypoint_tracker_through_the_harness(seq_dir, tmp_path, monkeypatch):
    """A detector of kind keypoints (by import path) that reports the palm where it started:
    its MPJPE is the hand's motion, the same as the rigid error the harness measures."""
    (tmp_path / "kp_det.py").write_text(
        "import numpy as np\n"
        "from trackers.protocol import KeypointEstimate\n"
        "class StartPoint:\n"
        "    kind, needs = 'keypoints', 'hand'\n"
        "    def reset(self, rig, init):\n"
        "        self.p = np.asarray(init['world_from_hand'])[:3, 3]\n"
        "    def step(self, frame):\n"
        "        return KeypointEstimate(points_3d_m={'hand/wrist': self.p})\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "r.json"
    assert cli.main(["track", "kp_det:StartPoint", str(seq_dir), "-o", str(out)]) == 0
    s = _score(out, tmp_path / "s")
    seq = Sequence(seq_dir)
    gt = seq.groundtruth
    w = [str(n) for n in gt["keypoint_names"]].index("hand/wrist")
    p0 = gt["hand_palm_pos_m"][0]
    expect = 1000 * np.mean([np.linalg.norm(gt["keypoints_world_m"][i, w] - p0) for i in range(1, len(seq))])
    seq.close()
    assert s["mpjpe_mm"] == pytest.approx(expect, rel=1e-9) and s["keypoints_3d"] == ["hand/wrist"]


STAND_IN = r'''
import json, sys
import cv2
init = None
for line in sys.stdin:
    msg = json.loads(line)
    if msg["type"] == "hello":
        out = {"kind": "keypoints", "needs": "hand", "name": "stand-in", "params": {"version": 1}}
    elif msg["type"] == "reset":
        init = msg["init"]
        assert len(msg["rig"]["cameras"]) == 2
        out = {"ok": True}
    elif msg["type"] == "frame":
        img = cv2.imread(msg["images"]["left"])
        assert img is not None and img.shape[2] == 3
        if msg["index"] == 3:
            out = {"lost": "planted"}
        else:
            p = [row[3] for row in init["world_from_hand"][:3]]
            out = {"keypoints_3d_m": {"hand/wrist": p}, "confidence": {"hand/wrist": 0.5}}
    else:
        break
    print(json.dumps(out), flush=True)
'''


def test_a_program_in_its_own_process(seq_dir, tmp_path):
    """The frame protocol: a stand-in detector script, run as its own process, is given the
    calibration, the declared init and each frame's images as files (never the sequence's
    path), and its answers are scored like any keypoint results."""
    import sys

    script = tmp_path / "stand_in.py"
    script.write_text(STAND_IN)
    out = tmp_path / "r.json"
    assert cli.main(["track", "--tracker-cmd", f"{sys.executable} {script}", str(seq_dir), "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["tracker"] == "cmd:stand-in" and doc["params"] == {"version": 1} and doc["kind"] == "keypoints"
    assert [f["frame"] for f in doc["frames"] if "lost" in f] == [3]
    s = _score(out, tmp_path / "s")
    assert s["lost_frames"] == 1 and s["mpjpe_mm"] is not None and s["keypoints_3d"] == ["hand/wrist"]
    for bad in ("print('not json')", "import sys; sys.exit(3)",
                "import json,sys; print(json.dumps({'kind': 'poses', 'needs': 'hand'}), flush=True)"):
        (tmp_path / "bad.py").write_text(bad)
        assert cli.main(["track", "--tracker-cmd", f"{sys.executable} {tmp_path / 'bad.py'}", str(seq_dir),
                         "-o", str(tmp_path / "b.json")]) == 2
    assert not (tmp_path / "b.json").exists()
