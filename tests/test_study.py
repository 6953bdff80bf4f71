"""grasp-testbed study: a failure family through one command (sim/harness/study.py)."""

import csv
import json

import pytest
from conftest import small_hand_set

from sim import cli
from sim.harness.study import interval95, parse_breakdown


@pytest.fixture
def noise_set(tmp_path):
    return small_hand_set(tmp_path, {"noise.pixel_sigma": [0, 60], "seed": [0, 1]})


def test_interval_and_breakdown_parsing():
    mean, half = interval95([1.0, 2.0, 3.0])
    assert mean == 2.0 and half == pytest.approx(4.302653 * 1.0 / 3 ** 0.5, rel=1e-6)  # t(0.975, 2) s / sqrt(n)
    assert interval95([5.0]) == (5.0, None)
    assert parse_breakdown("keypoint_error_mean_mm>20") == ("keypoint_error_mean_mm", ">", 20.0)
    with pytest.raises(ValueError, match="breakdown"):
        parse_breakdown("mota is low")


def test_a_study_over_pixel_noise(noise_set, tmp_path, capsys):
    out = tmp_path / "study"
    args = ["study", "ukf-rigid-hand", str(noise_set), "-o", str(out), "--breakdown", "palm_error_mean_mm>-1"]
    assert cli.main(args) == 0
    rows = list(csv.DictReader(open(out / "study.csv")))
    assert len(rows) == 4 and {r["noise.pixel_sigma"] for r in rows} == {"0", "60"}
    agg = list(csv.DictReader(open(out / "aggregate.csv")))
    kp = [a for a in agg if a["variable"] == "noise.pixel_sigma" and a["metric"] == "keypoint_error_mean_mm"]
    assert [a["value"] for a in kp] == ["0", "60"] and all(a["n"] == "2" for a in kp)
    for a in kp:  # the mean of the two seeds' scores
        vals = [float(r["keypoint_error_mean_mm"]) for r in rows if r["noise.pixel_sigma"] == a["value"]]
        assert float(a["mean"]) == pytest.approx(sum(vals) / 2)
    study = json.loads((out / "study.json").read_text())
    assert study["variables"] == ["noise.pixel_sigma", "seed"]
    assert study["breakdown"]["noise.pixel_sigma"]["value"] == 0  # every error is above -1 mm: the first value
    assert (out / "noise_pixel_sigma.png").is_file() and (out / "noise_seed.png").is_file()
    capsys.readouterr()
    # resumed: nothing is generated, tracked or scored again
    assert cli.main(args) == 0
    err = capsys.readouterr().err
    assert err.count("already scored") == 4 and "tracked and scored" not in err


def test_a_subset_and_bad_selections(noise_set, tmp_path):
    out = tmp_path / "only"
    assert cli.main(["study", "ukf-rigid-hand", str(noise_set), "-o", str(out), "--only", "noise.pixel_sigma=60"]) == 0
    rows = list(csv.DictReader(open(out / "study.csv")))
    assert len(rows) == 2 and {r["noise.pixel_sigma"] for r in rows} == {"60"}
    assert sorted(p.name for p in (out / "sequences").iterdir() if p.is_dir()) == sorted(r["name"] for r in rows)
    assert cli.main(["study", "ukf-rigid-hand", str(noise_set), "-o", str(out), "--only", "rig.baseline_m=1"]) == 2
    assert cli.main(["study", "ukf-rigid-hand", str(noise_set), "-o", str(out), "--only", "seed=7"]) == 2
    assert cli.main(["study", "no-such-tracker", str(noise_set), "-o", str(out)]) == 2


def test_info_and_verify_understand_set_folders(noise_set, tmp_path, capsys):
    out = tmp_path / "set"
    assert cli.main(["generate-set", str(noise_set), "-o", str(out), "--trials", "1"]) == 0
    capsys.readouterr()
    assert cli.main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "sequences  4" in text and "noise.pixel_sigma: 0, 60" in text
    assert cli.main(["verify", str(out)]) == 0
    assert "4 sequences complete and intact" in capsys.readouterr().out
    victim = next(p for p in sorted(out.iterdir()) if p.is_dir()) / "meta.json"
    victim.write_text(victim.read_text() + " ")
    assert cli.main(["verify", str(out)]) == 2
    assert cli.main(["info", str(tmp_path)]) == 2  # neither a sequence nor a set
