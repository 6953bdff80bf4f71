"""Sets of sequences: expansion, parallel generation, resume, and the set's manifest."""

import json
import subprocess
import sys

import pytest
import yaml

from conftest import REPO
from sim.scenario import ScenarioError
from sim.studyset import expand

SMALL = ["rig.size_px=[64,48]", "rig.focal_px=80", "noise.pixel_sigma=0", "duration_s=0.1"]


def write_set(tmp_path, doc):
    p = tmp_path / "set.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def test_expansion_is_cases_times_grid(tmp_path):
    header, jobs = expand(REPO / "scenarios/grasp/study.yaml")
    assert len(jobs) == 6 * 5 * 20  # the report's protocol: 20 trials x 5 participants per case
    assert jobs[0]["name"] == "cylinder_cylindrical__p1__t0"
    _, few = expand(REPO / "scenarios/grasp/study.yaml", trials=2)
    assert len(few) == 6 * 5 * 2


def test_bad_set_files(tmp_path):
    with pytest.raises(ScenarioError, match="kind: set"):
        expand(write_set(tmp_path, {"schema_version": 1, "name": "x"}))
    with pytest.raises(ScenarioError, match="base: scenario file not found"):
        expand(write_set(tmp_path, {"schema_version": 1, "kind": "set", "base": "missing.yaml"}))
    doc = {"schema_version": 1, "kind": "set", "base": str(REPO / "scenarios/demo/drop_objects.yaml"),
           "grid": {"seed": "lots"}}
    with pytest.raises(ScenarioError, match="grid.seed"):
        expand(write_set(tmp_path, doc))


def test_generate_set_in_parallel_and_resume(tmp_path):
    doc = {"schema_version": 1, "kind": "set", "name": "tiny",
           "base": str(REPO / "scenarios/demo/drop_objects.yaml"),
           "cases": [{"name": "drop", "set": {k.split("=")[0]: yaml.safe_load(k.split("=")[1]) for k in SMALL}}],
           "grid": {"seed": [0, 1, 2]}}
    p = write_set(tmp_path, doc)
    out = tmp_path / "set"
    cmd = [sys.executable, "-m", "sim.cli", "generate-set", str(p), "-o", str(out), "-j", "2"]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "set.json").read_text())
    names = [x["name"] for x in s["sequences"]]
    assert names == ["drop__seed0", "drop__seed1", "drop__seed2"]
    assert all(x["status"] == "generated" for x in s["sequences"])
    assert (out / "summary.csv").read_text().count("\n") == 4
    # different seeds, different sequences; the set manifest records each one's manifest hash
    assert len({x["manifest_sha256"] for x in s["sequences"]}) == 3
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0 and all(x["status"] == "kept" for x in json.loads((out / "set.json").read_text())["sequences"])
    # a bad case stops the set before anything is generated, naming the case
    doc["cases"][0]["set"]["camera_fps"] = -1
    r = subprocess.run([sys.executable, "-m", "sim.cli", "generate-set", str(write_set(tmp_path, doc)), "-o",
                        str(tmp_path / "bad")], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 2 and "case drop__seed0" in r.stderr and "camera_fps" in r.stderr
    assert not (tmp_path / "bad").exists()


def test_analyze_grasps_recovers_the_programs_via_points(tmp_path):
    import csv

    doc = {"schema_version": 1, "kind": "set", "name": "mini",
           "base": str(REPO / "scenarios/grasp/cylinder_cylindrical.yaml"),
           "cases": [{"name": "cyl", "set": {"rig.size_px": [48, 36], "rig.focal_px": 60, "noise.pixel_sigma": 0}}],
           "grid": {"subject.participant": [1, 4], "subject.grasp.trial": {"range": 2}}}
    out = tmp_path / "set"
    from sim.studyset import generate_set
    from sim.harness.analysis import analyze

    generate_set(write_set(tmp_path, doc), out, jobs=2, log=lambda s: None)
    res = analyze(out, log=lambda s: None)
    rows = list(csv.DictReader(open(res / "via_points.csv")))
    assert rows, "no via-point found"
    # the raised via-point and the pre-grasp stop of the programs are where the average slows
    found = sorted(float(r["t_norm"]) for r in rows)
    via, pre = float(rows[0]["program_via_t_norm"]), float(rows[0]["program_pregrasp_t_norm"])
    assert min(abs(f - via) for f in found) < 0.04 and min(abs(f - pre) for f in found) < 0.04
    var = list(csv.DictReader(open(res / "variability.csv")))
    assert len(var) == 8 and all(float(v["mean_sd_within_m"]) > 0 for v in var)
    assert (res / "cylinder_cylindrical.png").stat().st_size > 10_000


def test_check_grasps_by_physics_alone_and_resume(tmp_path):
    """Two trials of the pinch, judged without rendering; the CSV resumes."""
    doc = {"schema_version": 1, "kind": "set", "name": "pinch",
           "base": str(REPO / "scenarios/grasp/cylinder_cylindrical.yaml"),
           "cases": [{"name": "matchbox_pinch", "set": {"objects.0.type": "matchbox", "objects.0.name": "matchbox",
                                                        "subject.grasp.type": "pinch", "subject.grasp.object": "matchbox"}}],
           "grid": {"subject.participant": [1], "subject.grasp.trial": {"range": 20}}}
    p = write_set(tmp_path, doc)
    out = tmp_path / "check.csv"
    cmd = [sys.executable, "-m", "sim.cli", "check-grasps", str(p), "-o", str(out), "--trials", "2", "-j", "2"]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "matchbox_pinch: 2/2 succeeded (100 %)" in r.stdout and "all: 2/2" in r.stdout
    rows = out.read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("name,case,participant,trial,success")
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0 and "2 of 2 trials already checked" in r.stderr and "all: 2/2" in r.stdout
    assert out.read_text().splitlines() == rows
    # a run stopped before its first row leaves an empty file: the next run starts it afresh,
    # header first (it used to append rows without one, which the run after refused)
    out.write_text("")
    for _ in range(2):
        r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
        assert r.returncode == 0 and "all: 2/2" in r.stdout, r.stderr
    again = out.read_text().splitlines()  # the rows in the order the two workers finished
    assert again[0] == rows[0] and sorted(again[1:]) == sorted(rows[1:])
