"""The tracker's quadric hand against MuJoCo's renderer (issue: truncated quadrics, conic
projection and self-occlusion, proven against the renderer).

The renderer draws the simulated hand generated from the same spec (meshes within 37.5 um
of the analytic surfaces); the model is projected analytically at the same pose."""

import json

import mujoco
import numpy as np
import pytest
import yaml
from conftest import REPO
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from sim import cli, scenario
from sim.harness.projection import score_view, summarise
from sim.render import MujocoRenderer
from sim.scene import build_scene
from sim.simulate import generate
from models.camera import Camera
from trackers.geometry.quadric import GeometryError
from models.hand.kinematics import BODY_NAMES
from trackers.hand.model import QuadricHand
from trackers.hand.outline import hand_outline
from models.hand.spec import load_spec

HAND_AT = np.array([0.0, 0.0, 0.85])
REPO_SCEN = REPO / "scenarios/demo/cup_grasp.yaml"
REPO_BODY = REPO / "scenarios/body/wave.yaml"


def _lab(tmp_path, participant, size=(400, 300), focal=500.0):
    doc = {"schema_version": 1, "name": "projection", "duration_s": 0.1, "camera_fps": 30, "physics_dt_s": "1/960",
           "rig": {"preset": "grasp-lab", "size_px": list(size), "focal_px": focal, "distortion": [0, 0, 0, 0, 0],
                   "position_m": [-0.33, 0.0, 1.03], "look_at_m": HAND_AT.tolist()},
           "scene": {"table": {"enabled": False}},
           "subject": {"type": "hand", "participant": participant, "position_m": HAND_AT.tolist(),
                       "hand_appearance": "model"}}  # the exact quadric look the projection is checked against
    p = tmp_path / f"lab{participant}.yaml"
    p.write_text(yaml.safe_dump(doc))
    return build_scene(scenario.load(p))


def _random_views(scene, n_poses, seed):
    """Random joint angles within the limits and random palm orientations (uniform over
    rotations: every side of the hand faces the cameras) near the look-at point, each seen
    by both cameras: 2 n_poses views, scored against the rendered part and depth images."""
    m, d, hs = scene.model, mujoco.MjData(scene.model), scene.hand
    rng = np.random.default_rng(seed)
    lim = load_spec().limits_rad
    adr = m.jnt_qposadr[m.body_jntadr[hs.palm_body]]
    body_ids = [scene.part_names.index(f"hand/{b}") for b in BODY_NAMES]
    model = QuadricHand()
    cams = list(scene.cameras)
    scores = []
    with MujocoRenderer(scene) as r:
        for k in range(n_poses):
            q = rng.uniform(lim[:, 0], lim[:, 1])
            R = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
            W = np.eye(4)
            W[:3, :3], W[:3, 3] = R, HAND_AT + rng.uniform(-0.03, 0.03, 3)
            d.qpos[hs.qpos_adr] = q
            d.qpos[adr:adr + 3] = W[:3, 3]
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, R.ravel())
            d.qpos[adr + 3:adr + 7] = quat
            mujoco.mj_forward(m, d)
            for c, cam in enumerate(cams):
                v = r.render(d, c)
                scores.append(score_view(model, cam, q, world_from_hand=W, parts=v.parts, depth=v.depth_m, body_part_ids=body_ids))
    return scores


@pytest.fixture(scope="module")
def nominal_scores(tmp_path_factory):
    return _random_views(_lab(tmp_path_factory.mktemp("lab"), 1), 100, seed=7)


def test_outlines_visibility_and_silhouette_agree_with_the_renderer(nominal_scores):
    """200 views (100 random poses x 2 cameras), nominal participant. Contour samples on the
    rendered part boundary: mean <= 0.5 px, 95th percentile <= 1.0 px (a rasterised edge is
    known to +-0.5 px, so even a perfect model scores ~0.25 px mean); visibility flags agree
    with the rendered depth and segmentation for >= 99 % of samples clear of occluding
    edges; every view's silhouette IoU >= 0.98."""
    s = summarise(nominal_scores)
    assert s["views"] == 200 and s["contour_samples"] > 50_000
    assert s["contour_mean_px"] <= 0.5 and s["contour_p95_px"] <= 1.0, s
    assert s["visibility_agreement"] >= 0.99, s
    assert s["iou_min"] >= 0.98, s


def test_a_participant_of_other_proportions_shows_the_model_mismatch(tmp_path, nominal_scores):
    """Participant 3 (8.5 % larger hand, short little finger) rendered, the nominal model
    projected: the same checker reports the mismatch (a result, recorded in the closing
    note, not a failure): contour distance well above the nominal hand's."""
    s3 = summarise(_random_views(_lab(tmp_path, 3), 15, seed=7))
    s1 = summarise(nominal_scores)
    assert s3["contour_mean_px"] > 3 * s1["contour_mean_px"] and s3["contour_beyond_1px"] > 0.2
    assert s3["iou_mean"] < s1["iou_mean"]


def test_a_perturbed_model_fails_the_check(tmp_path):
    """The checker can fail: the model's fingers made 10 % longer than the rendered hand's."""
    import dataclasses

    spec = load_spec()
    longer = dataclasses.replace(spec, digits=tuple(dataclasses.replace(d, lengths_m=tuple(1.1 * x for x in d.lengths_m))
                                                    for d in spec.digits))
    scene = _lab(tmp_path, 1)
    m, d, hs = scene.model, mujoco.MjData(scene.model), scene.hand
    q = np.radians(np.tile([5.0, 20, 20, 10], 5))
    W = np.eye(4)  # the back of the hand to the cameras (they look along +x), fingers up
    W[:3, :3] = np.column_stack([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])
    W[:3, 3] = HAND_AT
    adr = m.jnt_qposadr[m.body_jntadr[hs.palm_body]]
    d.qpos[hs.qpos_adr] = q
    d.qpos[adr:adr + 3] = HAND_AT
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, W[:3, :3].ravel())
    d.qpos[adr + 3:adr + 7] = quat
    mujoco.mj_forward(m, d)
    body_ids = [scene.part_names.index(f"hand/{b}") for b in BODY_NAMES]
    with MujocoRenderer(scene) as r:
        v = r.render(d, 0)
    cam = scene.cameras[0]
    good = score_view(QuadricHand(spec), cam, q, world_from_hand=W, parts=v.parts, depth=v.depth_m, body_part_ids=body_ids)
    bad = score_view(QuadricHand(longer), cam, q, world_from_hand=W, parts=v.parts, depth=v.depth_m, body_part_ids=body_ids)
    assert good.distances_px.mean() < 0.5 and (good.distances_px > 1).mean() < 0.02
    assert bad.distances_px.mean() > 2 * good.distances_px.mean() and (bad.distances_px > 1).mean() > 0.1
    assert bad.iou < good.iou


seeds = st.integers(0, 2**32 - 1)


@settings(max_examples=25, deadline=None)
@given(seeds)
def test_a_rigidly_moved_camera_and_hand_give_the_same_image(seed):
    """Moving camera and hand by the same rigid transform G leaves every outline sample,
    normal, depth and visibility flag as it was."""
    rng = np.random.default_rng(seed)
    lim = load_spec().limits_rad
    q = rng.uniform(lim[:, 0], lim[:, 1], (3, 20))
    W = np.stack([np.eye(4)] * 3)
    for k in range(3):
        W[k, :3, :3] = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
        W[k, :3, 3] = rng.uniform(-0.02, 0.02, 3)
    K = np.array([[500.0, 0, 200], [0, 500, 150], [0, 0, 1]])
    cam_from_world = np.eye(4)
    cam_from_world[2, 3] = 0.4  # the hand 0.4 m in front
    G = np.eye(4)
    G[:3, :3] = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
    G[:3, 3] = rng.uniform(-1, 1, 3)
    model = QuadricHand()
    dist = np.array([-0.1, 0.02, 0.0, 0.0, 0.0])
    a = hand_outline(model, Camera("c", K, dist, np.linalg.inv(cam_from_world), (400, 300)), q, world_from_hand=W)
    b = hand_outline(model, Camera("c", K, dist, np.linalg.inv(cam_from_world @ np.linalg.inv(G)), (400, 300)), q, world_from_hand=G @ W)
    assert (a.valid == b.valid).all() and (a.visible == b.visible).all()
    assert np.allclose(a.uv_px[a.valid], b.uv_px[a.valid], atol=1e-7)
    assert np.allclose(a.normal_px[a.valid], b.normal_px[a.valid], atol=1e-6)
    assert np.allclose(a.depth_m[a.valid], b.depth_m[a.valid], atol=1e-10)
    # and the stack of three poses gives what each pose gives alone
    one = hand_outline(model, Camera("c", K, dist, np.linalg.inv(cam_from_world), (400, 300)), q[1], world_from_hand=W[1])
    assert (one.visible[0] == a.visible[1]).all() and np.allclose(one.uv_px[0][one.valid[0]], a.uv_px[1][a.valid[1]])


def test_a_camera_inside_the_hand_is_an_error_not_nan():
    model = QuadricHand()
    K = np.array([[500.0, 0, 200], [0, 500, 150], [0, 0, 1]])
    W = np.eye(4)
    cam_from_world = np.eye(4)
    cam_from_world[:3, 3] = [-0.04, 0.0, 0.0]  # the camera at the palm's centre
    with pytest.raises(GeometryError, match="camera is inside the hand's palm_cylinder"):
        hand_outline(model, Camera("c", K, np.zeros(5), np.linalg.inv(cam_from_world), (400, 300)), np.zeros(20), world_from_hand=W)


def test_an_end_on_view_gives_finite_outlines():
    """A finger seen straight along its axis (its cones' line pairs are imaginary) and the
    camera 2 cm from the fingertip: outlines are finite or marked invalid, never NaN where
    valid."""
    model = QuadricHand()
    K = np.array([[500.0, 0, 200], [0, 500, 150], [0, 0, 1]])
    tip = model.body_poses(np.zeros(20))[0, BODY_NAMES.index("middle_2")] @ [model.spec.digit("middle").lengths_m[2], 0, 0, 1]
    # looking back along -x at the middle fingertip from 2 cm beyond it
    world_from_cam = np.eye(4)
    world_from_cam[:3, :3] = np.column_stack([[0, 1, 0], [0, 0, -1], [-1, 0, 0]])  # a rotation (det +1)
    world_from_cam[:3, 3] = tip[:3] + [0.02, 0, 0]
    o = hand_outline(model, Camera("c", K, np.zeros(5), world_from_cam, (400, 300)), np.zeros(20), world_from_hand=np.eye(4))
    assert np.isfinite(o.uv_px[o.valid]).all() and o.valid.sum() > 100 and o.visible.sum() > 10


def test_validate_projection_on_a_generated_hand_sequence(tmp_path, capsys):
    """The user's checker on a generated grasp sequence (grasp-lab lens with its distortion,
    nominal participant): a report with pooled figures within the renderer-agreement bounds
    (the lens warps the part images nearest-neighbour, so bounds are the test's, not the
    200-pose ones), and overlays of the worst views."""
    scn = scenario.load(REPO_SCEN, overrides=["duration_s=0.5", "rig.size_px=[320,240]", "rig.focal_px=400",
                                              "subject.hand_appearance=model"])
    seq = generate(scn, tmp_path / "seq", log=lambda s: None)
    assert cli.main(["validate-projection", str(seq), "-o", str(tmp_path / "check"), "--worst", "2", "--every", "3"]) == 0
    rep = json.loads((tmp_path / "check" / "report.json").read_text())
    s = rep["summary"]
    assert rep["participant"] == 1 and s["views"] == 2 * len(range(0, 15, 3))
    assert s["contour_mean_px"] < 0.6 and s["iou_min"] > 0.97 and s["visibility_agreement"] > 0.97
    assert len(rep["overlays"]) == 2 and all((tmp_path / "check" / f).is_file() for f in rep["overlays"])
    # a sequence without a hand is a one-line error
    body = generate(scenario.load(REPO_BODY, overrides=["duration_s=0.1", "rig.size_px=[80,60]", "rig.focal_px=70"]),
                    tmp_path / "body", log=lambda s: None)
    capsys.readouterr()
    assert cli.main(["validate-projection", str(body)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("grasp-testbed: error:") and "not a hand sequence" in err and "\n" not in err




def test_a_subset_of_samples_is_the_same_as_those_samples_of_the_full_outline():
    """``subset`` computes the chosen samples alone (the tracker's sigma points need only
    those): equal to the same samples of the full outline, occlusion included."""
    rng = np.random.default_rng(4)
    model = QuadricHand()
    lim = load_spec().limits_rad
    q = rng.uniform(lim[:, 0], lim[:, 1], (4, 20))
    W = np.stack([np.eye(4)] * 4)
    W[:, :3, :3] = Rotation.random(4, random_state=2).as_matrix()
    cw = np.eye(4)
    cw[2, 3] = 0.4
    cam = Camera("c", np.array([[500.0, 0, 200], [0, 500, 150], [0, 0, 1]]), np.zeros(5), np.linalg.inv(cw), (400, 300))
    full = hand_outline(model, cam, q, world_from_hand=W)
    sub = np.sort(rng.choice(full.primitive.size, 200, replace=False))
    part = hand_outline(model, cam, q, world_from_hand=W, subset=sub)
    assert (part.primitive == full.primitive[sub]).all() and (part.valid == full.valid[:, sub]).all()
    assert (part.visible == full.visible[:, sub]).all()
    ok = part.valid
    assert np.allclose(part.uv_px[ok], full.uv_px[:, sub][ok]) and np.allclose(part.normal_px[ok], full.normal_px[:, sub][ok])
    with pytest.raises(ValueError, match="strictly increasing"):
        hand_outline(model, cam, q, world_from_hand=W, subset=sub[::-1])


# -- the compiled sampler against the sampler written with trackers.geometry.conic --------------
from trackers.geometry import conic as cn  # noqa: E402
from trackers.geometry import quadric as qd  # noqa: E402
from trackers.hand.outline import contour_samples  # noqa: E402


def _homog(xy):
    return np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], -1)


def _foot(line, p):
    """Closest point (..., 2) on the image line (..., 3) to the point p (..., 2)."""
    n = line[..., :2]
    s = (np.einsum("...i,...i->...", n, p) + line[..., 2]) / np.einsum("...i,...i->...", n, n)
    return p - s[..., None] * n


def reference_contour_samples(model: QuadricHand, Q, planes, centre, axis_cam, subset=None):
    """The sampler written with trackers.geometry.conic's functions, primitive by primitive:
    the oracle for the compiled kernel. Samples (N, P, 3), normals (N, P, 2), validity.
    ``axis_cam`` (N, M, 2, 3): the axis ends of cones and cylinders in the camera frame, whose
    images pick the two points on each contour line that (3.58) starts from. ``subset``:
    sorted sample indices (of :func:`sample_owner`'s order) to compute alone (P = its length)."""
    N = Q.shape[0]
    C = cn.conic_normalised(Q)
    pts, nrm, ok = [], [], []
    start = 0
    for m, pr in enumerate(model.primitives):
        count = pr.samples * (1 if pr.kind in ("sphere", "ellipsoid") else 2)
        local = None
        if subset is not None:
            lo, hi = np.searchsorted(subset, [start, start + count])
            local = np.asarray(subset[lo:hi]) - start
        start += count
        if local is not None and not len(local):
            continue
        Cm, Qm = C[:, m], Q[:, m]
        cz = np.maximum(centre[:, m, 2:3], 1e-9)
        c_img = centre[:, m, :2] / cz  # the primitive's centre in the image, for orienting normals
        if pr.kind in ("sphere", "ellipsoid"):
            t = 2 * np.pi * (np.arange(pr.samples) if local is None else local) / pr.samples
            with np.errstate(divide="ignore", invalid="ignore"):
                x, good = cn.ellipse_points(Cm, t, check=False)  # (N, n, 3)
                x = x / x[..., 2:3]
                lam = cn.contour_depth(Qm[:, None], x)
            X = lam[..., None] * x
            v = good[:, None] & np.isfinite(X).all(-1) & (lam > 0)
            n2 = cn.outline_normal(Cm[:, None], x)
        else:
            lines, real = cn.line_pair(Cm)  # (N, 2, 3)
            Xs, vs, ns = [], [], []
            with np.errstate(divide="ignore", invalid="ignore"):
                a_img = axis_cam[:, m, :, :2] / axis_cam[:, m, :, 2:3]  # (N, 2, 2): the axis ends in the image
                Pi = qd.plane_pair(planes[:, m, 0], planes[:, m, 1])
                for j in range(2):
                    ln = lines[:, j]
                    x1 = _homog(_foot(ln, a_img[:, 0]))
                    x2 = _homog(_foot(ln, a_img[:, 1]))
                    X1 = np.concatenate([cn.contour_depth(Qm, x1)[:, None] * x1, np.ones((N, 1))], -1)
                    X2 = np.concatenate([cn.contour_depth(Qm, x2)[:, None] * x2, np.ones((N, 1))], -1)
                    E, realc = cn.clip_generator_line(X1, X2, Pi)  # (N, 2, 4)
                    E = E[..., :3] / E[..., 3:4]
                    s = np.linspace(0.0, 1.0, pr.samples)
                    X = E[:, None, 0] + s[None, :, None] * (E[:, None, 1] - E[:, None, 0])
                    v = (real & realc)[:, None] & np.isfinite(X).all(-1) & (X[..., 2] > 0)
                    Xs.append(X)
                    vs.append(v)
                    ns.append(np.broadcast_to(ln[:, None, :2] / np.linalg.norm(ln[:, None, :2], axis=-1, keepdims=True),
                                              X.shape[:-1] + (2,)))
            X, v, n2 = np.concatenate(Xs, 1), np.concatenate(vs, 1), np.concatenate(ns, 1)
            if local is not None:
                X, v, n2 = X[:, local], v[:, local], n2[:, local]
            with np.errstate(divide="ignore", invalid="ignore"):
                x = X / X[..., 2:3]
        # turn every normal away from the primitive's centre in the image
        flip = np.einsum("npi,npi->np", n2, x[..., :2] - c_img[:, None]) < 0
        n2 = np.where(flip[..., None], -n2, n2)
        pts.append(X)
        nrm.append(n2)
        ok.append(v)
    return np.concatenate(pts, 1), np.concatenate(nrm, 1), np.concatenate(ok, 1)



@settings(max_examples=15, deadline=None)
@given(seeds)
def test_the_compiled_sampler_equals_the_conic_functions(seed):
    """Random poses, lens and subset: every sample, normal and validity flag of the numba
    kernel equals the primitive-by-primitive computation with conic.py's functions (1e-8 in
    normalised units: the same formulas, evaluated in another order; a nearly degenerate conic,
    a quadric seen almost edge-on, amplifies the rounding: 2.9e-9 seen on one random pose)."""
    rng = np.random.default_rng(seed)
    model = QuadricHand()
    lim = load_spec().limits_rad
    n = 6
    q = rng.uniform(lim[:, 0], lim[:, 1], (n, 20))
    W = np.stack([np.eye(4)] * n)
    W[:, :3, :3] = Rotation.random(n, random_state=int(rng.integers(2**31))).as_matrix()
    W[:, :3, 3] = rng.uniform(-0.05, 0.05, (n, 3))
    cw = np.eye(4)
    cw[2, 3] = rng.uniform(0.2, 0.6)
    bodies = model.body_poses(q, W)
    cfb = cw @ bodies
    Q, planes, centre = model.placed(cfb)
    axis = np.stack([(cfb[:, pr.body] @ np.concatenate([pr.axis_m, np.ones((2, 1))], 1).T).transpose(0, 2, 1)[..., :3]
                     if pr.axis_m is not None else np.zeros((n, 2, 3)) for pr in model.primitives], 1)
    X0, n0, v0 = reference_contour_samples(model, Q, planes, centre, axis)
    X1, n1, v1 = contour_samples(model, Q, planes, centre=centre, axis_cam=axis)
    assert (v0 == v1).all()
    assert np.abs(X0[v0] - X1[v0]).max() < 1e-8 and np.abs(n0[v0] - n1[v0]).max() < 1e-8
    sub = np.sort(rng.choice(v0.shape[1], 100, replace=False))
    X2, n2, v2 = contour_samples(model, Q, planes, centre=centre, axis_cam=axis, subset=sub)
    assert (v2 == v0[:, sub]).all() and np.abs(X2[v2] - X0[:, sub][v2]).max() < 1e-8


@pytest.mark.parametrize("dist", [[0, 0, 0, 0, 0], [-0.3, 0.12, 0.001, -0.002, -0.02]])
def test_the_compiled_lens_equals_the_camera_model(dist):
    """The outline's pixels are Camera.lens_to_pixels of its samples exactly, and its normals
    are the normalised-image normals carried through the lens: the same as mapping a step of
    1e-5 along the tangent and the normal through lens_to_pixels (to the step's own error,
    about 1e-6 with the distorted lens), with the same NaN pattern."""
    from trackers.hand.outline import _lens_kernel, contour_samples

    model = QuadricHand()
    rng = np.random.default_rng(4)
    lim = model.spec.limits_rad
    cfw = np.eye(4)
    cfw[2, 3] = 0.4
    cam = Camera("c", np.array([[540.5, 0, 319.5], [0, 540.5, 239.5], [0, 0, 1]]), np.array(dist, float), np.linalg.inv(cfw), (640, 480))
    n = 20
    q = rng.uniform(lim[:, 0], lim[:, 1], (n, 20))
    W = np.tile(np.eye(4), (n, 1, 1))
    W[:, :3, :3] = Rotation.random(n, random_state=3).as_matrix()
    W[:, :3, 3] = rng.uniform(-0.05, 0.05, (n, 3))
    cfb = cam.cam_from_world @ model.body_poses(q, W)
    Q, planes, centre = model.placed(cfb)
    axis = np.stack([(cfb[:, pr.body] @ np.concatenate([pr.axis_m, np.ones((2, 1))], 1).T).transpose(0, 2, 1)[..., :3]
                     if pr.axis_m is not None else np.zeros((n, 2, 3)) for pr in model.primitives], 1)
    X, n2, _ = contour_samples(model, Q, planes, centre=centre, axis_cam=axis)
    uv, npx = _lens_kernel(X, n2, cam.K, cam.dist, cam.max_radius if cam.has_distortion else np.inf, cam.has_distortion)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = X[..., :2] / X[..., 2:3]
        ref = cam.lens_to_pixels(x)
        eps = 1e-5
        du = cam.lens_to_pixels(x + eps * np.stack([-n2[..., 1], n2[..., 0]], -1)) - ref
        out = cam.lens_to_pixels(x + eps * n2) - ref
    ok = np.isfinite(ref).all(-1)
    assert ok.sum() > 1000 and np.array_equal(np.isfinite(uv).all(-1), ok)
    assert np.allclose(uv[ok], ref[ok], rtol=0, atol=1e-9)
    nref = np.stack([du[..., 1], -du[..., 0]], -1)
    nref = np.where((np.einsum("...i,...i->...", nref, out) < 0)[..., None], -nref, nref)
    nref /= np.linalg.norm(nref, axis=-1, keepdims=True)
    assert np.abs(npx[ok] - nref[ok]).max() < 1e-5


def test_grouped_occlusion_pretests_give_the_same_visibility():
    """The occlusion test's groups (palm, digits) only skip work: random poses give the same
    visible flags with the groups, with one group, and with every solid a group of its own."""
    from trackers.geometry.occlusion import visibility
    from trackers.hand.outline import contour_samples, sample_owner

    model = QuadricHand()
    rng = np.random.default_rng(5)
    lim = model.spec.limits_rad
    cfw = np.eye(4)
    cfw[2, 3] = 0.35
    cam = Camera("c", np.array([[600.0, 0, 319.5], [0, 600, 239.5], [0, 0, 1]]), np.zeros(5), np.linalg.inv(cfw), (640, 480))
    n = 30
    q = rng.uniform(lim[:, 0], lim[:, 1], (n, 20))
    W = np.tile(np.eye(4), (n, 1, 1))
    W[:, :3, :3] = Rotation.random(n, random_state=5).as_matrix()
    cfb = cam.cam_from_world @ model.body_poses(q, W)
    Q, planes, centre = model.placed(cfb)
    axis = np.stack([(cfb[:, pr.body] @ np.concatenate([pr.axis_m, np.ones((2, 1))], 1).T).transpose(0, 2, 1)[..., :3]
                     if pr.axis_m is not None else np.zeros((n, 2, 3)) for pr in model.primitives], 1)
    X, _, valid = contour_samples(model, Q, planes, centre=centre, axis_cam=axis)
    kw = dict(bound=model.bound_m, X=X, valid=valid, owner=sample_owner(model), ellipsoidal=model.ellipsoidal)
    a = visibility(Q, planes, centre, **kw, groups=model.groups)
    assert 0.1 < a[valid].mean() < 0.9  # both visible and hidden samples are being decided
    assert np.array_equal(a, visibility(Q, planes, centre, **kw))
    assert np.array_equal(a, visibility(Q, planes, centre, **kw, groups=np.arange(len(model.primitives))))


def _turning_hand_outlines(anchored: bool, steps: int = 360):
    """The open hand 0.4 m in front of a camera, turned about the optical axis through a whole
    turn in ``steps`` steps (one degree each) with the fingers flexed a little: its outlines."""
    from trackers.hand.outline import hand_outline

    model = QuadricHand()
    cam = Camera("c", np.array([[800.0, 0, 319.5], [0, 800, 239.5], [0, 0, 1]]), np.zeros(5), np.eye(4), (640, 480))
    a = np.radians(np.arange(steps) * 360.0 / steps)
    W = np.tile(np.eye(4), (steps, 1, 1))
    W[:, :3, :3] = Rotation.from_euler("z", a[:, None]).as_matrix() @ Rotation.from_euler("x", 20, degrees=True).as_matrix()
    W[:, :3, 3] = [0.0, 0.0, 0.4]
    q = np.tile(np.clip(np.full(20, 0.2), model.spec.limits_rad[:, 0], model.spec.limits_rad[:, 1]), (steps, 1))
    return model, hand_outline(model, cam, q, world_from_hand=W, occlusion=False, anchored=anchored)


def test_anchored_samples_move_continuously_where_the_principal_axis_jumps():
    """A sample index names the same part of the outline between nearby poses when the samples
    are anchored (trackers/hand/outline.py, "Anchored samples"). Turning the hand about the
    optical axis turns its image rigidly about the principal point, so every anchored sample of
    the next pose is this pose's sample turned by the step (1 degree), to rounding (1e-6 px).
    Unanchored, the palm's ellipse's principal-axis angle wraps by pi twice a turn and its
    samples jump across the palm (more than 100 px here; every primitive's jumps somewhere in
    the turn): the discontinuity that the UKFs' edge measurement read as 160 px residuals."""
    model, o = _turning_hand_outlines(anchored=True)
    _, o0 = _turning_hand_outlines(anchored=False)
    c, s = np.cos(np.radians(1.0)), np.sin(np.radians(1.0))
    pp = np.array([319.5, 239.5])

    def turned_error(out):
        rel = out.uv_px[:-1] - pp
        want = np.stack([c * rel[..., 0] - s * rel[..., 1], s * rel[..., 0] + c * rel[..., 1]], -1) + pp
        both = out.valid[1:] & out.valid[:-1]
        return np.linalg.norm(out.uv_px[1:] - want, axis=-1), both

    err, both = turned_error(o)
    assert both.mean() > 0.7  # most samples inside the image at both poses
    assert err[both].max() < 1e-6
    err0, both0 = turned_error(o0)
    palm = np.isin(o0.primitive, [m for m, pr in enumerate(model.primitives) if pr.kind == "ellipsoid"])
    assert err0[both0 & palm[None]].max() > 100.0


def test_anchored_samples_lie_on_the_same_outline():
    """Anchoring moves where the samples start, not the outline: every line pair's samples are
    the unanchored ones (as a set, to 1e-9 px), and every anchored ellipse sample lies on the
    unanchored samples' ellipse: within the largest gap between a chord of the polygon through
    them and the ellipse of it (the sagitta: for n samples at equal parameter steps the affine
    image of a circle's, at most a (1 - cos(pi / n)) with a the semi-major axis)."""
    model, o = _turning_hand_outlines(anchored=True, steps=37)
    _, o0 = _turning_hand_outlines(anchored=False, steps=37)
    compared = 0
    for m, pr in enumerate(model.primitives):
        sel = o.primitive == m
        for n in range(o.uv_px.shape[0]):
            if not (o.valid[n, sel].all() and o0.valid[n, sel].all()):  # wholly in the image at both
                continue
            a, b = o.uv_px[n, sel], o0.uv_px[n, sel]
            compared += 1
            if pr.kind in ("cone", "cylinder"):
                key = lambda p: p[np.lexsort((p[:, 1], p[:, 0]))]
                assert np.abs(key(a) - key(b)).max() < 1e-9
                continue
            # distance of each anchored sample to the closed polygon through the unanchored ones
            p, q = b, np.roll(b, -1, axis=0)
            d = q - p
            t = np.clip(np.einsum("kpi,pi->kp", a[:, None] - p[None], d) / np.einsum("pi,pi->p", d, d), 0, 1)
            gap = np.linalg.norm(a[:, None] - (p[None] + t[..., None] * d[None]), axis=-1).min(1)
            r = np.linalg.norm(b - b.mean(0), axis=1).max()  # the semi-major axis (the samples' centroid is the centre)
            assert gap.max() <= r * (1 - np.cos(np.pi / len(b))) + 1e-6
    assert compared > 0.5 * len(model.primitives) * o.uv_px.shape[0]  # 62 % when written


def test_anchored_samples_rarely_jump_under_small_pose_changes():
    """300 random poses, each moved by 0.3 degrees (rotation and every joint) and 0.5 mm: the
    share of samples whose pixel moves more than 10 px (a sample 0.1 m from the palm moves about
    1.5 px) is a tenth of what the unanchored samples show (measured: 0.07 % against 0.8 %;
    unanchored, a cone's two lines swap wherever an eigenvector's sign flips). What is left is
    where an anchor degenerates (trackers/hand/outline.py, "Anchored samples")."""
    from trackers.hand.outline import hand_outline

    model = QuadricHand()
    lim = model.spec.limits_rad
    rng = np.random.default_rng(0)
    cam = Camera("c", np.array([[800.0, 0, 319.5], [0, 800, 239.5], [0, 0, 1]]), np.zeros(5), np.eye(4), (640, 480))
    n = 300
    q = rng.uniform(lim[:, 0], lim[:, 1], (n, 20))
    W = np.tile(np.eye(4), (n, 1, 1))
    W[:, :3, :3] = Rotation.random(n, random_state=1).as_matrix()
    W[:, :3, 3] = np.array([0, 0, 0.4]) + rng.uniform(-0.03, 0.03, (n, 3))
    dW = np.tile(np.eye(4), (n, 1, 1))
    dW[:, :3, :3] = Rotation.from_rotvec(rng.normal(0, np.radians(0.3), (n, 3))).as_matrix()
    W2 = W @ dW
    W2[:, :3, 3] += rng.normal(0, 0.0005, (n, 3))
    q2 = q + rng.normal(0, np.radians(0.3), (n, 20))
    share = {}
    for anchored in (False, True):
        a = hand_outline(model, cam, q, world_from_hand=W, occlusion=False, anchored=anchored)
        b = hand_outline(model, cam, q2, world_from_hand=W2, occlusion=False, anchored=anchored)
        ok = a.valid & b.valid
        share[anchored] = float((np.linalg.norm(a.uv_px - b.uv_px, axis=-1)[ok] > 10).mean())
    assert share[True] < 0.002 and share[True] < 0.1 * share[False]
