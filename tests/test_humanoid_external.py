"""An external MuJoCo humanoid as the subject: dm_control's humanoid_CMU.xml with the
keypoint-mapping file models/humanoid/external/humanoid_CMU.yaml (sim/humanoid/external.py).

dm-control is an optional test dependency (the dev extra installs it); without it these
tests are skipped."""

import importlib.util

import mujoco
import numpy as np
import pytest
import yaml
from conftest import REPO
from test_humanoid_scene import judge_cylinder_outlines

from sim import scenario
from sim.dataset import Sequence
from sim.humanoid.external import RETARGET_PAIRS, ExternalModelError, geom_bottom_z, load_mapping
from sim.scene import build_scene
from sim.simulate import Simulation, generate

pytestmark = pytest.mark.skipif(importlib.util.find_spec("dm_control") is None,
                                reason="dm-control (optional test dependency) is not installed")
MAPPING = REPO / "models/humanoid/external/humanoid_CMU.yaml"
SCENARIO = REPO / "scenarios/body/external_cmu.yaml"
SMALL = ["rig.size_px=[320,240]", "rig.focal_px=270", "rig.distortion=[0,0,0,0,0]", "noise.pixel_sigma=0"]
MOTIONS = ("subject.motions=[{type: stance, duration_s: 0.3}, {type: wave, arm: right, duration_s: 0.7}, "
           "{type: knee_bend, duration_s: 0.5, depth_deg: 60}, {type: reach, arm: left, yaw_deg: 30, duration_s: 0.5}]")


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_retargeted_playback_keeps_limits_feet_and_segment_directions(tmp_path):
    """The same scenario played by our person 1 and by the CMU model: at every frame the
    CMU model's segment directions between mapped keypoints are our model's within 3
    degrees (the solver's pull towards the rest angles leaves ~0.6 degree), every hinge is
    inside its range, the lowest foot point is on the floor (1e-9 m: set by construction
    after one mj_kinematics) and the pelvis is over the subject position."""
    over = [*SMALL, "duration_s=2.0", MOTIONS]
    ours = Sequence(generate(scenario.load(REPO / "scenarios/body/wave.yaml", overrides=[
        *over, "subject.appear_s=0", "scene.background.furniture=false"]), tmp_path / "ours", log=lambda s: None))
    cmu_scn = scenario.load(SCENARIO, overrides=over)
    cmu = Sequence(generate(cmu_scn, tmp_path / "cmu", log=lambda s: None))
    go, gc = ours.groundtruth, cmu.groundtruth
    no, nc = list(go["keypoint_names"]), list(gc["keypoint_names"])
    worst = 0.0
    for a, b in RETARGET_PAIRS:
        do = _unit(go["keypoints_world_m"][:, no.index(f"person/{b}")] - go["keypoints_world_m"][:, no.index(f"person/{a}")])
        dc = _unit(gc["keypoints_world_m"][:, nc.index(f"person/{b}")] - gc["keypoints_world_m"][:, nc.index(f"person/{a}")])
        worst = max(worst, np.degrees(np.arccos(np.clip((do * dc).sum(-1), -1, 1))).max())
    assert worst < 3.0
    # joint limits over every frame
    scene = build_scene(cmu_scn)
    m = scene.model
    jid = [m.joint("person/" + n).id for n in gc["humanoid_joint_names"]]
    lo, hi = m.jnt_range[jid].T
    q = gc["humanoid_joints_rad"]
    assert q.shape == (len(cmu), len(jid)) and len(jid) == 56
    assert (q >= lo - 1e-9).all() and (q <= hi + 1e-9).all()
    # the wave raises the right hand above the head, as in our model
    head, hand = nc.index("person/head"), nc.index("person/hand_center_right")
    assert (gc["keypoints_world_m"][:, hand, 2] > gc["keypoints_world_m"][:, head, 2]).any()
    ours.close()
    cmu.close()
    # feet and pelvis, at every physics step
    sim = Simulation(scene)
    h, d = scene.humanoid, sim.data
    for _ in range(120):
        sim.step()
        mujoco.mj_kinematics(m, d)
        assert min(geom_bottom_z(m, d, int(g)) for g in h.foot_geoms) == pytest.approx(0.0, abs=1e-9)
        assert d.site_xpos[h.pelvis_site][:2] == pytest.approx([0.0, 0.0], abs=1e-9)


def test_external_subject_truth_agrees_with_the_rendered_segmentation(tmp_path):
    """Rendered truth of the CMU subject, both cameras: the face keypoint lands on the head's
    pixels (within the 3x3 around it) whenever it is unoccluded; the skin identities are the
    mapped parts (head and the hands) with their centres inside their boxes; the upper-arm
    and thigh cylinders (each its part's only capsule) lie within 1 px of their rendered
    silhouettes; the mass-spring points are named as for our humanoid."""
    scn = scenario.load(SCENARIO, overrides=[*SMALL, "duration_s=1.0", MOTIONS])
    seq = Sequence(generate(scn, tmp_path / "cmu", log=lambda s: None))
    gt = seq.groundtruth
    names, parts = list(gt["keypoint_names"]), list(gt["part_names"])
    assert all(n in names for n in gt["mass_spring_points"]) and len(gt["mass_spring_points"]) == 16
    face, head = names.index("person/face_center"), parts.index("person/head")
    seen = 0
    for i in range(0, len(seq), 3):
        for c, cam in enumerate(seq.camera_names):
            if gt["keypoints_unoccluded"][i, c, face]:
                u, v = np.round(gt["keypoints_uv_px"][i, c, face]).astype(int)
                assert head in seq.frame(i, "parts").images[cam][v - 1:v + 2, u - 1:u + 2], (i, c)
                seen += 1
    assert seen >= 15
    assert [parts[q] for q in gt["skin_part_ids"]] == ["person/head", "person/hand_left", "person/hand_right"]
    ctr, box = gt["skin_center_px"], gt["part_bbox_px"][:, :, gt["skin_part_ids"]]
    ok = np.isfinite(ctr[..., 0])
    assert ok[:, :, 0].all()
    assert ((ctr[..., 0] >= box[..., 0]) & (ctr[..., 0] <= box[..., 2]) & (ctr[..., 1] >= box[..., 1])
            & (ctr[..., 1] <= box[..., 3]))[ok].all()
    cyl = {f"{seg}_{s}": f"person/{seg}_{s}" for seg in ("upper_arm", "thigh") for s in ("left", "right")}
    judged, total = judge_cylinder_outlines(seq, 0, cyl)
    assert judged >= 0.7 * total
    seq.close()


def _write_mapping(tmp_path, edit):
    raw = yaml.safe_load(MAPPING.read_text())
    raw["model"] = {"package": "dm_control", "file": "suite/humanoid_CMU.xml"}
    edit(raw)
    p = tmp_path / "map.yaml"
    p.write_text(yaml.safe_dump(raw, sort_keys=False))
    return p


@pytest.mark.parametrize("edit,field,words", [
    (lambda r: r["keypoints"].pop("elbow_left"), "keypoints.elbow_left", "required keypoint is missing"),
    (lambda r: r["keypoints"].update(head=["skull", [0, 0, 0]]), "keypoints.head", "no body 'skull'"),
    (lambda r: r["cylinders"].update(head={"geom": "leye"}), "cylinders.head.geom", "not a capsule or cylinder"),
    (lambda r: r["parts"]["head"].append("thorax"), "parts.head", "already in part 'upper_torso'"),
    (lambda r: r.update(root="thorax"), "root", "has no free joint"),
    (lambda r: r.update(skin=["face"]), "skin", "no part 'face'"),
    (lambda r: r.update(model={"package": "no_such_package_xyz", "file": "a.xml"}), "model.package", "not installed"),
])
def test_a_bad_mapping_file_is_a_one_line_error_naming_file_and_field(tmp_path, edit, field, words):
    p = _write_mapping(tmp_path, edit)
    with pytest.raises(ExternalModelError) as e:
        load_mapping(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}: {field}") and words in msg and "\n" not in msg


def test_the_scenario_reports_mapping_errors_under_subject_model(tmp_path):
    p = _write_mapping(tmp_path, lambda r: r["keypoints"].pop("knee_right"))
    with pytest.raises(scenario.ScenarioError, match=r"subject\.model: .*map\.yaml: keypoints\.knee_right"):
        scenario.load(SCENARIO, overrides=[f"subject.model={p}"])
    with pytest.raises(scenario.ScenarioError, match=r"subject\.model: keypoint-mapping file not found"):
        scenario.load(SCENARIO, overrides=["subject.model=missing.yaml"])
    with pytest.raises(scenario.ScenarioError, match=r"subject\.top_rgb: clothing colours apply to our persons"):
        scenario.load(SCENARIO, overrides=["subject.top_rgb=[1,0,0]"])
