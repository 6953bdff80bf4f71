"""The hand trackers' automatic initialisation (``--init none``): the blob geometry against
closed forms, the epipolar pairing against projected points, and the whole search on a
rendered grasp with a skin histogram learned from another participant."""

import json

import numpy as np
import pytest
from conftest import REPO

from models.camera import look_at, make_stereo_rig
from sim import scenario
from sim.harness.scoring import score
from sim.harness.tracking import track, train_hand_skin_model
from sim.simulate import generate
from trackers.hand.autoinit import AutoInitialiser, InitialisationFailed, blob_ends, epipolar_px, largest_blobs
from trackers.hand.likelihood import HandLikelihood
from trackers.hand.model import QuadricHand


def test_blob_ends_lie_at_the_ends_of_the_major_axis():
    """An ellipse of semi-axes 80 and 20 px turned by 30 degrees: the two ends are the mean of
    the last 4 % of its pixels along the axis, which for an ellipse sits 0.93 semi-axes out
    (the centroid of the end cap, integrated numerically here); within 1.5 px (pixelation)."""
    import cv2

    mask = np.zeros((300, 400), np.uint8)
    cv2.ellipse(mask, (200, 150), (80, 20), 30, 0, 360, 1, -1)
    ends = blob_ends(mask > 0)
    # the cap's centroid along the axis, from the area share of an ellipse beyond x: numerically
    x = np.linspace(-1, 1, 200001)
    w = np.sqrt(1 - x ** 2)
    cdf = np.cumsum(w) / w.sum()
    cap = x[cdf >= 0.96]
    d = 80 * float((cap * w[cdf >= 0.96]).sum() / w[cdf >= 0.96].sum())
    axis = np.array([np.cos(np.radians(30)), np.sin(np.radians(30))])
    expect = np.array([[200, 150] - d * axis, [200, 150] + d * axis])
    if np.linalg.norm(ends[0] - expect[0]) > np.linalg.norm(ends[0] - expect[1]):
        expect = expect[::-1]
    np.testing.assert_allclose(ends, expect, atol=1.5)


def test_the_largest_blobs_come_first():
    prob = np.zeros((100, 100), np.float32)
    prob[10:20, 10:20] = 0.9  # 100 px
    prob[40:80, 40:60] = 0.9  # 800 px
    prob[90:95, 0:5] = 0.9  # 25 px: under min_area
    big, small = largest_blobs(prob, 3, min_area=50)
    assert big.sum() == 800 and big[50, 50] and small.sum() == 100
    assert largest_blobs(np.zeros((50, 50), np.float32), 2) == []


def test_the_epipolar_distance_is_zero_for_one_point_seen_twice():
    rig = make_stereo_rig(look_at((-0.95, 0, 1.3), (0, 0.05, 0.82)), (640, 480), 800.0, baseline_m=0.2, toe_in_deg=6.0)
    X = np.array([[0.0, 0.05, 0.85], [0.1, -0.1, 0.8]])
    uvl, _ = rig.left.project(X)
    uvr, _ = rig.right.project(X)
    np.testing.assert_allclose(epipolar_px(rig, uvl, uvr), 0, atol=1e-6)
    # 10 px across the (nearly horizontal) epipolar lines: 10 px off them, to the lines' slope
    np.testing.assert_allclose(epipolar_px(rig, uvl, uvr + [0.0, 10.0]), 10, atol=0.3)


@pytest.fixture(scope="module")
def two_grasps(tmp_path_factory):
    """Half a second of the study's cylinder grasp with the model's hand: participant 1 (the
    tracked one), and in one folder participants 2 and 4 (the skin histogram's training
    sequences: a lighter and a darker tone than participant 1's, whose tone is never seen)."""
    base = tmp_path_factory.mktemp("autoinit")
    out = {}
    for k in (1, 2, 4):
        scn = scenario.load(REPO / "scenarios/grasp/cylinder_cylindrical.yaml",
                            overrides=["subject.hand_appearance=model", f"subject.participant={k}", "duration_s=0.5"])
        out[k] = generate(scn, (base / "train" if k > 1 else base) / f"p{k}", log=lambda s: None)
    out["train"] = base / "train"
    return out


def test_init_none_finds_the_hand_within_the_goal(two_grasps, tmp_path):
    """``ukf-hand --init none`` with a skin table of other participants: its first estimate
    (frame 0) is within the issue's goal, 20 mm (palm) and 15 degrees (measured: 5 mm and 8
    degrees; before the symmetric ranking and the compass search along the cameras' rays the
    hand came out turned over, 178 degrees off, and then 26 mm off in depth), the results
    record the initialisation and its time, and tracking goes on from it."""
    res = track("ukf-hand", two_grasps[1], tmp_path / "r.json", init="none", train=two_grasps["train"])
    doc = json.loads(res.read_text())
    assert doc["frames"][0]["frame"] == 0 and "initialisation" in doc["frames"][0]["info"]
    assert doc["frames"][0]["info"]["initialisation"]["best_reverse_chamfer_px2"] > 0
    assert doc["train_sequence"] == str(two_grasps["train"].resolve())
    s = score(res, tmp_path / "s")
    assert s["init_frame"] == 0
    assert s["init_palm_error_mm"] < 20 and s["init_rotation_error_deg"] < 15, s
    assert s["init_within_goal"] == 1.0
    assert s["init_time_s"] > 0 and s["frames"] == 15


def _start_frame(seq_dir):
    from sim.dataset import Sequence
    from sim.groundtruth import palm_pose
    from trackers.hand.likelihood import grey_image
    from trackers.observation.chamfer import edge_map

    seq = Sequence(seq_dir)
    gt = seq.groundtruth
    cams = list(seq.rig.cameras)
    edges = [edge_map(grey_image(seq.image(c, "rgb", 0))) for c in seq.camera_names]
    W, q = palm_pose(gt, 0), gt["hand_joints_rad"][0].copy()
    seq.close()
    return cams, edges, W, q


def _turned_over(W):
    """The hand turned half a turn about its long axis (x), through the palm's middle."""
    R = np.diag([1.0, -1.0, -1.0])
    T = W.copy()
    T[:3, :3] = W[:3, :3] @ R
    c = np.array([0.045, 0.0, 0.0])
    T[:3, 3] += (W[:3, :3] - T[:3, :3]) @ c
    return T


def test_the_reverse_chamfer_is_the_brute_force_mean_distance(two_grasps):
    """:func:`reverse_chamfer` against a direct computation: every edge pixel inside the
    dilated union of the poses' silhouettes (:func:`silhouette_mask`), its distance to the
    nearest rounded visible outline sample by a k-d tree, squared and truncated, averaged. The
    distance transform is exact (OpenCV's precise mask) up to float32: 1e-4 px^2."""
    import cv2
    from scipy.spatial import cKDTree

    from trackers.hand.autoinit import reverse_chamfer
    from trackers.hand.outline import hand_outline, silhouette_mask

    cams, edges, W, q = _start_frame(two_grasps[1])
    model = QuadricHand()
    Ws, qs = np.stack([W, _turned_over(W)]), np.stack([q, q])
    got = reverse_chamfer(model, cams, edges, Ws, qs, tau_px2=100.0, dilate_px=2)
    for c, (cam, E) in enumerate(zip(cams, edges)):
        region = np.zeros(E.shape, np.uint8)
        for k in range(2):
            region |= silhouette_mask(model, cam, qs[k], world_from_hand=Ws[k]).astype(np.uint8)
        region = cv2.dilate(region, np.ones((5, 5), np.uint8)) > 0
        pix = np.argwhere(E & region)[:, ::-1].astype(float)  # (u, v)
        assert len(pix) > 100
        for k in range(2):
            o = hand_outline(model, cam, qs[k], world_from_hand=Ws[k])
            samples = np.unique(np.rint(o.uv_px[0][o.visible[0]]), axis=0)
            d, _ = cKDTree(samples).query(pix)
            np.testing.assert_allclose(got[k, c], np.minimum(d ** 2, 100.0).mean(), atol=1e-4)


def test_the_true_hand_explains_the_image_edges_better_than_the_hand_turned_over(two_grasps):
    """On the study's start pose the palm faces the cameras with the thumb in front of it: the
    hand turned over hides the thumb behind the palm and leaves the thumb's edges in the image
    unexplained, so its reverse chamfer is higher in both cameras (measured: 5.0 against 17.3 and
    14.9 px^2;
    the forward likelihood alone preferred the turned hand here, trackers/hand/autoinit.py)."""
    from trackers.hand.autoinit import reverse_chamfer

    cams, edges, W, q = _start_frame(two_grasps[1])
    got = reverse_chamfer(QuadricHand(), cams, edges, np.stack([W, _turned_over(W)]), np.stack([q, q]),
                          tau_px2=100.0, dilate_px=2)
    assert (got[0] + 5.0 < got[1]).all(), got  # a margin of half the measured difference


def test_polish_directions_follow_the_cameras_rays():
    """Moving a point along the first direction keeps its pixel in the left camera and moves
    it in the right one (and the second the other way round); the last two are the left
    camera's image axes, orthogonal to its optical axis. All unit vectors."""
    from trackers.hand.autoinit import polish_directions

    rig = make_stereo_rig(look_at((-0.95, 0, 1.3), (0, 0.05, 0.82)), (640, 480), 800.0, baseline_m=0.2, toe_in_deg=6.0)
    X = np.array([0.05, 0.02, 0.86])
    D = polish_directions(list(rig.cameras), X)
    np.testing.assert_allclose(np.linalg.norm(D, axis=1), 1.0, atol=1e-12)
    px = lambda cam, x: cam.project(x[None])[0][0]  # noqa: E731
    for k, (same, other) in enumerate(((rig.left, rig.right), (rig.right, rig.left))):
        a, b = X + 0.03 * D[k], X - 0.03 * D[k]
        np.testing.assert_allclose(px(same, a), px(same, b), atol=1e-9)
        assert np.linalg.norm(px(other, a) - px(other, b)) > 5.0  # 6 cm in depth: px of disparity
    np.testing.assert_allclose(D[2:] @ rig.left.cam_from_world[2, :3], 0.0, atol=1e-12)


def test_init_none_refuses_its_own_sequence_as_training(two_grasps, tmp_path):
    with pytest.raises(ValueError, match="must not be the sequence tracked"):
        track("ukf-hand", two_grasps[1], tmp_path / "r.json", init="none", train=two_grasps[1])
    with pytest.raises(ValueError, match="must not be the sequence tracked"):  # nor inside a training folder
        track("ukf-hand", two_grasps[1], tmp_path / "r.json", init="none", train=two_grasps[1].parent)
    assert not (tmp_path / "r.json").exists()


def test_no_skin_in_view_is_a_failed_initialisation(two_grasps):
    """A frame without the hand (grey images): no blob, so no hypothesis, and the tracker
    reports Lost until the hand appears."""
    from sim.dataset import Sequence
    from trackers.catalog import get_tracker
    from trackers.protocol import Lost

    skin = train_hand_skin_model(two_grasps["train"])
    seq = Sequence(two_grasps[1])
    grey = [np.full((480, 640, 3), 128, np.uint8)] * 2
    auto = AutoInitialiser(HandLikelihood(QuadricHand()), skin)
    with pytest.raises(InitialisationFailed, match="no skin blob"):
        auto.init(seq.rig, grey, np.random.default_rng(0))
    pf = get_tracker("pf-hand")
    pf.reset(seq.rig, {"skin_model": skin})

    class F:
        index, time_s, rig = 0, 0.0, None
        images = {"left": grey[0], "right": grey[1]}

    r = pf.step(F())
    assert isinstance(r, Lost) and r.reason.startswith("initialising")
    seq.close()


def test_the_size_step_finds_a_smaller_hand_and_its_depth(two_grasps):
    """Step 8 on participant 2's start frame (a hand 0.92 times the tracker's): the nominal hand
    polished from the true pose settles off in depth (measured: 37 mm); refitted over the sizes
    it comes out smaller (measured: 0.88) and nearer the true wrist (measured: 11 mm). Asserted:
    a size below 1 (the grid's step is 0.04) and at most half the nominal fit's error. The
    reverse chamfer of a list of hands, each pose's outline computed alone (step 8's path), is
    the single hand's with its outlines in one batch (step 6's), exactly."""
    from sim.dataset import Sequence
    from trackers.hand.autoinit import reverse_chamfer

    seq_dir = next(two_grasps["train"].glob("p2"))
    cams, edges, W, q = _start_frame(seq_dir)
    seq = Sequence(seq_dir)
    images = [seq.image(c, "rgb", 0) for c in seq.camera_names]
    auto = AutoInitialiser(HandLikelihood(QuadricHand()), train_hand_skin_model(two_grasps["train"]))
    ev = auto.evidence(seq.rig, images, auto.locate(seq.rig, images)[0])
    Wn, qn, lln = auto._polish(ev, W, q)
    scale, Ws, qs, lls = auto._size(seq.rig, edges, ev, Wn, qn, lln)
    nominal_mm = 1000 * np.linalg.norm(Wn[:3, 3] - W[:3, 3])
    sized_mm = 1000 * np.linalg.norm(Ws[:3, 3] - W[:3, 3])
    print(f"nominal {nominal_mm:.1f} mm, size {scale} {sized_mm:.1f} mm")
    assert scale < 1.0 and sized_mm <= 0.5 * nominal_mm, (scale, nominal_mm, sized_mm)
    model = QuadricHand()
    Ws2, qs2 = np.stack([Wn, Ws]), np.stack([qn, qs])
    np.testing.assert_array_equal(reverse_chamfer([model, model], cams, edges, Ws2, qs2, tau_px2=100.0, dilate_px=2),
                                  reverse_chamfer(model, cams, edges, Ws2, qs2, tau_px2=100.0, dilate_px=2))
    seq.close()


def test_init_none_goes_on_with_the_size_found(two_grasps, tmp_path):
    """``ukf-hand --init none`` on participant 2 (0.92 times the tracker's hand; skin learned
    from participant 1): the first estimate reports the size found as its ``info.shape``
    (below 1), the scores set it beside the true 0.92 and take the keypoints through it; with
    ``init_size=false`` the tracker keeps its nominal hand and reports no shape; ``pf-hand``
    reports it once, on the estimate that found the hand."""
    seq = next(two_grasps["train"].glob("p2"))
    res = track("ukf-hand", seq, tmp_path / "r.json", init="none", train=two_grasps[1])
    first = json.loads(res.read_text())["frames"][0]["info"]
    assert first["shape"]["scale"] == first["initialisation"]["scale"] < 1.0, first["shape"]
    s = score(res, tmp_path / "s")
    assert s["shape_scale"] == first["shape"]["scale"] and s["shape_scale_true"] == 0.92
    res = track("ukf-hand", seq, tmp_path / "r2.json", init="none", train=two_grasps[1], params={"init_size": False})
    assert "shape" not in json.loads(res.read_text())["frames"][0]["info"]
    assert "shape_scale" not in score(res, tmp_path / "s2")
    res = track("pf-hand", seq, tmp_path / "r3.json", init="none", train=two_grasps[1])  # the same in pf-hand,
    frames = json.loads(res.read_text())["frames"]  # on the very estimate that found the hand
    assert frames[0]["info"]["shape"]["scale"] == frames[0]["info"]["initialisation"]["scale"] < 1.0
    assert sum("shape" in (f.get("info") or {}) for f in frames) == 1
