"""Box scoring (MOTChallenge text, IoU >= 0.5) reproduces py-motmetrics' own reference result on
its bundled TUD-Campus and TUD-Stadtmitte files (the expected values of its test suite), with
our own file reader and IoU."""

import importlib.util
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
