"""Box scoring (MOTChallenge text, IoU >= 0.5) reproduces py-motmetrics' own reference result on
its bundled TUD-Campus and TUD-Stadtmitte files (the expected values of its test suite), with
our own file reader and IoU."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from sim.harness.blob_metrics import box_iou, box_scores, read_motchallenge

DATA = Path(importlib.util.find_spec("motmetrics").origin).parent / "data"
#: py-motmetrics' tests/test_metrics.py, test_motchallenge_files: idf1, recall, precision, mota
EXPECTED = {"TUD-Campus": (0.557659, 0.582173, 0.941441, 0.526462),
            "TUD-Stadtmitte": (0.644619, 0.608997, 0.939920, 0.564014)}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_tud_sequences_match_py_motmetrics(name):
    s = box_scores(read_motchallenge(DATA / name / "gt.txt"), read_motchallenge(DATA / name / "test.txt"))
    idf1, recall, precision, mota = EXPECTED[name]
    assert s["idf1"] == pytest.approx(idf1, abs=1e-6) and s["mota"] == pytest.approx(mota, abs=1e-6)
    assert s["recall"] == pytest.approx(recall, abs=1e-6) and s["precision"] == pytest.approx(precision, abs=1e-6)


def test_box_iou_closed_form_and_bad_files(tmp_path):
    iou = box_iou([[0, 0, 2, 2]], [[1, 1, 2, 2], [5, 5, 1, 1], [0, 0, 2, 2]])
    assert np.allclose(iou, [[1 / 7, 0, 1]])  # overlap 1 of union 4 + 4 - 1
    bad = tmp_path / "bad.txt"
    bad.write_text("1,2,3\n")
    with pytest.raises(ValueError, match="line 1"):
        read_motchallenge(bad)


@pytest.fixture(scope="module")
def blob_seq(tmp_path_factory):
    from conftest import REPO

    from sim import scenario
    from sim.simulate import generate

    small = ["rig.size_px=[160,120]", "rig.focal_px=135", "rig.distortion=[0,0,0,0,0]", "duration_s=1.0"]
    return generate(scenario.load(REPO / "scenarios/blobs/face_hands.yaml", overrides=small),
                    tmp_path_factory.mktemp("mot") / "s", log=lambda s: None)


def _opencv_truth(seq_path):
    """Truth boxes by OpenCV (boundingRect of each identity's pixels, 1-based like MOTChallenge)."""
    import cv2

    from sim.dataset import Sequence
    from sim.harness.blob_metrics import MIN_GT_PIXELS, identity_groups, identity_image

    seq = Sequence(seq_path)
    gt = seq.groundtruth
    skin = list(gt["skin_part_ids"])
    groups = identity_groups(gt["part_names"], skin)
    out = {}
    for i in range(len(seq)):
        ident = identity_image(seq.image(seq.camera_names[0], "parts", i), skin, groups)
        for k in np.unique(ident[ident > 0]):
            m = (ident == k).astype(np.uint8)
            if m.sum() >= MIN_GT_PIXELS:
                x, y, w, h = cv2.boundingRect(m)
                out.setdefault(i + 1, []).append((int(k), x + 1.0, y + 1.0, float(w), float(h)))
    seq.close()
    return out


def test_motchallenge_results_are_scored_against_the_skin_identities(blob_seq, tmp_path, capsys, monkeypatch):
    """A MOTChallenge file of any program, scored by `score FILE.txt --sequence`: the truth boxes
    are OpenCV's bounding rectangles of the identities; the scores equal py-motmetrics' own
    file loader and IoU matcher run on the gt.txt the score writes."""
    import motmetrics as mm

    from sim import cli
    from sim.harness.blob_metrics import read_motchallenge, write_motchallenge

    truth = _opencv_truth(blob_seq)
    assert len(truth) >= 25 and max(len(v) for v in truth.values()) == 3  # a face and two hands
    # perfect boxes: every score is perfect
    perfect = tmp_path / "perfect.txt"
    write_motchallenge(perfect, truth)
    assert cli.main(["score", str(perfect), "--sequence", str(blob_seq), "-o", str(tmp_path / "p")]) == 0
    s = json.loads((tmp_path / "p/scores.json").read_text())["summary"]
    assert s["kind"] == "boxes" and s["mota"] == 1.0 and s["idf1"] == 1.0 and s["iou_match"] == 0.5
    assert read_motchallenge(tmp_path / "p/gt.txt") == truth
    # a worse tracker: boxes shifted by half their width on odd frames, one identity dropped,
    # the ids of two identities swapped after frame 15
    rng = np.random.default_rng(0)
    hyp = {}
    for f, boxes in truth.items():
        for ident, left, top, w, h in boxes:
            if ident == 2 and f % 4 == 0:
                continue
            if f > 15 and ident in (1, 3):
                ident = 4 - ident
            left += (w / 2 if f % 2 else 0) + rng.normal(0, 0.5)
            hyp.setdefault(f, []).append((ident, left, top, w, h))
    worse = tmp_path / "worse.txt"
    write_motchallenge(worse, hyp)
    capsys.readouterr()
    assert cli.main(["score", str(worse), "--sequence", str(blob_seq), "-o", str(tmp_path / "w"),
                     "--tracker", "made-up", "--baseline", str(tmp_path / "p/scores.json")]) == 2  # another tracker
    assert cli.main(["score", str(worse), "--sequence", str(blob_seq), "-o", str(tmp_path / "w")]) == 0
    ours = json.loads((tmp_path / "w/scores.json").read_text())["summary"]
    # py-motmetrics 1.4's iou_matrix still calls np.asfarray, which NumPy 2 removed: give it back
    monkeypatch.setattr(np, "asfarray", lambda a, dtype=float: np.asarray(a, dtype=dtype), raising=False)
    gt = mm.io.loadtxt(str(tmp_path / "w/gt.txt"), fmt="mot15-2D")
    ts = mm.io.loadtxt(str(worse), fmt="mot15-2D")
    acc = mm.utils.compare_to_groundtruth(gt, ts, "iou", distth=0.5)
    ref = mm.metrics.create().compute(acc, metrics=["mota", "idf1", "num_switches", "num_misses"], name="x").loc["x"]
    assert ours["mota"] == pytest.approx(ref["mota"], abs=1e-9) and ours["idf1"] == pytest.approx(ref["idf1"], abs=1e-9)
    assert ours["id_switches"] == ref["num_switches"] > 0 and ours["misses"] == ref["num_misses"] > 0
    assert "report.html" in {p.name for p in (tmp_path / "w").iterdir()}


def test_bad_motchallenge_inputs_are_one_line_errors(blob_seq, tmp_path, capsys):
    from sim import cli

    f = tmp_path / "r.txt"
    f.write_text("0,1,5,5,10,10,1,-1,-1,-1\n")
    for args, says in ((["score", str(f)], "give --sequence"),
                       (["score", str(f), "--sequence", str(blob_seq)], "frame 0 is outside"),
                       (["score", str(f), "--sequence", str(blob_seq), "--camera", "nope"], "not a camera")):
        capsys.readouterr()
        assert cli.main(args) == 2
        err = capsys.readouterr().err
        assert says in err and len(err.strip().splitlines()) == 1


def test_an_empty_result_is_standard_json_and_its_own_baseline(blob_seq, tmp_path):
    """A program that found nothing: precision has no value (null, not NaN, in scores.json),
    and the score compared with itself is no regression."""
    from sim import cli

    empty = tmp_path / "empty.txt"
    empty.write_text("")
    assert cli.main(["score", str(empty), "--sequence", str(blob_seq), "-o", str(tmp_path / "e")]) == 0
    text = (tmp_path / "e/scores.json").read_text()

    def no_constants(name):
        raise AssertionError(f"{name} in scores.json")

    s = json.loads(text, parse_constant=no_constants)["summary"]
    assert s["precision"] is None and s["recall"] == 0.0 and s["misses"] == s["objects"] > 0
    assert cli.main(["score", str(empty), "--sequence", str(blob_seq), "-o", str(tmp_path / "e2"),
                     "--baseline", str(tmp_path / "e/scores.json")]) == 0


def test_motchallenge_reader_refuses_repeated_ids_and_non_numbers(tmp_path):
    f = tmp_path / "r.txt"
    f.write_text("1,1,5,5,10,10,1,-1,-1,-1\n1,1,7,7,10,10,1,-1,-1,-1\n")
    with pytest.raises(ValueError, match="line 2: id 1 has a box in frame 1 already"):
        read_motchallenge(f)
    f.write_text("1,1,5,nan,10,10,1,-1,-1,-1\n")
    with pytest.raises(ValueError, match="line 1: expected four finite numbers"):
        read_motchallenge(f)
