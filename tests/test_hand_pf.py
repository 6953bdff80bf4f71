"""The hand particle filter (pf-hand) and its likelihood: the compiled kernels against the
exact NumPy functions, the likelihood's peak at the true pose of rendered frames (the probe),
and tracking a grasp whose fingers close."""

import math

import numpy as np
import pytest
from conftest import REPO
from test_hand_ukf import _frozen_fingertip_error

from models.camera import Camera
from sim import scenario
from sim.harness.probe import TOLERANCE, probe_pose, probe_sequence
from sim.harness.scoring import score
from sim.harness.tracking import track
from sim.simulate import generate
from trackers.filters.particle import annealing_exponent, effective_sample_size
from trackers.hand.likelihood import CameraEvidence, HandLikelihood, _chamfer_kernel, block_rays, pooled
from trackers.hand.model import QuadricHand
from trackers.hand.outline import hand_outline, silhouette_mask
from trackers.observation.chamfer import oriented_chamfer_cost


def _camera(size=(320, 240), dist=(0.0, 0, 0, 0, 0)):
    K = np.array([[300.0, 0, 159.5], [0, 300, 119.5], [0, 0, 1]])
    cam_from_world = np.eye(4)
    cam_from_world[2, 3] = 0.35
    return Camera("c", K, np.asarray(dist, float), np.linalg.inv(cam_from_world), size)


def _poses(n, rng, model):
    from scipy.spatial.transform import Rotation

    lim = model.spec.limits_rad
    q = rng.uniform(lim[:, 0], lim[:, 1], (n, 20))
    W = np.tile(np.eye(4), (n, 1, 1))
    W[:, :3, :3] = Rotation.random(n, random_state=3).as_matrix()
    W[:, :3, 3] = rng.uniform(-0.02, 0.02, (n, 3))
    return q, W


@pytest.mark.parametrize("dist", [(0.0, 0, 0, 0, 0), (-0.2, 0.05, 0.001, -0.001, 0.0)])
def test_the_compiled_silhouette_at_full_resolution_is_the_exact_mask(dist):
    """At block size 1 the silhouette kernel casts the same rays as silhouette_mask (the
    renderer's rule, one ray per pixel centre): the same pixel count, and the same sum over
    a random image, for random poses, with and without lens distortion."""
    model = QuadricHand()
    cam = _camera(dist=dist)
    rng = np.random.default_rng(0)
    q, W = _poses(6, rng, model)
    img = rng.normal(size=(240, 320))
    ev = CameraEvidence(cam, np.zeros((1, 240, 320), np.float32), pooled(img, 1), block_rays(cam, 1), 1)
    lik = HandLikelihood(model)
    bodies = model.body_poses(q, W)
    placed = model.placed(cam.cam_from_world @ bodies)
    o = hand_outline(model, cam, q, world_from_hand=W, subset=lik.samples(), bodies=bodies, placed=placed)
    total, hits = lik.silhouette(ev, placed, o, np.ones(len(model.primitives), bool))
    for n in range(len(q)):
        mask = silhouette_mask(model, cam, q[n], world_from_hand=W[n])
        assert hits[n] == mask.sum() > 200, (n, hits[n], mask.sum())
        assert total[n] == pytest.approx(img[mask].sum(), abs=1e-9)


def test_pooled_blocks_sum_their_pixels():
    img = np.arange(48.0).reshape(6, 8)
    p = pooled(img, 2)
    assert p.shape == (3, 4) and p[1, 2] == img[2:4, 4:6].sum()


def test_the_compiled_chamfer_is_the_oriented_chamfer_cost():
    """The kernel's mean of min(DT^2, tau) in the normal's orientation channel equals
    trackers.observation.chamfer.oriented_chamfer_cost (bilinear reads, tau outside)."""
    rng = np.random.default_rng(1)
    dts = (rng.random((6, 60, 80)) * 12).astype(np.float32)
    uv = rng.uniform(-5, 85, (3, 50, 2))
    nrm = rng.normal(size=(3, 50, 2))
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    vis = rng.random((3, 50)) < 0.7
    cost, count = _chamfer_kernel(dts, uv, nrm, vis, 49.0)
    for n in range(3):
        ref = oriented_chamfer_cost(dts.astype(float), uv[n][vis[n]], nrm[n][vis[n]], tau=49.0)
        assert count[n] == vis[n].sum() and cost[n] == pytest.approx(ref, rel=1e-5)
    # a crop's offset: the same samples read in distance images cut out at (7, 4) of the image
    shifted, _ = _chamfer_kernel(dts[:, 4:, 7:].copy(), uv + [7.0, 4.0], nrm, vis, 49.0, (7.0, 4.0))
    for n in range(3):
        ref = oriented_chamfer_cost(dts[:, 4:, 7:].astype(float), uv[n][vis[n]], nrm[n][vis[n]], tau=49.0)
        assert shifted[n] == pytest.approx(ref, rel=1e-5)


def test_a_sample_on_the_occluder_map_costs_the_stated_constant():
    """With an occluder map, a visible sample whose pixel ``inset`` px inside the outline
    (against its outward normal) is marked costs ``occ_cost``; every other sample costs as
    without the map (the reference: the ungated kernel's per-sample costs)."""
    rng = np.random.default_rng(3)
    dts = (rng.random((6, 60, 80)) * 12).astype(np.float32)
    uv = rng.uniform(5, 75, (2, 40, 2))
    uv[..., 1] = np.clip(uv[..., 1], 5, 55)
    nrm = rng.normal(size=(2, 40, 2))
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    vis = rng.random((2, 40)) < 0.8
    occ = np.zeros((60, 80), np.uint8)
    occ[:, 40:] = 1  # the right half hides the hand
    cost, count = _chamfer_kernel(dts, uv, nrm, vis, 49.0, (0.0, 0.0), occ, 3.0, 4.0)
    for n in range(2):
        inner = np.floor(uv[n] - 3.0 * nrm[n] + 0.5).astype(int)
        gated = vis[n] & (inner[:, 0] >= 40)
        free = vis[n] & ~gated
        assert 0 < gated.sum() < vis[n].sum()
        single = [_chamfer_kernel(dts, uv[n:n + 1, [p]], nrm[n:n + 1, [p]], np.ones((1, 1), bool), 49.0)[0][0]
                  for p in np.flatnonzero(free)]
        assert count[n] == vis[n].sum()
        assert cost[n] == pytest.approx((sum(single) + 4.0 * gated.sum()) / vis[n].sum(), rel=1e-9)


def test_the_occluder_map_marks_colours_neither_model_explains():
    """A block of a third colour (blue) between skin and background regions is marked, the
    skin and the background are not, and a lone pixel of the third colour is opened away."""
    from trackers.hand.likelihood import occluder_mask
    from trackers.observation.skin import ColourGaussian

    img = np.zeros((40, 60, 3), np.uint8)
    img[:, :20] = (220, 170, 140)  # skin
    img[:, 20:40] = (120, 120, 120)  # grey background
    img[10:30, 40:55] = (30, 60, 160)  # the object
    img[:, 55:] = (120, 120, 120)
    img[:10, 40:55] = img[30:, 40:55] = (120, 120, 120)
    img[5, 5] = (30, 60, 160)  # one stray pixel inside the skin
    noise = np.random.default_rng(0).normal(0, 2, img.shape)
    img = np.clip(img + noise, 0, 255).astype(np.uint8)
    one = np.ones((800, 1), bool)
    skin = ColourGaussian.fit(img[:, :20].reshape(-1, 1, 3)[:800], one)
    bg = ColourGaussian.fit(img[:, 20:40].reshape(-1, 1, 3)[:800], one)
    m = occluder_mask(img, skin, bg)
    assert m[10:30, 40:55].all() and m.sum() == 20 * 15


def test_the_annealing_exponent_keeps_the_stated_survival():
    """Deutscher's rate: at the returned beta the effective sample size is survival * N
    (bisection to 1e-9 relative in beta); a likelihood too flat to reach it gives beta = 1."""
    ll = np.random.default_rng(2).normal(size=200) * 30
    b = annealing_exponent(ll, 0.5)
    assert effective_sample_size(b * ll) == pytest.approx(100, rel=1e-3) and 0 < b < 1
    assert annealing_exponent(ll * 1e-6, 0.5) == 1.0
    with pytest.raises(ValueError, match="survival"):
        annealing_exponent(ll, 1.5)


@pytest.fixture(scope="module")
def grasp_seq(tmp_path_factory):
    """The study's cylinder grasp (grasp-lab rig, 640x480, 4 s) with the model's own hand."""
    scn = scenario.load(REPO / "scenarios/grasp/cylinder_cylindrical.yaml", overrides=["subject.hand_appearance=model"])
    return generate(scn, tmp_path_factory.mktemp("grasp") / "g", log=lambda s: None)


def test_the_occluder_map_is_the_grasped_object_in_rendered_frames(grasp_seq):
    """On the rendered cylinder grasp, with the colour models fitted at the first frame's true
    pose as pf-hand fits them, the occluder map of frames 0 and 90 (the hold) covers the
    cylinder's pixels of the renderer's part image and almost nothing else (measured: 98-99 %
    of them, precision 99.8-100 %; the misses are its anti-aliased border, which the
    map's opening drops), and next to none of the hand's."""
    from sim.dataset import Sequence
    from sim.groundtruth import palm_pose
    from trackers.hand.likelihood import fit_colour_models, occluder_mask

    s = Sequence(grasp_seq)
    gt, cams = s.groundtruth, list(s.rig.cameras)
    skin, bg = fit_colour_models(QuadricHand(), cams, [s.image(c, "rgb", 0) for c in s.camera_names],
                                 joints_rad=gt["hand_joints_rad"][0], world_from_hand=palm_pose(gt, 0))
    names = list(gt["part_names"])
    hand_ids = [i for i, n in enumerate(names) if n.startswith("hand/")]
    for i in (0, 90):
        for c in s.camera_names:
            occ = occluder_mask(s.image(c, "rgb", i), skin, bg) > 0
            parts = s.image(c, "parts", i)
            obj, hand = parts == names.index("cylinder"), np.isin(parts, hand_ids)
            assert obj.sum() > 500
            assert (occ & obj).sum() / obj.sum() > 0.95 and (occ & obj).sum() / occ.sum() > 0.97, (i, c)
            assert (occ & hand).sum() / hand.sum() < 0.01, (i, c)
    s.close()


def test_the_likelihood_peaks_at_the_true_pose(grasp_seq, tmp_path):
    """The probe (grasp-testbed probe): along each of the 26 DOF through the true pose of
    rendered frames in the reach, the close and the hold, the fused likelihood's maximum lies
    within the stated tolerance (sim/harness/probe.py: 2 mm, 1 degree of palm rotation, 12
    degrees of finger angle; measured: all 26 in these frames, the little finger's abduction
    the flattest, 11 degrees off at frame 90). A pose 6 mm off the truth is
    found off by the same probe, so the test can fail."""
    doc = probe_sequence(grasp_seq, [10, 50, 90], tmp_path / "probe", plot=False)
    for f in doc["frames"]:
        off = [(r["dof"], r["argmax_offset"]) for r in f["dofs"] if not r["within_tolerance"]]
        assert not off, (f["frame"], off)
    assert (tmp_path / "probe" / "probe.json").exists()

    from sim.dataset import Sequence
    from sim.groundtruth import palm_pose
    from trackers.hand.likelihood import fit_colour_models, frame_evidence
    from trackers.hand.rigid_ukf import pose_vector

    s = Sequence(grasp_seq)
    gt, cams = s.groundtruth, list(s.rig.cameras)
    model = QuadricHand()
    skin, bg = fit_colour_models(model, cams, [s.image(c, "rgb", 0) for c in s.camera_names],
                                 joints_rad=gt["hand_joints_rad"][0], world_from_hand=palm_pose(gt, 0))
    ev = frame_evidence([s.image(c, "rgb", 90) for c in s.camera_names], cams, skin=skin, background=bg)
    W = palm_pose(gt, 90)
    x = np.r_[pose_vector(W, W[:3, :3]), gt["hand_joints_rad"][90]]
    x[1] += 0.006
    rows = probe_pose(HandLikelihood(model), ev, x, W[:3, :3])
    s.close()
    assert not rows[1]["within_tolerance"] and rows[1]["argmax_offset"] == pytest.approx(-0.006, abs=TOLERANCE["position"])


def test_pf_hand_follows_the_closing_fingers(grasp_seq, tmp_path):
    """Stated bounds (the run is seeded; measured 19.6 mm, the hold 18.8; other seeds 12-20 mm:
    BENCHMARKS.md, the curve's 64 x 3 row with refinement): pf-hand tracks every frame of the
    grasp with a mean fingertip error under 25 mm, and in the hold its fingertips are within
    0.7 of the error of fixed fingers on the true palm, which frozen finger angles cannot
    reach (test_hand_ukf.py: the rigid tracker loses more than half of this sequence)."""
    hand = score(track("pf-hand", grasp_seq, tmp_path / "pf.json"), tmp_path / "pf")
    assert hand["lost_frames"] == 0 and hand["fingertip_error_mean_mm"] < 25, hand["fingertip_error_mean_mm"]
    frozen = _frozen_fingertip_error(grasp_seq)
    assert hand["phases"]["hold"]["fingertip_error_mean_mm"] < 0.7 * frozen["hold"], (hand["phases"], frozen)


def test_pf_hand_refuses_bad_settings():
    from trackers.catalog import get_tracker

    with pytest.raises(ValueError, match="resampling"):
        get_tracker("pf-hand", resample="best")
    with pytest.raises(ValueError, match="particles"):
        get_tracker("pf-hand", particles=1)
    with pytest.raises(ValueError, match="init"):
        get_tracker("pf-hand").reset(None, None)
    # a misspelt parameter is named with the ones the tracker takes
    with pytest.raises(ValueError, match=r"unknown parameter 'particle' \(it takes: particles, layers"):
        get_tracker("pf-hand", particle=64)
    # a value of the wrong kind is named before the constructor converts it (bool("false") is True)
    with pytest.raises(ValueError, match="parameter particles: expected a whole number, got 'abc'"):
        get_tracker("pf-hand", particles="abc")
    with pytest.raises(ValueError, match="parameter calibrate_shape: expected true or false, got 'false'"):
        get_tracker("pf-hand", calibrate_shape="false")
    assert get_tracker("pf-hand", particles=32.0, shrink=1).params["particles"] == 32  # whole floats, ints for floats
    # an optional number (annotated "| None") takes null, a required one does not
    assert get_tracker("pf-hand", occluded_px2=None).params["occluded_px2"] is None
    assert get_tracker("pf-hand", occluded_px2=15).params["occluded_px2"] == 15.0
    with pytest.raises(ValueError, match="parameter shrink: expected a number, got None"):
        get_tracker("pf-hand", shrink=None)
    for name in ("pf-hand", "ukf-hand", "ukf-rigid-hand"):
        with pytest.raises(ValueError, match=f"{name}: forearm_m must be in"):
            get_tracker(name, forearm_m=-0.1)


def test_the_forearm_is_rigid_with_the_palm_and_survives_a_new_shape():
    """The forearm's primitives (trackers/hand/model.py) lie in the palm's body: its cylinder's
    surface passes through the points of its stated section (semi-axes FOREARM_SECTION times
    the palm's) at any x along it, the slab keeps exactly ``-forearm_m <= x <= 0``, and the
    cap's far pole is its semi-axis behind the cylinder's end; a scaled shape keeps the forearm."""
    from trackers.hand.model import FOREARM_SECTION, QuadricHand
    from trackers.hand.shape import shaped_model

    m = QuadricHand(forearm_m=0.15)
    cyl, cap = m.primitives[-2:]
    assert (cyl.name, cap.name, cyl.body, cap.body) == ("forearm_cylinder", "forearm_cap", 0, 0)
    ry, rz = FOREARM_SECTION[0] * m.spec.palm.half_width_m, FOREARM_SECTION[1] * m.spec.palm.half_thickness_m
    t = np.linspace(0, 2 * np.pi, 13)
    for x in (-0.149, -0.07, -0.001):
        X = np.column_stack([np.full_like(t, x), ry * np.cos(t), rz * np.sin(t), np.ones_like(t)])
        assert np.allclose(np.einsum("ni,ij,nj->n", X, cyl.Q, X), 0, atol=1e-9)
        assert np.all(X @ cyl.planes.T >= 0)
    for x, inside in ((0.001, False), (-0.151, False), (-0.01, True)):
        assert np.all(np.array([x, 0, 0, 1]) @ cyl.planes.T >= 0) == inside
    pole = np.array([-0.15 - ry, 0, 0, 1])
    assert abs(pole @ cap.Q @ pole) < 1e-9
    assert len(m.primitives) == len(QuadricHand().primitives) + 2
    big = shaped_model(m, 1.1, {})
    assert big.forearm_m == 0.15 and big.names[-2:] == m.names[-2:] and big.spec.palm.half_width_m > m.spec.palm.half_width_m
    coarse = QuadricHand(forearm_m=0.15, forearm_spacing_m=0.006)  # 26 samples a generator line: 0.15 m / 6 mm + 1
    assert coarse.primitives[-2].samples == 26 and shaped_model(coarse, 0.9, {}).primitives[-2].samples == 26
    assert coarse.primitives[-1].samples == math.ceil(2 * math.pi * ry / 0.006)


def test_the_silhouettes_row_intervals_test_the_same_blocks_as_a_full_scan(monkeypatch):
    """Without lens distortion the silhouette kernel tests only the blocks of a row inside
    the interval where the ray can meet the quadric; told the grid is irregular it scans
    every block of every primitive's box. Both give the same sums and counts, at the
    likelihood's block size and at full resolution, and the fast path is taken."""
    import trackers.hand.likelihood as L
    from trackers.hand.likelihood import ray_grid

    model = QuadricHand()
    cam = _camera()
    rng = np.random.default_rng(4)
    q, W = _poses(20, rng, model)
    lik = HandLikelihood(model)
    bodies = model.body_poses(q, W)
    placed = model.placed(cam.cam_from_world @ bodies)
    o = hand_outline(model, cam, q, world_from_hand=W, subset=lik.samples(), bodies=bodies, placed=placed)
    for factor in (1, 4):
        rays = block_rays(cam, factor)
        assert ray_grid(rays)[4] == 1.0
        ev = CameraEvidence(cam, np.zeros((1, 240, 320), np.float32), pooled(rng.normal(size=(240, 320)), factor), rays, factor)
        fast = lik.silhouette(ev, placed, o, np.ones(len(model.primitives), bool))
        with monkeypatch.context() as m:
            m.setattr(L, "_grid_of", lambda r: np.zeros(5))  # irregular: scan every block
            full = lik.silhouette(ev, placed, o, np.ones(len(model.primitives), bool))
        assert np.array_equal(fast[1], full[1]) and fast[1].min() > 0
        assert np.allclose(fast[0], full[0], rtol=0, atol=1e-9)
    distorted = block_rays(_camera(dist=(-0.2, 0.05, 0.001, -0.001, 0.0)), 4)
    assert ray_grid(distorted)[4] == 0.0


def test_coordinate_ascent_reaches_the_peak_of_a_coupled_quadratic():
    """Against the closed form: the maximum of -(x - a)' H (x - a) is a. H couples every pair
    of coordinates (off-diagonal 0.4 of the diagonal, as the palm's rotation and position are
    coupled), so a coordinate-wise step alone overshoots; the candidates' halved moves must
    still climb to the peak. 40 iterations from 3 steps away: within 1e-3 of a step."""
    from trackers.hand.refine import coordinate_ascent

    rng = np.random.default_rng(3)
    n = 8
    H = 0.6 * np.eye(n) + 0.4 * np.ones((n, n))
    a = rng.normal(size=n)
    f = lambda X: -np.einsum("mi,ij,mj->m", X - a, H, X - a)  # noqa: E731
    x0 = a + rng.choice([-3.0, 3.0], size=n)
    out = coordinate_ascent(f, x0, 1.0, 40)
    assert np.abs(out["x"] - a).max() < 1e-3, out["x"] - a
    assert out["value"] >= out["start"] and out["evaluations"] == 1 + 40 * (2 * n + 4)
    # a projection is applied to every pose evaluated: with every coordinate capped half a unit below
    # the peak, the gradient at the cap points out of the box in every coordinate, so the cap is the
    # constrained maximum (KKT), and the ascent ends on it
    b = a - 0.5
    out = coordinate_ascent(f, b - 2.0, 0.5, 40, project=lambda P, x: np.minimum(P, b))
    assert np.all(out["x"] <= b) and np.abs(out["x"] - b).max() < 1e-3
    with pytest.raises(ValueError, match="positive steps"):
        coordinate_ascent(f, x0, 0.0, 3)


def test_pf_hands_refinement_climbs_towards_the_true_pose(grasp_seq):
    """On a rendered frame of the hold (frame 90), from the true pose moved 5 mm along y, 0.1 rad
    about the palm's z and 0.3 rad of index flexion, pf-hand's refinement (its step, half the
    dynamics' noise per frame) raises the likelihood and comes back towards the truth. Measured:
    after 6 iterations (the default) the wrist is 4.2 mm off, the rotation 0.043 rad, the index
    0.15 rad (each move is at most one step, so 6 iterations cannot cover 0.3 rad); after 30,
    2.7 mm, 0.034 rad and 0.036 rad (the probe's tolerance for a finger angle is 12 degrees, 0.21
    rad; the palm's rotation and position are coupled, which a coordinate-wise ascent climbs slowly).
    Bounds: 6 iterations at most 0.9 of each offset; 30 iterations 3.5 mm, 0.05 rad, 0.06 rad."""
    from sim.dataset import Sequence
    from sim.groundtruth import palm_pose
    from trackers.catalog import get_tracker
    from trackers.hand.likelihood import fit_colour_models, frame_evidence
    from trackers.hand.refine import coordinate_ascent
    from trackers.hand.rigid_ukf import pose_vector

    s = Sequence(grasp_seq)
    gt, cams = s.groundtruth, list(s.rig.cameras)
    pf = get_tracker("pf-hand")
    skin, bg = fit_colour_models(pf.model, cams, [s.image(c, "rgb", 0) for c in s.camera_names],
                                 joints_rad=gt["hand_joints_rad"][0], world_from_hand=palm_pose(gt, 0))
    ev = frame_evidence([s.image(c, "rgb", 90) for c in s.camera_names], cams, skin=skin, background=bg)
    W, q = palm_pose(gt, 90), np.array(gt["hand_joints_rad"][90])
    s.close()
    pf.R0 = W[:3, :3]
    truth = np.r_[pose_vector(W, pf.R0), q]
    x0 = truth.copy()
    x0[1] += 0.005
    x0[5] += 0.1
    x0[11] += 0.3  # index_flexion0 (the MCP's flexion)

    def errors(iterations):
        out = coordinate_ascent(lambda P: pf._loglik(ev, P, None), x0, pf.sigma * pf.params["refine_step"], iterations,
                                pf._moved)
        assert out["value"] > out["start"]
        e = np.abs(out["x"] - truth)
        return 1e3 * np.linalg.norm(e[:3]), np.linalg.norm(e[3:6]), e[11]

    wrist, rot, index = errors(6)
    assert wrist < 0.9 * 5 and rot < 0.9 * 0.1 and index < 0.9 * 0.3, (wrist, rot, index)
    wrist, rot, index = errors(30)
    assert wrist < 3.5 and rot < 0.05 and index < 0.06, (wrist, rot, index)


def test_an_estimate_run_off_the_hand_onto_the_table_is_lost_by_its_skin(grasp_seq):
    """pf-hand's ``lost_skin_ratio`` (its own evidence: the mean skin log-ratio under the
    estimate's silhouette), with the chamfer's test out of the way (``lost_chamfer_px2`` at
    ``tau``, which no mean of truncated distances exceeds). Tracked from the true first pose, the
    first frames' ratio is above 0.5 (the hand's own pixels). Then every particle is moved 12 cm
    along the world's y, off the hand over the table (a runaway estimate; measured ratio there
    -3.0 to -3.3): with ``lost_skin_ratio=0`` the tracker reports Lost after ``lost_frames`` (3)
    frames and names the skin; without it, it goes on reporting estimates there."""
    from sim.dataset import Sequence
    from sim.harness.tracking import hand_init
    from trackers.catalog import get_tracker
    from trackers.protocol import Estimate, Lost

    s = Sequence(grasp_seq)
    got = {}
    for setting in (0.0, None):
        pf = get_tracker("pf-hand", particles=16, layers=1, refine=0, lost_chamfer_px2=100.0, lost_skin_ratio=setting)
        pf.reset(s.rig, hand_init(s.groundtruth, "first-frame-truth"))
        first = [pf.step(s.frame(i)) for i in range(3)]
        assert all(isinstance(r, Estimate) and r.info["skin_ratio"] > 0.5 for r in first), [r.info for r in first]
        shift = np.r_[0.0, 0.12, 0.0, np.zeros(23)]  # the state's position is the palm's in the world
        pf.X, pf.mean = pf.X + shift, pf.mean + shift
        pf.velocity[:] = 0
        got[setting] = [pf.step(s.frame(i)) for i in range(3, 6)]
    s.close()
    on, off = got[0.0], got[None]
    assert all(isinstance(r, Estimate) for r in on[:2]) and isinstance(on[2], Lost) and "skin" in on[2].reason, on
    assert all(isinstance(r, Estimate) and r.info["skin_ratio"] < 0 for r in off), off


def test_the_palm_localisation_covariance_is_the_spread_of_stereo_pose_fits():
    """pf-hand's localisation term (module docstring, "Covariance"): the covariance of the palm's
    6 coordinates, located from three points in two cameras to a pixel noise of variance s2,
    against an independent estimate: the spread of nonlinear least-squares pose fits (scipy) to
    the points' pixels projected by OpenCV and perturbed by that noise, over 400 draws. At
    0.5 px the problem is linear to well under a percent, so the two differ by the sample
    variance's own error (sqrt(2/400) = 7 % a diagonal element; tolerance 25 %). Depth along the
    rays is the worst-known direction (the baseline is 0.12 m at 0.6 m); points outside both
    images give nothing."""
    import cv2
    from scipy.optimize import least_squares

    from models.camera import look_at, make_stereo_rig
    from trackers.hand.pf_hand import palm_localisation_covariance
    from trackers.hand.rigid_ukf import pose_matrix

    rig = make_stereo_rig(look_at([0, -0.6, 0.3], [0, 0, 0.3]), (640, 480), 600.0, baseline_m=0.12,
                          distortion=(-0.1, 0.02, 0, 0, 0))
    cams = [rig.left, rig.right]
    spec = QuadricHand().spec
    P = np.array([np.zeros(3), spec.digit("index").base_m, spec.digit("little").base_m])
    R0 = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float)  # the palm turned towards the cameras
    x0 = np.array([0.01, 0.0, 0.31, 0.1, -0.2, 0.15])
    s2 = 0.25

    def pixels(x):
        W = pose_matrix(x, R0)
        Xw = P @ W[:3, :3].T + W[:3, 3]
        out = []
        for c in cams:
            cam_from_world = np.linalg.inv(c.world_from_cam)
            rvec = cv2.Rodrigues(cam_from_world[:3, :3])[0]
            uv = cv2.projectPoints(Xw, rvec, cam_from_world[:3, 3], c.K, c.dist)[0][:, 0]
            out.append(uv)
        return np.concatenate(out).ravel()

    cov = palm_localisation_covariance(cams, x0, R0, P, s2)
    rng = np.random.default_rng(0)
    u0 = pixels(x0)
    fits = np.array([least_squares(lambda x: pixels(x) - u, x0, xtol=1e-12, ftol=1e-12).x
                     for u in u0 + rng.normal(0, math.sqrt(s2), (400, u0.size))])
    mc = np.cov(fits.T)
    assert np.allclose(np.diag(cov), np.diag(mc), rtol=0.25, atol=0), (np.diag(cov), np.diag(mc))
    # the worst-known position direction is along the rays (the rig looks along +y)
    w, v = np.linalg.eigh(cov[:3, :3])
    assert abs(v[1, -1]) > 0.9, v[:, -1]
    # one point cannot fix six coordinates; nor can three outside both images (the palm 2 m to the side)
    with pytest.raises(ValueError, match="do not fix"):
        palm_localisation_covariance(cams, x0, R0, P[:1], s2)
    with pytest.raises(ValueError, match="do not fix"):
        palm_localisation_covariance(cams, x0 + [2.0, 0, 0, 0, 0, 0], R0, P, s2)
    # the left camera alone still fixes them (three points, six pixel coordinates), far worse in depth
    mono = palm_localisation_covariance(cams[:1], x0, R0, P, s2)
    assert mono[1, 1] > 4 * cov[1, 1]
