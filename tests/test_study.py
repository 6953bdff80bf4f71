"""grasp-testbed study: a failure family through one command (sim/harness/study.py)."""

import csv
import hashlib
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


def test_a_study_runs_again_when_a_trackers_defaults_change(noise_set, tmp_path, capsys, monkeypatch):
    """The reuse key holds the tracker's parameters with their defaults: after a change of a
    default (the rigid UKF's lost_frames 3 -> 4) every sequence is tracked and scored again;
    a third run with the same defaults reuses those scores."""
    from trackers.hand.rigid_ukf import RigidHandUKF

    out = tmp_path / "study"
    args = ["study", "ukf-rigid-hand", str(noise_set), "-o", str(out), "--only", "seed=0"]
    assert cli.main(args) == 0
    monkeypatch.setitem(RigidHandUKF.__init__.__kwdefaults__, "lost_frames", 4)
    capsys.readouterr()
    assert cli.main(args) == 0
    err = capsys.readouterr().err
    assert err.count("tracked and scored") == 2 and "already scored" not in err
    assert cli.main(args) == 0
    assert capsys.readouterr().err.count("already scored") == 2


def test_a_panel_of_a_metric_that_cannot_go_below_zero_starts_at_zero():
    """``_y_limits``: a count that is 0 in every sequence is drawn from 0 to 1, not about 0;
    a range that does not reach below 0, or a metric with negative values, is left as it is."""
    from sim.harness.study import _y_limits

    assert _y_limits("lost_frames", [{"lost_frames": 0}, {"lost_frames": 0}], (-0.05, 0.05)) == (0.0, 1.0)
    assert _y_limits("lost_frames", [{"lost_frames": 0}, {"lost_frames": 4}], (-0.2, 4.2)) == (0.0, 4.2)
    assert _y_limits("keypoint_error_mean_mm", [{"keypoint_error_mean_mm": 7.0}], (6.0, 12.0)) == (6.0, 12.0)
    assert _y_limits("bias_mm", [{"bias_mm": -3.0}, {"bias_mm": 2.0}], (-3.5, 2.5)) == (-3.5, 2.5)


def test_the_plots_bars_stop_at_the_values_a_metric_can_take():
    """Two trials give Student's t of 12.7: the 95 % bar of an error of 0 and 10 mm (mean 5, half
    width 63.5) stops at 0 below, and that of a share of 0.5 and 1 stops at 1 above."""
    import numpy as np

    from sim.harness.study import _bar_ends

    mean, half = interval95([0.0, 10.0])
    ends = _bar_ends("keypoint_error_mean_mm", np.array([mean]), np.array([half]), [{"keypoint_error_mean_mm": 0.0}])
    assert ends[:, 0] == pytest.approx([5.0, half]) and half > 60
    mean, half = interval95([0.5, 1.0])
    ends = _bar_ends("share_under_20mm", np.array([mean]), np.array([half]), [{"share_under_20mm": 0.5}])
    assert ends[:, 0] == pytest.approx([0.75, 0.25])


def test_a_parameter_added_at_its_as_before_value_keeps_the_key():
    """A tracker's KEY_NEUTRAL parameter (added after studies were run) leaves the reuse key as
    it was while it has its as-before value, and changes it at any other value; pf-hand
    declares its forearm so."""
    from sim.harness.study import _settings_key
    from trackers.hand.pf_hand import HandPF

    before = {"particles": 64, "layers": 3}
    neutral = HandPF.KEY_NEUTRAL
    assert neutral["forearm_m"] == 0.0
    import trackers.catalog  # noqa: F401  (registers the shipped trackers)
    from trackers.registry import TRACKERS

    for name, cls in TRACKERS.items():  # every declared neutral value is the tracker's default
        for k, v in getattr(cls, "KEY_NEUTRAL", {}).items():
            assert cls().params[k] == v, (name, k)
    old = _settings_key("pf-hand", {}, "truth", None, resolved=before)
    assert _settings_key("pf-hand", {}, "truth", None, resolved=before | {"forearm_m": 0.0}, neutral=neutral) == old
    assert _settings_key("pf-hand", {}, "truth", None, resolved=before | {"forearm_m": 0.15}, neutral=neutral) != old
    assert _settings_key("pf-hand", {}, "truth", None, resolved=before | {"forearm_m": 0.0}) != old


def test_scores_of_an_older_scoring_version_are_made_again_without_tracking(noise_set, tmp_path, capsys, monkeypatch):
    """A kept score whose scoring_version is older is scored again from the kept results; the
    tracker does not run (track is replaced by one that fails the test), and the new scores
    carry the current version and equal a fresh score of the same results."""
    from sim.harness import scoring, study, tracking

    out = tmp_path / "study"
    args = ["study", "ukf-rigid-hand", str(noise_set), "-o", str(out), "--only", "seed=0"]
    assert cli.main(args) == 0
    paths = sorted((out / "scores").glob("*/scores.json"))
    assert len(paths) == 2
    before = [json.loads(p.read_text()) for p in paths]
    assert all(d["scoring_version"] == scoring.SCORING_VERSION for d in before)
    old = dict(before[0])
    old.pop("scoring_version")  # as written before the version existed
    paths[0].write_text(json.dumps(old))

    def no_tracking(*a, **k):
        raise AssertionError("the kept results were tracked again")

    monkeypatch.setattr(tracking, "track", no_tracking)
    capsys.readouterr()
    assert cli.main(args) == 0
    err = capsys.readouterr().err
    assert err.count("scored again") == 1 and err.count("already scored") == 1 and "tracked and scored" not in err
    again = json.loads(paths[0].read_text())
    assert again["scoring_version"] == scoring.SCORING_VERSION and again["study_settings"] == before[0]["study_settings"]
    assert again["summary"] == before[0]["summary"]
    assert study.SCORING_VERSION == scoring.SCORING_VERSION


def test_studies_of_two_trackers_share_one_set(noise_set, tmp_path, capsys):
    """study --sequences: the second tracker's study finds the set generated and keeps it
    (no sequence is generated again, none lands in its own folder), and both study.csv list
    the same sequences."""
    shared = tmp_path / "seqs"
    only = ["--only", "seed=0"]
    assert cli.main(["study", "ukf-rigid-hand", str(noise_set), "-o", str(tmp_path / "a"), "--sequences", str(shared)] + only) == 0
    capsys.readouterr()
    assert cli.main(["study", "ukf-hand", str(noise_set), "-o", str(tmp_path / "b"), "--sequences", str(shared)] + only) == 0
    err = capsys.readouterr().err
    assert "generated" not in err and err.count("kept") == 2
    assert not (tmp_path / "a" / "sequences").exists() and not (tmp_path / "b" / "sequences").exists()
    names = [[r["name"] for r in csv.DictReader(open(tmp_path / d / "study.csv"))] for d in ("a", "b")]
    assert names[0] == names[1] and len(names[0]) == 2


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


def test_a_tracker_that_raises_fails_its_sequence_not_the_study(noise_set, tmp_path, monkeypatch, capsys):
    """A tracker whose code raises on the noisy sequences: those are listed as failed with the
    error, the clean ones are scored and aggregated, and the command exits with status 2."""
    (tmp_path / "fragile.py").write_text(
        "import numpy as np\n"
        "from trackers.protocol import Estimate\n"
        "class Fragile:\n"
        "    kind, needs = 'hand', 'hand'\n"
        "    def __init__(self):\n"
        "        self.params = {}\n"
        "    def reset(self, rig, init):\n"
        "        self.init = init\n"
        "    def step(self, frame):\n"
        "        img = next(iter(frame.images.values())).astype(float)\n"
        "        if np.abs(np.diff(img, axis=1)).mean() > 30:\n"
        "            raise RuntimeError('cannot stand noise')\n"
        "        return Estimate(self.init['world_from_hand'], self.init['joints_rad'])\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "study"
    assert cli.main(["study", "fragile:Fragile", str(noise_set), "-o", str(out)]) == 2
    assert "2 sequences of the study failed" in capsys.readouterr().err
    study = json.loads((out / "study.json").read_text())
    assert {f["error"] for f in study["failed"]} == {"the tracker raised RuntimeError: cannot stand noise"}
    assert sorted(study["sequences"]) == ["n__pixel_sigma0__seed0", "n__pixel_sigma0__seed1"]
    assert len(list(csv.DictReader(open(out / "study.csv")))) == 2 and (out / "report.html").is_file()


def test_an_edited_set_file_does_not_reuse_old_sequences(noise_set, tmp_path, capsys):
    """A finished sequence is kept only if the set still gives the same scenario for its name."""
    out = tmp_path / "seqs"
    assert cli.main(["generate-set", str(noise_set), "-o", str(out)]) == 0
    base = noise_set.parent / "base.yaml"
    base.write_text(base.read_text().replace("duration_s: 0.3", "duration_s: 0.4"))
    capsys.readouterr()
    assert cli.main(["generate-set", str(noise_set), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "made from another scenario" in err and len(err.strip().splitlines()) == 1


def test_a_sequence_from_before_a_new_schema_field_is_still_kept(noise_set, tmp_path, capsys):
    """A field added to the schema later (its default keeps the old behaviour) is no difference:
    a stored scenario.yaml without it is resolved again before the comparison."""
    out = tmp_path / "seqs"
    assert cli.main(["generate-set", str(noise_set), "-o", str(out)]) == 0
    for seq in sorted(out.glob("n__*")):
        p = seq / "scenario.yaml"
        text = p.read_text()
        assert "clutter_height_m: null\n" in text
        p.write_text(text.replace("    clutter_height_m: null\n", ""))  # as an older version wrote it,
        manifest = json.loads((seq / "manifest.json").read_text())  # with its own manifest
        manifest["sha256"]["scenario.yaml"] = hashlib.sha256(p.read_bytes()).hexdigest()
        (seq / "manifest.json").write_text(json.dumps(manifest, indent=1))
    capsys.readouterr()
    assert cli.main(["generate-set", str(noise_set), "-o", str(out)]) == 0
    assert capsys.readouterr().err.count(" kept") == 4


def test_a_sequence_of_an_older_generator_is_not_reused(noise_set, tmp_path, capsys):
    """A finished sequence made by an older generator (which rendered differently) is refused,
    not mixed into a set made by this one."""
    out = tmp_path / "seqs"
    assert cli.main(["generate-set", str(noise_set), "-o", str(out)]) == 0
    seq = sorted(out.glob("n__*"))[0]
    meta = json.loads((seq / "meta.json").read_text())
    del meta["generator_version"]  # as version 1 wrote it
    (seq / "meta.json").write_text(json.dumps(meta))
    manifest = json.loads((seq / "manifest.json").read_text())
    manifest["sha256"]["meta.json"] = hashlib.sha256((seq / "meta.json").read_bytes()).hexdigest()
    (seq / "manifest.json").write_text(json.dumps(manifest, indent=1))
    capsys.readouterr()
    assert cli.main(["generate-set", str(noise_set), "-o", str(out)]) == 2
    assert "made by an older generator (version 1" in capsys.readouterr().err
