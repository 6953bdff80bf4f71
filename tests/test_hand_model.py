"""The hand specification, its MJCF, participants and forward kinematics."""

import math

import mujoco
import numpy as np
import pytest
import yaml

from sim.hand import mjcf
from sim.hand.spec import PARTICIPANTS, participant_spec
from models.hand.kinematics import BODY_NAMES, POINT_NAMES, cone_between, forward_kinematics
from models.hand.spec import JOINT_NAMES, HandSpecError, load_spec


@pytest.fixture(scope="module")
def nominal():
    return load_spec()


def test_generated_mjcf_is_up_to_date(nominal):
    assert mjcf.HAND_XML.read_text() == mjcf.hand_xml(nominal), "run: python -m sim.hand.mjcf"


def test_dof_and_shape_counts(nominal):
    m = mujoco.MjModel.from_xml_path(str(mjcf.HAND_XML))
    hinges = [m.joint(i).name for i in range(m.njnt) if m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    assert sorted(hinges) == sorted(JOINT_NAMES) and len(hinges) == 20
    assert m.nq == 7 + 20 and m.nu == 20  # 6-DOF palm (free joint) + 20 angles = 26 DOF
    assert m.ngeom == nominal.quadric_count == 38
    # actuators' control ranges are the joint limits
    for i in range(m.nu):
        j = m.actuator_trnid[i, 0]
        assert np.allclose(m.actuator_ctrlrange[i], m.jnt_range[j])


def random_pose(spec, rng):
    lim = spec.limits_rad
    q = rng.uniform(lim[:, 0], lim[:, 1])
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    return q, rng.uniform(-1, 1, 3), quat


@pytest.mark.parametrize("participant", [1, 3])
def test_forward_kinematics_matches_mujoco(nominal, participant):
    spec = participant_spec(participant, nominal)
    m = mujoco.MjModel.from_xml_string(mjcf.hand_xml(spec))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(participant)
    adr = [m.jnt_qposadr[m.joint(n).id] for n in JOINT_NAMES]
    for _ in range(100):
        q, pos, quat = random_pose(spec, rng)
        d.qpos[:3], d.qpos[3:7] = pos, quat
        d.qpos[adr] = q
        mujoco.mj_kinematics(m, d)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, quat)
        W = np.eye(4)
        W[:3, :3], W[:3, 3] = R.reshape(3, 3), pos
        fk = forward_kinematics(spec, q, W)
        for i, b in enumerate(BODY_NAMES):
            bid = m.body(b).id
            assert np.abs(fk["bodies"][i][:3, 3] - d.xpos[bid]).max() < 1e-9
            assert np.abs(fk["bodies"][i][:3, :3] - d.xmat[bid].reshape(3, 3)).max() < 1e-9
        pts = np.array([d.site_xpos[m.site(p).id] for p in POINT_NAMES])
        assert np.abs(fk["points"] - pts).max() < 1e-9


def test_vectorised_kinematics_equals_single(nominal):
    rng = np.random.default_rng(5)
    qs = np.array([random_pose(nominal, rng)[0] for _ in range(7)])
    many = forward_kinematics(nominal, qs)
    for k, q in enumerate(qs):
        one = forward_kinematics(nominal, q)
        assert np.allclose(many["points"][k], one["points"], atol=1e-15)


def test_open_hand_is_anatomical(nominal):
    fk = forward_kinematics(nominal, np.zeros(20))
    tips = {n.split("_")[0]: p for n, p in zip(POINT_NAMES, fk["points"]) if n.endswith("_tip")}
    # the middle fingertip is farthest from the wrist, and the far side of its tip sphere lies one
    # hand length from the wrist crease (the definition of hand length, [G89]); 2 mm: the middle
    # MCP sits 1 mm beyond the palm's length, the spec's lengths are rounded to 0.1 mm
    assert max(tips, key=lambda k: tips[k][0]) == "middle"
    end = tips["middle"][0] + nominal.digit("middle").radii_m[3]
    assert abs(end - nominal.hand_length_m) < 0.002, end
    # fingers ordered from the thumb side (+y) to the little finger (-y)
    ys = [tips[d][1] for d in ("index", "middle", "ring", "little")]
    assert ys == sorted(ys, reverse=True)


def test_cone_is_tangent_to_both_spheres():
    r_a, r_b, L = 0.011, 0.008, 0.04
    x0, x1, ra, rb = cone_between(r_a, r_b, L)
    # the tangent circles lie on their spheres
    assert math.isclose(x0 ** 2 + ra ** 2, r_a ** 2, rel_tol=1e-12)
    assert math.isclose((x1 - L) ** 2 + rb ** 2, r_b ** 2, rel_tol=1e-12)
    # and the cone's generator is perpendicular to the sphere radius there (tangency)
    gen = np.array([x1 - x0, rb - ra])
    assert abs(gen @ np.array([x0, ra])) < 1e-15 and abs(gen @ np.array([x1 - L, rb])) < 1e-15


def test_tessellation_bound(nominal):
    tol = mjcf.OUTLINE_TOL_M
    assert math.isclose(tol * mjcf.F_GRASP_LAB_PX / mjcf.Z_MIN_M, 0.1)
    for d in nominal.digits:
        for s in range(3):
            v, f, n, err = mjcf.cone_mesh(d.radii_m[s], d.radii_m[s + 1], d.lengths_m[s])
            assert err <= tol
            # measure: vertices and edge midpoints of the end polygon against the true circle
            x0, x1, ra, rb = cone_between(d.radii_m[s], d.radii_m[s + 1], d.lengths_m[s])
            ring = v[:n]
            rad_v = np.hypot(ring[:, 1], ring[:, 2])
            mids = (ring + np.roll(ring, -1, axis=0)) / 2
            rad_m = np.hypot(mids[:, 1], mids[:, 2])
            assert np.abs(rad_v - ra).max() <= tol * 1.0001 and np.abs(rad_m - ra).max() <= tol * 1.0001
    _, err = mjcf.ellipse_polygon(nominal.palm.half_width_m, nominal.palm.half_thickness_m)
    assert err <= tol


def test_participants_differ_and_keep_limits(nominal):
    assert sorted(PARTICIPANTS) == [1, 2, 3, 4, 5]
    lengths = {p: participant_spec(p, nominal).hand_length_m for p in PARTICIPANTS}
    assert lengths[1] == nominal.hand_length_m
    assert 0.165 <= min(lengths.values()) < max(lengths.values()) <= 0.205  # adult 5th-95th percentile range
    tones = {participant_spec(p, nominal).skin_rgb for p in PARTICIPANTS}
    assert len(tones) == 5
    for p in PARTICIPANTS:
        assert np.array_equal(participant_spec(p, nominal).limits_rad, nominal.limits_rad)
    with pytest.raises(HandSpecError, match="participant 9"):
        participant_spec(9, nominal)


def test_malformed_specs_name_file_and_field(tmp_path):
    base = yaml.safe_load(mjcf.SPEC_PATH.read_text())

    def broken(edit):
        doc = yaml.safe_load(yaml.safe_dump(base))
        edit(doc)
        p = tmp_path / "spec.yaml"
        p.write_text(yaml.safe_dump(doc))
        return p

    cases = [
        (lambda d: d["digits"]["index"]["limits_deg"].update(flexion1=[90, 10]), "digits.index.limits_deg.flexion1"),
        (lambda d: d["digits"]["ring"]["limits_deg"].update(flexion2=[-500, 10]), "digits.ring.limits_deg.flexion2"),
        (lambda d: d["digits"].pop("thumb"), "digits"),
        (lambda d: d["palm"].update(length_m="long"), "palm.length_m"),
        (lambda d: d["digits"]["middle"].update(radii_m=[0.01, 0.01]), "digits.middle.radii_m"),
        (lambda d: d["digits"]["little"].pop("lengths_m"), "digits.little.lengths_m"),
    ]
    for edit, field in cases:
        p = broken(edit)
        with pytest.raises(HandSpecError) as e:
            load_spec(p)
        assert str(e.value).startswith(f"{p}: ") and field in str(e.value), str(e.value)
    with pytest.raises(HandSpecError, match="not found"):
        load_spec(tmp_path / "none.yaml")
