"""Scenario validation, resolution of random values, overrides and error messages."""

import subprocess
import sys

import pytest
import yaml

from conftest import REPO, write_scenario
from sim import scenario
from sim.scenario import ScenarioError

BAD = [
    # (name, how to break the tiny scenario, field the message must name, words it must contain)
    ("unknown key", lambda d: d.update(colour="red"), "colour", "unknown key"),
    ("unknown nested key", lambda d: d["rig"].update(baseline=0.1), "rig.baseline", "unknown key"),
    ("wrong type", lambda d: d.update(duration_s="long"), "duration_s", "expected a number"),
    ("negative fps", lambda d: d.update(camera_fps=-30), "camera_fps", "out of range"),
    ("impossible resolution", lambda d: d["rig"].update(size_px=[0, 480]), "rig.size_px[0]", "out of range"),
    ("fractional resolution", lambda d: d["rig"].update(size_px=[640.5, 480]), "rig.size_px", "whole pixels"),
    ("huge resolution", lambda d: d["rig"].update(size_px=[100000, 480]), "rig.size_px[0]", "out of range"),
    ("unknown object", lambda d: d["objects"][0].update(type="teapot"), "objects[0].type", "not one of"),
    ("missing object file", lambda d: d["objects"].append({"type": "mjcf", "file": "nope.xml", "position_m": [0, 0, 1]}),
     "objects[2].file", "file not found"),
    ("missing required", lambda d: d.pop("duration_s"), "duration_s", "required"),
    ("bad random spec", lambda d: d["objects"][1].update(position_m={"gauss": [0, 1]}), "objects[1].position_m", "uniform"),
    ("inverted uniform", lambda d: d["objects"][0].update(position_m={"uniform": [[0, 0, 1], [0, 0, 0]]}),
     "objects[0].position_m.uniform", "below"),
    ("step does not divide the frame period", lambda d: d.update(physics_dt_s=0.007), "physics_dt_s", "whole number"),
    ("bad fraction", lambda d: d.update(physics_dt_s="1/zero"), "physics_dt_s", "fraction"),
    ("camera looks at itself", lambda d: d["rig"].update(look_at_m=d["rig"]["position_m"]), "rig.look_at_m", "own position"),
    ("camera looks straight down", lambda d: d["rig"].update(look_at_m=[-0.95, 0.0, 0.0]), "rig.look_at_m", "straight"),
    ("duplicate names", lambda d: [o.update(name="thing") for o in d["objects"]], "objects[1].name", "already used"),
    ("unknown preset", lambda d: d["rig"].update(preset="kinect"), "rig.preset", "not one of"),
    ("schema version", lambda d: d.update(schema_version=2), "schema_version", "schema version 1"),
    ("negative seed", lambda d: d.update(seed=-1), "seed", "out of range"),
    ("list expected", lambda d: d.update(objects={"type": "cup"}), "objects", "expected a list"),
    ("bool expected", lambda d: d["outputs"].update(rgb="yes") if "outputs" in d else d.update(outputs={"rgb": "yes"}),
     "outputs.rgb", "true or false"),
    ("unsupported subject", lambda d: d.update(subject={"type": "robot"}), "subject.type", "not one of"),
    ("unknown person", lambda d: d.update(subject={"type": "humanoid", "person": 7}), "subject.person", "out of range"),
    ("motions without a humanoid", lambda d: d.update(subject={"type": "hand", "motions": [{"type": "wave"}]}),
     "subject.motions", "need a subject of type humanoid"),
    ("unknown motion", lambda d: d.update(subject={"type": "humanoid", "motions": [{"type": "moonwalk"}]}),
     "subject.motions[0].type", "not one of"),
    ("motion parameter out of range", lambda d: d.update(subject={"type": "humanoid", "motions": [{"type": "wave", "speed": 50}]}),
     "subject.motions[0].speed", "out of range"),
    ("unknown participant", lambda d: d.update(subject={"type": "hand", "participant": 6}), "subject.participant", "out of range"),
    ("unknown hand joint", lambda d: d.update(subject={"type": "hand", "joints_deg": {"index_twist": 3}}),
     "subject.joints_deg.index_twist", "no such hand joint"),
    ("joint beyond its limit", lambda d: d.update(subject={"type": "hand", "joints_deg": {"index_flexion1": 150}}),
     "subject.joints_deg.index_flexion1", "outside the joint's range"),
    ("impossible grasp for the object", lambda d: d.update(subject={"type": "hand", "grasp": {"type": "pinch", "object": "cup1"}}),
     "subject.grasp.type", "does not apply to a cup"),
    ("grasp of a missing object", lambda d: d.update(subject={"type": "hand", "grasp": {"type": "pinch", "object": "teapot"}}),
     "subject.grasp.object", "no object named"),
    ("grasp without a hand", lambda d: d.update(subject={"grasp": {"type": "cylindrical"}}), "subject.grasp.type", "needs a subject"),
    ("joints without a hand", lambda d: d.update(subject={"joints_deg": {"index_flexion1": 10}}), "subject.joints_deg", "need a subject"),
]


@pytest.mark.parametrize("name,breaker,field,words", BAD, ids=[b[0] for b in BAD])
def test_malformed_scenarios_name_file_and_field(tmp_path, tiny, name, breaker, field, words):
    breaker(tiny)
    path = write_scenario(tmp_path / "bad.yaml", tiny)
    with pytest.raises(ScenarioError) as e:
        scenario.load(path)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith(str(path) + ": ")
    assert e.value.field == field, msg
    assert words in msg, msg


def test_bad_yaml_missing_file_and_not_a_mapping(tmp_path):
    p = write_scenario(tmp_path / "broken.yaml", "name: [unclosed\nseed: 1\n")
    with pytest.raises(ScenarioError, match=r"broken.yaml: line \d+, column \d+: not valid YAML"):
        scenario.load(p)
    with pytest.raises(ScenarioError, match="nothere.yaml: scenario file not found"):
        scenario.load(tmp_path / "nothere.yaml")
    p = write_scenario(tmp_path / "list.yaml", "- 1\n- 2\n")
    with pytest.raises(ScenarioError, match="list.yaml: a scenario is a YAML mapping"):
        scenario.load(p)


def test_resolution_is_deterministic_and_seed_zero_is_a_seed(tmp_path, tiny):
    p = write_scenario(tmp_path / "s.yaml", tiny)
    a, b = scenario.load(p), scenario.load(p)
    assert a.resolved == b.resolved
    pos0 = a["objects"][0]["position_m"]
    assert all(isinstance(v, float) for v in pos0)
    assert all(lo <= v <= hi for v, lo, hi in zip(pos0, [-0.1, -0.1, 0.76], [0.0, 0.0, 0.80]))
    c = scenario.load(p, seed=1)
    assert c.seed == 1 and c["objects"][0]["position_m"] != pos0
    # seed 0 is honoured: explicitly 0 gives the same draws as the document's seed 0, run after run
    assert scenario.load(p, seed=0).resolved == a.resolved
    # the resolved scenario resolves to itself (no random values left)
    again = scenario.resolve(yaml.safe_load(a.to_yaml()), "resolved", tmp_path)
    assert again.resolved == a.resolved


def test_defaults_come_from_the_preset(tmp_path, tiny):
    tiny["rig"]["preset"] = "robot-head"
    tiny["rig"].pop("focal_px")
    s = scenario.load(write_scenario(tmp_path / "s.yaml", tiny))
    assert s["rig"]["focal_px"] == 540.5 and s["rig"]["baseline_m"] == 0.09
    assert s["rig"]["distortion"][0] < -0.1
    assert s.steps_per_frame == 32 and s.frame_count == 6


def test_overrides(tmp_path, tiny):
    p = write_scenario(tmp_path / "s.yaml", tiny)
    s = scenario.load(p, overrides=["rig.baseline_m=0.12", "objects.1.type=cylinder", "scene.table.enabled=false"])
    assert s["rig"]["baseline_m"] == 0.12
    assert s["objects"][1]["type"] == "cylinder"
    assert s["scene"]["table"]["enabled"] is False
    with pytest.raises(ScenarioError, match="rig.baseline_m: 'wide' is|rig.baseline_m: expected a number"):
        scenario.load(p, overrides=["rig.baseline_m=wide"])
    with pytest.raises(ScenarioError, match="objects.7.type"):
        scenario.load(p, overrides=["objects.7.type=box"])
    with pytest.raises(ScenarioError, match="KEY.PATH=VALUE"):
        scenario.load(p, overrides=["rig.baseline_m"])


def run_cli(*args, cwd=REPO):
    return subprocess.run([sys.executable, "-m", "sim.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def test_cli_prints_one_line_and_exits_nonzero(tmp_path, tiny):
    tiny["camera_fps"] = -5
    p = write_scenario(tmp_path / "bad.yaml", tiny)
    r = run_cli("generate", p, "-o", tmp_path / "out")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert lines[0] == f"grasp-testbed: error: {p}: camera_fps: -5.0 is out of range (must be >= 0.1)"
    assert not (tmp_path / "out").exists()
    r = run_cli("generate", tmp_path / "missing.yaml", "-o", tmp_path / "out")
    assert r.returncode == 2 and "missing.yaml: scenario file not found" in r.stderr
    r = run_cli("generate", p, "-o", tmp_path / "out", "--set", "camera_fps=30", "--set", "seed=x")
    assert r.returncode == 2 and "seed: expected a number" in r.stderr


def test_cli_lists_scenarios():
    r = run_cli("scenarios")
    assert r.returncode == 0
    assert "demo/drop_objects.yaml" in r.stdout and "dropped onto the table" in r.stdout


def test_every_shipped_scenario_is_valid():
    from sim.studyset import expand

    files = sorted((REPO / "scenarios").rglob("*.yaml"))
    assert files
    for f in files:
        if yaml.safe_load(f.read_text()).get("kind") == "set":
            _, jobs = expand(f, trials=1)
            for job in jobs:
                scenario.load(job["base"], overrides=job["overrides"])
        else:
            scenario.load(f)


def test_broken_object_model_names_the_field(tmp_path, tiny):
    (tmp_path / "broken.xml").write_text("<mujoco><worldbody><body><geom type='sphere' size='-1'/>")
    tiny["objects"] = [{"type": "mjcf", "file": "broken.xml", "position_m": [0, 0, 1]}]
    p = write_scenario(tmp_path / "s.yaml", tiny)
    r = run_cli("generate", p, "-o", tmp_path / "out")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert f"{p}: objects[0].file: cannot load MJCF" in r.stderr


def test_each_field_draws_from_its_own_stream(tmp_path, tiny):
    p = write_scenario(tmp_path / "s.yaml", tiny)
    a = scenario.load(p)
    b = scenario.load(p, overrides=["rig.baseline_m={uniform: [0.1, 0.3]}"])
    assert 0.1 <= b["rig"]["baseline_m"] <= 0.3
    # making the baseline random leaves the object's draw where it was
    assert a["objects"][0]["position_m"] == b["objects"][0]["position_m"]


def test_override_into_an_empty_section(tmp_path, tiny):
    tiny["noise"] = None
    p = write_scenario(tmp_path / "s.yaml", tiny)
    assert scenario.load(p, overrides=["noise.pixel_sigma=20"])["noise"]["pixel_sigma"] == 20.0


@pytest.mark.parametrize("name,words", [("none", "reserved"), ("clutter", "reserved"), ("cupA\n", "not a valid name")])
def test_object_names_cannot_shadow_scene_parts(tmp_path, tiny, name, words):
    tiny["objects"][0]["name"] = name
    with pytest.raises(ScenarioError, match=words) as e:
        scenario.load(write_scenario(tmp_path / "s.yaml", tiny))
    assert e.value.field == "objects[0].name"


def test_lens_that_folds_inside_the_image_is_refused(tmp_path, tiny):
    from sim.scene import build_scene

    tiny["rig"].update(preset="robot-head", size_px=[640, 480], focal_px=250.0)
    scn = scenario.load(write_scenario(tmp_path / "s.yaml", tiny))
    with pytest.raises(ScenarioError, match="folds back") as e:
        build_scene(scn)
    assert e.value.field == "rig.distortion"


def test_resolved_object_file_is_absolute_and_reruns(tmp_path, tiny):
    sub = tmp_path / "models"
    sub.mkdir()
    (sub / "ball.xml").write_text("<mujoco><worldbody><body name='ball'><freejoint/>"
                                  "<geom type='sphere' size='0.03'/></body></worldbody></mujoco>")
    tiny["objects"] = [{"type": "mjcf", "file": "models/ball.xml", "position_m": [0, 0, 1]}]
    s = scenario.load(write_scenario(tmp_path / "s.yaml", tiny))
    assert s["objects"][0]["file"] == str((sub / "ball.xml").resolve())
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    again = scenario.load(write_scenario(elsewhere / "resolved.yaml", s.to_yaml()))
    assert again.resolved == s.resolved
