"""Bad input gets one clear line and nothing is written where it should not be: the cases a
fuzzer and a new user found (each was a traceback, a hang, a silent acceptance or a write
outside the output folder)."""

import contextlib
import io
import json

import numpy as np
import pytest
import yaml
from conftest import REPO, TINY, write_scenario

from sim import cli, scenario
from sim.scenario import ScenarioError
from sim.studyset import expand

#: A one-frame scene (32 x 24 px) that generates in well under a second.
ONE_FRAME = {"schema_version": 1, "name": "one", "duration_s": 0.04, "camera_fps": 25, "physics_dt_s": "1/500",
             "sensor_hz": 25, "rig": {"preset": "grasp-lab", "size_px": [32, 24], "focal_px": 40.0, "position_m": [-0.95, 0.0, 1.3],
                     "look_at_m": [0.0, 0.0, 0.8]},
             "scene": {"table": {"enabled": False}}}


def cli_run(*args):
    """(exit status, stderr lines) of the command line run in this process."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = cli.main([str(a) for a in args])
    return rc, err.getvalue().strip().splitlines()


def one_error(rc, lines, *words):
    assert rc == 2, lines
    errors = [ln for ln in lines if ln.startswith("grasp-testbed: error:")]
    assert len(errors) == 1, lines
    for w in words:
        assert w in errors[0], errors[0]
    return errors[0]


def _set_file(tmp_path, **changes):
    write_scenario(tmp_path / "base.yaml", ONE_FRAME)
    doc = {"schema_version": 1, "kind": "set", "name": "s", "base": "base.yaml",
           "cases": [{"name": "a", "set": {}}]} | changes
    return write_scenario(tmp_path / "set.yaml", doc)


@pytest.mark.parametrize("name", ["../escape", "/abs", "a/b", "", "..", ".hidden", "x y", "a\nb"])
def test_set_case_names_cannot_leave_the_output_folder(tmp_path, name):
    p = _set_file(tmp_path, cases=[{"name": name, "set": {}}])
    with pytest.raises(ScenarioError, match=r"cases\[0\].name"):
        expand(p)
    out = tmp_path / "runs" / "out"
    rc, lines = cli_run("generate-set", p, "-o", out)
    one_error(rc, lines, str(p), "cannot name a sequence folder")
    assert sorted(q.name for q in tmp_path.iterdir()) == ["base.yaml", "set.yaml"]  # nothing written anywhere


def test_grid_values_that_are_no_plain_word_name_their_sequence_by_position(tmp_path):
    """A grid value with a path in it, or a list, cannot become part of a folder name: the
    sequence is named by the value's position on its axis, and set.json keeps the value."""
    _, jobs = expand(_set_file(tmp_path, grid={"rig.look_at_m": [[0, 0, 0.8], [0, 0.1, 0.8]]}))
    assert [j["name"] for j in jobs] == ["a__look_at_m-v0", "a__look_at_m-v1"]
    p = _set_file(tmp_path, grid={"description": ["../up", "fine"]})
    _, jobs = expand(p)
    assert [j["name"] for j in jobs] == ["a__description-v0", "a__descriptionfine"]
    assert jobs[0]["values"] == {"description": "../up"}
    out = tmp_path / "runs" / "out"
    rc, lines = cli_run("generate-set", p, "-o", out, "-j", "1")
    assert rc == 0, lines
    assert sorted(q.name for q in tmp_path.iterdir()) == ["base.yaml", "runs", "set.yaml"]
    assert sorted(q.name for q in (tmp_path / "runs").iterdir()) == ["out"]
    assert json.loads((out / "set.json").read_text())["sequences"][0]["values"] == {"description": "../up"}
    p = _set_file(tmp_path, name="../s")
    with pytest.raises(ScenarioError, match="name: .*cannot name"):
        expand(p)
    assert expand(_set_file(tmp_path, name=2024, cases=[{"name": 7, "set": {}}]))[1][0]["name"] == "7"


def test_aliases_are_read_but_cannot_explode(tmp_path):
    doc = yaml.safe_dump(TINY)
    p = tmp_path / "alias.yaml"
    p.write_text(doc.replace("look_at_m:\n", "look_at_m: &target\n", 1) + "extra_target: *target\n")
    one_error(*cli_run("validate", p), str(p), "extra_target")  # read, then refused as an unknown key
    bomb = tmp_path / "bomb.yaml"
    levels = "a0: &a0 [1, 2, 3]\n" + "".join(f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 10)}]\n" for k in range(1, 12))
    bomb.write_text(levels)
    one_error(*cli_run("validate", bomb), str(bomb), "through aliases")


@pytest.mark.parametrize("changes, field", [
    ({"cases": 5}, "cases"), ({"cases": [5]}, "cases[0]"), ({"cases": [{"name": "a", "set": 3}]}, "cases[0]"),
    ({"grid": {"seed": {"range": 10**9}}}, "grid.seed"), ({"grid": {"seed": list(range(200)), "duration_s": list(range(1, 101))}}, "grid"),
    ({"schema_version": "2020-01-01"}, "schema_version"), ({"description": 5}, "description"),
    ({"cases": [{"name": "a", "set": {}}, {"name": "a", "set": {}}]}, "cases[1].name"),
])
def test_malformed_set_files_name_the_field(tmp_path, changes, field):
    p = _set_file(tmp_path, **changes)
    rc, lines = cli_run("validate", p)
    one_error(rc, lines, str(p), f"{field}:")


def test_deeply_nested_yaml_and_overrides(tmp_path):
    p = tmp_path / "deep.yaml"
    p.write_text(yaml.safe_dump(TINY) + "description: " + "[" * 20000 + "]" * 20000 + "\n")
    one_error(*cli_run("validate", p), str(p), "nested more deeply")
    ok = write_scenario(tmp_path / "ok.yaml", TINY)
    one_error(*cli_run("validate", ok, "--set", "description=" + "[" * 5000 + "]" * 5000), "description", "nested")


@pytest.mark.parametrize("override, field", [
    ("objects.0.position_m={uniform: [[-1e308, 0, 0], [1e308, 1, 1]]}", "objects[0].position_m.uniform"),
    ("camera_fps=1e-320", "camera_fps"), ("physics_dt_s=1e-20", "physics_dt_s"), ("sensor_hz=1e-300", "sensor_hz"),
    ("duration_s=3600", "duration_s"),  # 108,000 frames at 30 fps
    ("objects=" + json.dumps([{"type": "box", "position_m": [0, 0, 1]}] * 100000), "objects"),
    ("subject.others=" + json.dumps([{"person": 1}] * 50), "subject.others"),
    ("rig.size_px=[100000,100000]", "rig.size_px[0]"),
])
def test_what_hung_or_overflowed_is_refused_at_once(tmp_path, override, field):
    p = write_scenario(tmp_path / "s.yaml", TINY)
    one_error(*cli_run("validate", p, "--set", override), f"{field}:")


def test_duplicate_keys_and_dates(tmp_path):
    p = tmp_path / "dup.yaml"
    p.write_text(yaml.safe_dump(TINY) + "seed: 5\n")
    one_error(*cli_run("validate", p), str(p), "line", "the key 'seed' is given twice")
    q = tmp_path / "date.yaml"
    q.write_text(yaml.safe_dump(TINY | {"name": "x"}).replace("name: x", "name: 2020-01-01"))
    assert scenario.load(q).name == "2020-01-01"  # a string, as written


def test_object_mjcf_without_a_named_body(tmp_path):
    (tmp_path / "obj.xml").write_text("<mujoco><worldbody><body><geom size='0.05'/></body></worldbody></mujoco>")
    doc = TINY | {"objects": [{"type": "mjcf", "file": "obj.xml", "position_m": [0, 0, 1]}]}
    p = write_scenario(tmp_path / "s.yaml", doc)
    one_error(*cli_run("validate", p), "objects[0].file", "top-level body needs a name")


@pytest.mark.parametrize("kind", ["bvh", "mapping"])
def test_binary_model_files(tmp_path, kind):
    (tmp_path / "junk").write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe" * 20)
    subj = {"type": "humanoid", "motions": [{"type": "bvh", "file": "junk", "duration_s": 1.0}]} if kind == "bvh" \
        else {"type": "humanoid", "model": "junk"}
    p = write_scenario(tmp_path / "s.yaml", TINY | {"subject": subj})
    one_error(*cli_run("validate", p), "junk", "not a text file")


def test_a_penetrating_start_is_reported(tmp_path, capsys):
    doc = TINY | {"objects": [{"type": "box", "name": "sunk", "position_m": [0.0, 0.0, 0.70]}]}  # table top at 0.75 m
    p = write_scenario(tmp_path / "s.yaml", doc | {"duration_s": 0.1})
    rc, lines = cli_run("validate", p, "-q")
    assert rc == 0 and any("sunk" in ln and "mm inside" in ln and ln.startswith("warning:") for ln in lines), lines
    out = tmp_path / "seq"
    assert cli_run("generate", p, "-o", out, "-q")[0] == 0
    pen = json.loads((out / "meta.json").read_text())["penetration"]
    assert pen["initial_m"] > 0.02 and "sunk" in pen["initial_parts"] and pen["max_m"] >= pen["initial_m"]
    capsys.readouterr()
    assert cli.main(["info", str(out)]) == 0
    assert "penetration at start" in capsys.readouterr().out
    clean = tmp_path / "clean"
    assert cli_run("generate", write_scenario(tmp_path / "c.yaml", TINY | {"duration_s": 0.1}), "-o", clean, "-q")[0] == 0
    assert json.loads((clean / "meta.json").read_text())["penetration"]["initial_m"] < 0.001


@pytest.fixture(scope="module")
def hand_seq(tmp_path_factory):
    from sim.simulate import generate

    scn = scenario.load(REPO / "scenarios/tracking/white_rigid.yaml",
                        overrides=["rig.size_px=[128,96]", "rig.focal_px=140", "duration_s=0.2"])
    return generate(scn, tmp_path_factory.mktemp("h") / "seq", log=lambda s: None)


def test_a_truncated_groundtruth_file(hand_seq, tmp_path):
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(hand_seq, bad)
    gt = bad / "groundtruth.npz"
    gt.write_bytes(gt.read_bytes()[: gt.stat().st_size // 2])
    for args in (["info", bad], ["preview", bad, "-o", tmp_path / "p.png"], ["track", "ukf-rigid-hand", bad, "-o",
                                                                             tmp_path / "r.json"]):
        one_error(*cli_run(*args), "groundtruth.npz")
    rc, lines = cli_run("info", tmp_path / "nothing")
    one_error(rc, lines, "nothing: not found")


def test_track_without_init_and_bad_tolerances(hand_seq, tmp_path):
    one_error(*cli_run("track", "ukf-rigid-hand", hand_seq, "-o", tmp_path / "r.json", "--init", "none"),
              "--train")
    assert not (tmp_path / "r.json").exists()
    assert cli_run("track", "ukf-rigid-hand", hand_seq, "-o", tmp_path / "r.json")[0] == 0
    res = tmp_path / "r.json"
    assert cli_run("score", res, "-o", tmp_path / "s")[0] == 0
    base = tmp_path / "s" / "scores.json"
    # a plain number is a tolerance in the default direction; a misspelt metric is an error
    assert cli_run("score", res, "-o", tmp_path / "s2", "--baseline", base, "--tolerances",
                   '{"palm_error_mean_mm": 3.0}')[0] == 0
    one_error(*cli_run("score", res, "-o", tmp_path / "s3", "--baseline", base, "--tolerances", '{"palm_eror_mm": 3}'),
              "palm_eror_mm")
    one_error(*cli_run("score", res, "-o", tmp_path / "s4", "--baseline", base, "--tolerances", '{"lost_frames": "x"}'),
              "lost_frames")
    one_error(*cli_run("score", res, "-o", tmp_path / "s5", "--baseline", base, "--tolerances", "{nope"), "--tolerances")
    # an -o that cannot be the results file is refused before the run, not after it
    one_error(*cli_run("track", "ukf-rigid-hand", hand_seq, "-o", tmp_path), "is a directory")
    (tmp_path / "plain").write_text("")
    one_error(*cli_run("track", "ukf-rigid-hand", hand_seq, "-o", tmp_path / "plain" / "r.json"), "is a file, not a folder")


def test_a_run_killed_before_its_scenario_file_resumes(tmp_path):
    p = write_scenario(tmp_path / "s.yaml", ONE_FRAME)
    partial = tmp_path / ".out.partial"
    (partial / "left" / "rgb").mkdir(parents=True)  # what a kill right after the first mkdirs leaves
    assert cli_run("generate", p, "-o", tmp_path / "out", "-q")[0] == 0
    assert (tmp_path / "out" / "manifest.json").is_file() and not partial.exists()


def test_regressions_exit_1_and_errors_exit_2(hand_seq, tmp_path):
    assert cli_run("track", "ukf-rigid-hand", hand_seq, "-o", tmp_path / "r.json")[0] == 0
    assert cli_run("score", tmp_path / "r.json", "-o", tmp_path / "s")[0] == 0
    s = json.loads((tmp_path / "s" / "scores.json").read_text())["summary"]
    better = dict(s, palm_error_mean_mm=s["palm_error_mean_mm"] - 10)
    (tmp_path / "better.json").write_text(json.dumps({"summary": better}))
    rc, lines = cli_run("score", tmp_path / "r.json", "-o", tmp_path / "s2", "--baseline", tmp_path / "better.json")
    assert rc == cli.EXIT_REGRESSION == 1 and any(ln.startswith("grasp-testbed: regression:") for ln in lines)
    assert cli_run("score", tmp_path / "missing.json")[0] == cli.EXIT_ERROR == 2
    assert np.isfinite(s["palm_error_mean_mm"])


def test_more_bad_arguments_get_one_line(hand_seq, tmp_path):
    p = _set_file(tmp_path)
    one_error(*cli_run("validate", p, "--trials", str(10**12)), "--trials")
    err = io.StringIO()
    with pytest.raises(SystemExit) as e, contextlib.redirect_stderr(err):  # refused before anything runs
        cli.main(["generate-set", str(p), "-o", str(tmp_path / "o"), "-j", "0"])
    assert e.value.code == 2 and err.getvalue().count("\n") == 1 and err.getvalue().startswith("grasp-testbed: error:")
    assert not (tmp_path / "o").exists()
    one_error(*cli_run("preview", hand_seq, "-o", tmp_path / "no" / "such" / "dir.png"), "cannot write")
    one_error(*cli_run("preview", hand_seq, "-o", tmp_path / "x.jpg"), "PNG")
    one_error(*cli_run("preview", hand_seq, "--frame", "99999"), "out of range")
    one_error(*cli_run("validate", write_scenario(tmp_path / "s.yaml", TINY), "--trials", "2"), "set files")
    # a resolved scenario that holds a string looking like a number reads back as it was
    from models.specfile import dump_yaml

    doc = TINY | {"name": "1e3", "description": "2e5"}
    (tmp_path / "n.yaml").write_text(dump_yaml(doc))  # (PyYAML's own dumper would leave 1e3 unquoted)
    scn = scenario.load(tmp_path / "n.yaml")
    again = tmp_path / "again.yaml"
    again.write_text(scn.to_yaml())
    assert scenario.load(again).resolved == scn.resolved


def test_malformed_results_and_baselines(hand_seq, tmp_path):
    assert cli_run("track", "ukf-rigid-hand", hand_seq, "-o", tmp_path / "r.json")[0] == 0
    doc = json.loads((tmp_path / "r.json").read_text())
    for n, frames in enumerate([5, [1], [{"frame": 99999, "step_s": 0.1, "lost": "x"}],
                                [{"frame": -1, "step_s": 0.1, "lost": "x"}],
                                [{"frame": 1, "step_s": 0.1, "world_from_hand": "x", "joints_rad": [0] * 20}]]):
        bad = tmp_path / f"bad{n}.json"
        bad.write_text(json.dumps(doc | {"frames": frames}))
        one_error(*cli_run("score", bad, "-o", tmp_path / f"s{n}"), str(bad), "frames")
    assert cli_run("score", tmp_path / "r.json", "-o", tmp_path / "s")[0] == 0
    s = json.loads((tmp_path / "s" / "scores.json").read_text())["summary"]
    weird = tmp_path / "weird.json"
    weird.write_text(json.dumps({"summary": s | {"palm_error_mean_mm": "low"}}))
    one_error(*cli_run("score", tmp_path / "r.json", "-o", tmp_path / "s9", "--baseline", weird), "palm_error_mean_mm")
    from sim.harness.metrics import compare

    assert compare(s | {"palm_error_mean_mm": float("nan")}, s)  # a metric that became NaN is worse


def test_a_diverging_tracker_is_one_line(hand_seq, tmp_path):
    from trackers.registry import TRACKERS, register

    @register("diverging-for-test")
    class Diverging:
        kind, needs = "hand", "hand"

        def reset(self, rig, init):
            pass

        def step(self, frame):
            raise FloatingPointError("covariance is not finite")  # what trackers.filters' FilterError is

    try:
        one_error(*cli_run("track", "diverging-for-test", hand_seq, "-o", tmp_path / "r.json"), "frame 1",
                  "covariance is not finite")
    finally:
        TRACKERS.pop("diverging-for-test")
    assert not (tmp_path / "r.json").exists()


def test_a_damaged_check_grasps_csv(tmp_path):
    (tmp_path / "base.yaml").write_text((REPO / "scenarios/grasp/cylinder_cylindrical.yaml").read_text())
    p = tmp_path / "set.yaml"
    p.write_text(yaml.safe_dump({"schema_version": 1, "kind": "set", "name": "g", "base": "base.yaml"}))
    csv = tmp_path / "c.csv"
    csv.write_text("name,case,success,penetration_m\ng,g,True\n")
    one_error(*cli_run("check-grasps", p, "-o", csv), "c.csv", "line 2")
    # a folder where the CSV should be: the path first and what is wrong, not Python's errno text
    one_error(*cli_run("check-grasps", p, "-o", tmp_path), f"{tmp_path}: is a directory (a file is expected there")
