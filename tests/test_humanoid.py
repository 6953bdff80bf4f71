"""The humanoid of the body scenes: specification, joint conventions, motions, playback."""

import math

import mujoco
import numpy as np
import pytest
from conftest import REPO

from models.humanoid.spec import CYLINDERS, JOINT_NAMES, MASS_SPRING_POINTS, HumanoidSpecError, load_spec, person_body
from sim.humanoid.mjcf import capsule_segments, humanoid_xml
from sim.humanoid.motions import LIBRARY, PARAMS, MotionSequence, Segment


def _model(person=1):
    m = mujoco.MjModel.from_xml_string(humanoid_xml(person_body(person)))
    return m, mujoco.MjData(m), np.array([m.jnt_qposadr[m.joint(n).id] for n in JOINT_NAMES])


def _pose(m, d, adr, angles_deg: dict):
    d.qpos[:] = m.qpos0
    d.qpos[adr] = np.radians([angles_deg.get(n, 0.0) for n in JOINT_NAMES])
    mujoco.mj_kinematics(m, d)
    return lambda site: d.site_xpos[m.site(site).id].copy()


def test_spec_counts_and_persons():
    spec = load_spec()
    assert len(JOINT_NAMES) == 30 and len(MASS_SPRING_POINTS) == 16 and len(CYLINDERS) == 11
    heights = [person_body(p).height_m for p in range(1, 6)]
    assert len(set(heights)) == 5 and min(heights) >= 1.5 and max(heights) <= 1.95
    with pytest.raises(HumanoidSpecError, match="person 6 does not exist"):
        person_body(6, spec)


@pytest.mark.parametrize("edit,field", [
    ("heights_h:\n  head_top: 1.000", "heights_h.neck"),
    ("pattern: plain", "persons[0].pattern"),
    ("elbow: {flexion: [0, 145]}", "limits_deg.elbow.flexion"),
])
def test_malformed_spec_names_file_and_field(tmp_path, edit, field):
    text = (REPO / "models/humanoid/humanoid_spec.yaml").read_text()
    bad = {"heights_h:\n  head_top: 1.000": "heights_h:\n  head_top: 1.000\n  nek: 0.8",
           "pattern: plain": "pattern: tartan",
           "elbow: {flexion: [0, 145]}": "elbow: {flexion: [10, 145]}"}[edit]
    if edit.startswith("heights_h"):  # drop the neck line so the field is missing
        text = text.replace("  neck: 0.818", "")
    text = text.replace(edit, bad, 1)
    p = tmp_path / "h.yaml"
    p.write_text(text)
    with pytest.raises(HumanoidSpecError, match=rf"{p}: {field.replace('[', '.').replace(']', '.')}"):
        load_spec(p)


def test_joint_signs_match_their_names():
    """Closed form, person 1: each positive angle moves the point it names the way it says."""
    m, d, adr = _model()
    b = person_body(1)
    at = _pose(m, d, adr, {})
    sh, wr = at("shoulder_left"), at("wrist_left")
    arm = b.lengths_m["upper_arm"] + b.lengths_m["forearm"]
    assert wr == pytest.approx(sh + [0, 0, -arm], abs=1e-9)  # hanging straight down
    at = _pose(m, d, adr, {"left_shoulder_flexion": 90, "right_shoulder_flexion": 90})
    assert at("wrist_left") == pytest.approx(at("shoulder_left") + [arm, 0, 0], abs=1e-9)  # forward
    assert at("wrist_right") == pytest.approx(at("shoulder_right") + [arm, 0, 0], abs=1e-9)
    at = _pose(m, d, adr, {"left_shoulder_abduction": 90, "right_shoulder_abduction": 90})
    assert at("wrist_left") == pytest.approx(at("shoulder_left") + [0, arm, 0], abs=1e-9)  # away from the mid-line
    assert at("wrist_right") == pytest.approx(at("shoulder_right") + [0, -arm, 0], abs=1e-9)
    at = _pose(m, d, adr, {"left_knee_flexion": 90})
    shank = b.heights_m["knee"] - b.heights_m["ankle"]
    assert at("ankle_left") == pytest.approx(at("knee_left") + [-shank, 0, 0], abs=1e-9)  # backwards
    at = _pose(m, d, adr, {"right_hip_flexion": 90})
    thigh = b.heights_m["pelvis"] - b.heights_m["knee"]
    assert at("knee_right") == pytest.approx(at("hip_right") + [thigh, 0, 0], abs=1e-9)
    at = _pose(m, d, adr, {"waist_twist": 90})  # turning left: the left shoulder goes back
    assert at("shoulder_left")[0] == pytest.approx(-b.widths_m["shoulder_half"], abs=1e-9)
    at = _pose(m, d, adr, {"left_shoulder_flexion": 90, "left_shoulder_abduction": -30})
    assert at("wrist_left")[1] < at("shoulder_left")[1] - 0.1  # flexed, 'abduction' swings horizontally


def test_cylinders_are_the_capsules_axes():
    m, d, adr = _model(3)
    _pose(m, d, adr, {})
    seg = capsule_segments(person_body(3))
    for name in CYLINDERS:
        g = m.geom(name).id
        assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE and m.geom_size[g][0] == pytest.approx(seg[name][2])
        a, b = d.site_xpos[m.site(f"cyl_{name}_0").id], d.site_xpos[m.site(f"cyl_{name}_1").id]
        assert np.linalg.norm(b - a) / 2 == pytest.approx(m.geom_size[g][1], abs=1e-9)
        assert (a + b) / 2 == pytest.approx(d.geom_xpos[g], abs=1e-9)


def _adjacent(m, g1, g2):
    b1, b2 = m.geom_bodyid[g1], m.geom_bodyid[g2]
    return b1 == b2 or m.body_parentid[b1] == b2 or m.body_parentid[b2] == b1


@pytest.mark.parametrize("kind", sorted(LIBRARY))
def test_library_motions_respect_limits_and_do_not_self_penetrate(kind):
    """Every library motion with its default parameters (and reach/point/turn at 45 deg),
    sampled at 30 Hz over 3 s for the smallest and the largest person: angles within the
    limits, and no two geoms of non-adjacent bodies closer than -1 mm (MuJoCo's own signed
    distance; 1 mm: capsules meeting at a crossing of the forearms touch by design)."""
    spec = load_spec()
    params = dict(PARAMS, yaw_deg=45.0 if kind in ("reach", "point", "turn") else 0.0)
    for person in (2, 3):
        m, d, adr = _model(person)
        seq = MotionSequence([Segment("stance", 0.5, dict(PARAMS)), Segment(kind, 3.0, params)], spec)
        lim = np.radians([spec.limit(n) for n in JOINT_NAMES])
        pairs = [(a, b) for a in range(m.ngeom) for b in range(a + 1, m.ngeom) if not _adjacent(m, a, b)]
        fromto = np.zeros(6)
        for t in np.arange(0, seq.duration_s, 1 / 30):
            q = seq.angles_rad(t)
            assert (q >= lim[:, 0] - 1e-12).all() and (q <= lim[:, 1] + 1e-12).all()
            d.qpos[:] = m.qpos0
            d.qpos[adr] = q
            mujoco.mj_kinematics(m, d)
            for a, b in pairs:
                dist = mujoco.mj_geomDistance(m, d, a, b, 0.05, fromto)
                assert dist > -1e-3, f"{kind}, person {person}, t={t:.2f}: {m.geom(a).name} and {m.geom(b).name} overlap by {-dist * 1000:.1f} mm"


def test_blends_are_continuous():
    spec = load_spec()
    seq = MotionSequence([Segment("wave", 2.0, dict(PARAMS)), Segment("fold_arms", 2.0, dict(PARAMS))], spec, 0.3)
    t = np.arange(0, 4, 1e-3)
    q = np.array([seq.angles_deg(x) for x in t])
    assert np.abs(np.diff(q, axis=0)).max() < 0.6  # deg per ms: no jump at the boundary at 2 s
    assert seq.yaw_rad(1.0) == 0.0
    turn = MotionSequence([Segment("turn", 2.0, dict(PARAMS, yaw_deg=90.0))], spec)
    assert turn.yaw_rad(2.5) == pytest.approx(math.pi / 2) and turn.yaw_rad(1.0) == pytest.approx(math.pi / 4)
