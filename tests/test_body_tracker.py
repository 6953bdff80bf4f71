"""The ICRA'09 body tracker (trackers/body/): the mass-spring model keeps its bones and its
constraints, each filter recovers a limb on a synthetic image with a known answer, the head's
stereo depth matches a known disparity, and the body scores split a known error into its
lateral and depth parts."""

import cv2
import numpy as np
import pytest

from models.camera import look_at, make_stereo_rig
from sim.harness.body_metrics import LIMB_LOST_FRAMES, body_scores
from trackers.body import head as hd
from trackers.body import measurement as ms
from trackers.body import model as mdl
from trackers.body.limbs import LimbFilter


@pytest.fixture(scope="module")
def body():
    return mdl.body_model(1.75)


def _stance(body):
    return mdl.placed_stance(body, [0.0, 0.0, mdl.HEAD_HEIGHT_H * 1.75], [1.0, 0.0])


def _bone_errors(body, X):
    d = np.linalg.norm(X[..., body.springs[:, 1], :] - X[..., body.springs[:, 0], :], axis=-1)
    return np.abs(d - body.rest) / body.rest


def test_relaxed_stance_hangs_still(body):
    # the stance is the model's rest state: hung from the head under gravity the trunk and the
    # legs sag by millimetres; the arms, hanging STANCE_ABDUCTION_DEG out, are pendulums about
    # the shoulders (no spring of the paper's 24 holds an angle), so gravity swings them in,
    # never outward and never into the torso
    X = _stance(body)
    Y, Yp = X.copy(), X.copy()
    for _ in range(60):
        Y, Yp = mdl.simulate(body, Y, Yp, body.inv_mass, 1 / 30, steps=2)
    arms = [mdl.P[f"{j}_{s}"] for j in ("elbow", "wrist") for s in ("left", "right")]
    rest = [k for k in range(16) if k not in arms]
    assert np.abs(Y[rest] - X[rest]).max() < 0.01  # 1 cm: the springs' stretch under the body's own weight
    assert np.allclose(Y[mdl.HEAD], X[mdl.HEAD])  # the head's mass is infinite
    assert np.all(np.abs(Y[arms, 1]) <= np.abs(X[arms, 1]) + 1e-3)
    w = [mdl.P["wrist_left"], mdl.P["wrist_right"]]
    assert np.all(np.abs(Y[w, 1]) >= body.torso_radius)


def test_springs_and_constraints_after_random_kicks(body):
    rng = np.random.default_rng(3)
    X0 = _stance(body)
    for trial in range(20):
        X = X0 + rng.normal(0, 0.15, X0.shape)
        X[mdl.HEAD] = X0[mdl.HEAD]
        Xp = X.copy()
        for _ in range(30):
            X, Xp = mdl.simulate(body, X, Xp, body.inv_mass, 1 / 30, steps=3)
        # bones within 3 % of their length: the springs are stiff but Gauss-Seidel with
        # competing constraints does not meet every one exactly
        assert _bone_errors(body, X).max() < 0.03, trial
        s = mdl.P
        for k, (a, b, c) in enumerate(mdl.LIMBS.values()):  # elbows <= 145, knees <= 140 degrees
            assert np.linalg.norm(X[c] - X[a]) > body.min_bend[k] - 0.01
        lat = X[s["hip_left"]] - X[s["hip_right"]]
        lat /= np.linalg.norm(lat)
        for side, sign in (("left", 1), ("right", -1)):  # leg separation (5 mm: iteration residue)
            for q in ("knee", "ankle"):
                assert sign * (X[s[f"{q}_{side}"]] - X[mdl.PELVIS]) @ lat > body.leg_margin - 0.005
        assert (X[:, 2] >= -1e-9).all()  # the floor
        # knees bend backwards: the ankle is not in front of the thigh's line
        up = X[mdl.WAIST] - X[mdl.PELVIS]
        fwd = np.cross(lat, up - (up @ lat) * lat)
        fwd /= np.linalg.norm(fwd)
        for side in ("left", "right"):
            t = X[s[f"knee_{side}"]] - X[s[f"hip_{side}"]]
            t /= np.linalg.norm(t)
            n = np.cross(t, lat)
            assert (X[s[f"ankle_{side}"]] - X[s[f"knee_{side}"]]) @ n / np.linalg.norm(n) < 0.01


def test_self_collision_pushes_the_wrist_out_of_the_torso(body):
    X = _stance(body)
    w = mdl.P["wrist_left"]
    X[w] = 0.5 * (X[mdl.NECK] + X[mdl.WAIST])  # inside the torso
    inv = np.zeros(16)
    inv[w] = 1.0
    mdl.solve(body, X, inv, iterations=1)
    axis = X[mdl.PELVIS] - X[mdl.NECK]
    off = X[w] - X[mdl.NECK]
    radial = np.linalg.norm(off - (off @ axis) / (axis @ axis) * axis)
    assert radial >= body.torso_radius + body.limb_radius[0] - 1e-6


def _segment_distance(p1, q1, p2, q2, n=401):
    """The two segments' distance, by dense sampling (independent of the solver's closed form)."""
    t = np.linspace(0, 1, n)[:, None]
    A, B = p1 + t * (q1 - p1), p2 + t * (q2 - p2)
    return float(np.linalg.norm(A[:, None] - B[None], axis=-1).min())


def test_forearms_keep_their_radii_apart(body):
    """Arms folded so that the two forearms pass through each other in front of the chest: after
    the solve they are at least their two radii apart (2 mm: what the competing constraints'
    iterations leave), the bones keep their lengths (3 %, as above), and the forearms of the
    relaxed stance, far apart, are not moved by it."""
    X = _stance(body)
    s = mdl.P
    fore = body.limb_lengths[0, 1]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        e = X[s[f"shoulder_{side}"]] + [0.0, 0.0, -body.limb_lengths[0, 0]]
        X[s[f"elbow_{side}"]] = e + [0.12, 0.0, 0.0]
        d = np.array([0.5, -sign * 1.0, 0.0])
        X[s[f"wrist_{side}"]] = X[s[f"elbow_{side}"]] + fore * d / np.linalg.norm(d)
    pts = [X[s[k]] for k in ("elbow_left", "wrist_left", "elbow_right", "wrist_right")]
    assert _segment_distance(*pts) < 0.01  # they cross
    Y = mdl.solve(body, X.copy(), body.inv_mass)
    gap = body.limb_radius[0] + body.limb_radius[1]
    assert _segment_distance(*[Y[s[k]] for k in ("elbow_left", "wrist_left", "elbow_right", "wrist_right")]) > gap - 0.002
    assert _bone_errors(body, Y).max() < 0.03
    # only the left arm free (a particle's projection): the right forearm stays, the left one moves off it
    inv = np.zeros(16)
    inv[[s["elbow_left"], s["wrist_left"]]] = 1.0
    Y = mdl.solve(body, X.copy(), inv)
    assert np.allclose(Y[[s["elbow_right"], s["wrist_right"]]], X[[s["elbow_right"], s["wrist_right"]]])
    assert _segment_distance(*[Y[s[k]] for k in ("elbow_left", "wrist_left", "elbow_right", "wrist_right")]) > gap - 0.002
    X0 = _stance(body)
    assert _segment_distance(*[X0[s[k]] for k in ("elbow_left", "wrist_left", "elbow_right", "wrist_right")]) > 2 * gap
    # forearms that meet exactly (their closest points coincide) are pushed apart too, along
    # the normal of both; the kernel alone, one pass, both arms' other points fixed
    c = X0[mdl.NECK] + [0.25, 0.0, -0.35]
    Xm = X0.copy()[None]
    Xm[0, [s["elbow_left"], s["wrist_left"]]] = c + [0, 0.12, -0.05], c + [0, -0.12, 0.05]
    Xm[0, [s["elbow_right"], s["wrist_right"]]] = c + [0, -0.12, -0.05], c + [0, 0.12, 0.05]
    pts = [Xm[0, s[k]] for k in ("elbow_left", "wrist_left", "elbow_right", "wrist_right")]
    assert _segment_distance(*pts) < 1e-9
    w = np.zeros((1, 16))
    w[0, [s["elbow_left"], s["wrist_left"]]] = 1.0
    mdl._segments_apart(Xm, w, 0, s["elbow_left"], s["wrist_left"], s["elbow_right"], s["wrist_right"], gap, 0.0, 1.0, 0.0)
    assert _segment_distance(*[Xm[0, s[k]] for k in ("elbow_left", "wrist_left", "elbow_right", "wrist_right")]) \
        == pytest.approx(gap, abs=1e-4)


def test_batched_solve_equals_one_by_one(body):
    rng = np.random.default_rng(0)
    X = _stance(body)[None] + rng.normal(0, 0.05, (5, 16, 3))
    batch = mdl.solve(body, X.copy(), body.inv_mass)
    for n in range(5):
        assert np.allclose(batch[n], mdl.solve(body, X[n].copy(), body.inv_mass))


def test_filter_mass_is_heavier_when_confident():
    m = mdl.filter_mass([0.0, 0.02, 0.2])
    assert m[0] == pytest.approx(mdl.M_BASE + mdl.M_VAR) and m[0] > m[1] > m[2] > mdl.M_BASE


def _scene_rig():
    # a pinhole stereo head 2.5 m in front of the person, looking at the body's middle
    T = look_at([2.5, 0.0, 1.3], [0.0, 0.0, 1.1])
    return make_stereo_rig(T, (320, 240), 270.0, baseline_m=0.09)


def _draw(img, rig, a, b, r, colour):
    """Paint a limb cylinder's quadrilateral with OpenCV's own projection (not the tracker's)."""
    cam = rig.left
    rvec, tvec = cam.rvec_tvec()
    uv, _ = cv2.projectPoints(np.array([a, b], float), rvec, tvec, cam.K, cam.dist)
    uv = uv.reshape(2, 2)
    za, zb = cam.to_cam(np.array([a, b]))[:, 2]
    d = uv[1] - uv[0]
    n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    ra, rb = cam.K[0, 0] * r / za, cam.K[0, 0] * r / zb
    quad = np.array([uv[0] + ra * n, uv[1] + rb * n, uv[1] - rb * n, uv[0] - ra * n])
    cv2.fillConvexPoly(img, np.round(quad * 16).astype(np.int32), colour, shift=4, lineType=cv2.LINE_AA)


N_FRAMES = 30  # from the hanging arm: the wrist travels 0.6 m, a few cm per frame


def _raised_arm_scene(body, hand_rgb=None):
    """The left arm raised sideways by 60 degrees, the elbow bent so the forearm points up, drawn
    blue as the cylinder model has it (the forearm's cylinder runs on past the wrist over the
    hand; with ``hand_rgb`` that part is painted the hand's colour) on a grey wall; the colour
    model knows the arm's blue and the wall. Returns (rig, pair, T, X the stance, truth (3, 3) of
    the arm, rectified left image, edge image, colours, an empty occlusion grid)."""
    rig = _scene_rig()
    pair = ms.RectifiedPair(rig)
    T = pair.rect_from_world(rig)
    X = _stance(body)
    truth = X.copy()
    a, b, c = mdl.LIMBS["arm_left"]
    L1, L2 = body.limb_lengths[0]
    up_side = np.array([0.0, np.sin(np.radians(60)), -np.cos(np.radians(60))])
    truth[b] = truth[a] + L1 * up_side
    truth[c] = truth[b] + L2 * np.array([0.0, 0.3, 0.954])
    blue = (60, 80, 200)
    img = np.full((240, 320, 3), 200, np.uint8)
    far = mdl.extended(body, "arm_left", truth[[a, b, c]])[2]
    _draw(img, rig, truth[a], truth[b], body.radii["upper_arm_left"], blue)
    _draw(img, rig, truth[b], far, body.radii["forearm_left"], blue)
    if hand_rgb is not None:
        _draw(img, rig, truth[c], far, body.radii["forearm_left"], hand_rgb)
    left, _ = pair.rectify({"left": img, "right": img}, ["left", "right"])
    E = ms.edge_image(ms.grey(left), None)
    colours = ms.ColourModel(["upper_arm_left", "forearm_left"])
    for cyl in colours.cylinders:
        colours.ref[cyl][:] = blue
    colours.background_level(np.full((240, 320, 3), 200, np.uint8), np.random.default_rng(0))
    Z = np.full((60, 80), np.inf, np.float32)  # nothing in front
    return rig, pair, T, X, truth[[a, b, c]], left, E, colours, Z


def test_limb_filter_recovers_a_raised_arm(body):
    rig, pair, T, X, truth, left, E, colours, Z = _raised_arm_scene(body)
    f = LimbFilter("arm_left", body, np.random.default_rng(1))
    f.start(X)  # from the hanging arm
    state = X.copy()
    for _ in range(N_FRAMES):
        f.predict(state, state, rig.left.center_m, lambda p: np.ones(p.shape[:2]))
        mean, _ = f.weigh(state, lambda p: f.loglik(pair, T, E, left.astype(np.float32), colours, Z, float(E.mean()), p),
                          layers=3)
    uv_est, _ = pair.project(T, mean)
    uv_true, _ = pair.project(T, truth)
    err = np.linalg.norm(uv_est - uv_true, axis=1)
    # within 4 px (the arm is 9 px wide here; the 200 particles' spread is about 2 px)
    assert err.max() < 4.0, err


def test_hand_depth_term_is_a_huber_loss_on_the_hands_depth(body):
    """With a hand-depth observation an arm's log-likelihood is the image evidence less a Huber
    loss of (hand depth - observed) / sigma (quadratic to DEPTH_HUBER, linear beyond), the hand
    half-way from the wrist to the end of the extended forearm, its depth in the rectified
    camera computed here by hand."""
    from trackers.body.limbs import DEPTH_HUBER

    rig = _scene_rig()
    pair = ms.RectifiedPair(rig)
    T = pair.rect_from_world(rig)
    X = _stance(body)
    f = LimbFilter("arm_left", body, np.random.default_rng(0), particles=3)
    f.start(X)
    E = np.zeros((240, 320), np.float32)
    img = np.zeros((240, 320, 3), np.float32)
    colours = ms.ColourModel(["upper_arm_left", "forearm_left"])
    colours.background_level(np.full((240, 320, 3), 200, np.uint8), np.random.default_rng(0))
    Z = np.full((60, 80), np.inf, np.float32)
    parts = f.particles.copy()
    ll0, _ = f.loglik(pair, T, E, img, colours, Z, 0.0, parts)
    a, b, c = mdl.LIMBS["arm_left"]
    hand = 0.5 * (X[c] + mdl.extended(body, "arm_left", X[[a, b, c]])[2])
    z_hand = (T[:3, :3] @ hand + T[:3, 3])[2]
    sigma = 0.1
    for offset in (0.0, 0.2, 0.9):  # residuals 0, 2 and 9 sigma from the stance's own hand
        f.depth_obs = (z_hand + offset, sigma)
        ll, _ = f.loglik(pair, T, E, img, colours, Z, 0.0, parts)
        ext = mdl.extended(body, "arm_left", parts)
        zp = (0.5 * (parts[:, 2] + ext[:, 2])) @ T[2, :3] + T[2, 3]
        r = np.abs(zp - (z_hand + offset)) / sigma
        huber = np.where(r < DEPTH_HUBER, 0.5 * r * r, DEPTH_HUBER * r - 0.5 * DEPTH_HUBER ** 2)
        assert np.allclose(ll0 - ll, huber, atol=1e-9)
    assert r.min() > DEPTH_HUBER  # the last offset is in the linear part


def test_occlusion_grid_hides_a_limb_behind_the_torso(body):
    rig = _scene_rig()
    pair = ms.RectifiedPair(rig)
    T = pair.rect_from_world(rig)
    X = _stance(body)
    torso = ms.parts_camera(X, T, np.array([[mdl.NECK, mdl.WAIST]]), np.array([body.torso_radius]))
    Z = ms.zbuffer(torso, pair)
    # an arm straight behind the torso (0.3 m further from the camera) is hidden; in front it is seen
    img = np.zeros((240, 320, 3), np.float32)
    E = np.zeros((240, 320), np.float32)
    ref = np.zeros((2, ms.RINGS, 3), np.float32)
    for dx, hidden in ((-0.3, True), (0.3, False)):
        pts = np.array([X[mdl.NECK] + [dx, 0, 0], X[mdl.NECK] + [dx, 0, -0.15], X[mdl.WAIST] + [dx, 0, 0.05]])
        vis = ms.limb_scores(pair, T, pts[None], [0.03, 0.03], E, img, ref, Z, 0.0, np.zeros(2))[0, 2]
        assert (vis < 0.1) if hidden else (vis > 0.9)


def test_arm_edge_samples_end_at_the_wrist_without_hand_edges(body):
    """With ``hand_edges`` off an arm's edge samples stop at the wrist: on an edge image that is
    1 above the wrist's image row and 0 below it (a hanging arm), the arm's edge evidence is
    what it is on an image of edges everywhere; with them on, the samples past the wrist (over
    the hand) count 0 and the evidence drops by their share. Legs keep theirs."""
    from trackers.body.limbs import edge_end_at_wrist

    rig = _scene_rig()
    pair = ms.RectifiedPair(rig)
    T = pair.rect_from_world(rig)
    X = _stance(body)
    idx = list(mdl.LIMBS["arm_left"])
    L1, L2 = body.limb_lengths[0]
    arm = X[idx].copy()  # straight down from the shoulder (the stance's arm hangs a little out)
    arm[1], arm[2] = arm[0] - [0, 0, L1], arm[0] - [0, 0, L1 + L2]
    pts = mdl.extended(body, "arm_left", arm)[None]
    (_, v_wrist), = pair.project(T, arm[2:])[0]
    v_elbow = pair.project(T, arm[1:2])[0][0, 1]
    E = np.zeros((240, 320), np.float32)
    E[: int(np.floor(v_wrist)) - 1] = 1.0  # edges down to just above the wrist
    ones = np.ones_like(E)
    img = np.zeros((240, 320, 3), np.float32)
    ref = np.zeros((2, ms.RINGS, 3), np.float32)
    Z = np.full((60, 80), np.inf, np.float32)
    f_off = LimbFilter("arm_left", body, np.random.default_rng(0), hand_edges=False)
    f_on = LimbFilter("arm_left", body, np.random.default_rng(0))
    w = edge_end_at_wrist(body, "arm_left")
    assert f_on.edge_end == 1.0 and f_off.edge_end == w
    L2, ext = body.limb_lengths[0, 1], body.end_extension[0]
    assert w == pytest.approx(L2 / (L2 + ext)) and 0.4 < w < 0.8
    assert LimbFilter("leg_left", body, np.random.default_rng(0), hand_edges=False).edge_end == 1.0

    def edge(E_img, end):
        return ms.limb_scores(pair, T, pts, f_on.radii, E_img, img, ref, Z, 0.0, np.zeros(2), 1.0, (0.0, 0.0), end)[0, 0]

    assert v_elbow < v_wrist
    assert edge(E, w) == pytest.approx(edge(ones, w), rel=1e-6)
    # with the hand's samples: those of the distal cylinder at t >= w are off the edges
    t = (np.arange(ms.EDGE_SAMPLES) + 0.5) / ms.EDGE_SAMPLES
    past = np.mean(t > w + 0.05)  # (the row test above leaves a pixel's margin at the wrist)
    assert edge(E, 1.0) < edge(ones, 1.0) * (1 - 0.5 * past + 0.01)
    with pytest.raises(ValueError, match="edge_end"):
        edge(E, 0.0)


def test_stereo_depth_of_a_known_disparity():
    rig = _scene_rig()
    pair = ms.RectifiedPair(rig)
    rng = np.random.default_rng(0)
    tex = cv2.GaussianBlur(rng.integers(0, 255, (240, 320, 3)).astype(np.uint8), (0, 0), 1.5)
    d = 12.0
    M = np.float32([[1, 0, -d], [0, 1, 0]])
    right = cv2.warpAffine(tex, M, (320, 240), borderMode=cv2.BORDER_REFLECT)
    z = hd.stereo_depth(pair, tex, right, (160.0, 120.0), 15.0)
    assert z == pytest.approx(pair.baseline_px / d, rel=0.02)  # sub-pixel: 0.2 px of 12


def test_disparity_map_of_a_textured_plane_at_a_known_disparity():
    """A random texture shifted by d px between the rectified views (a fronto-parallel plane at
    depth baseline_px / d): the semi-global matcher's map, at half resolution, finds nearly every
    pixel, exact at an integer disparity of the half-resolution images and within 0.75 px
    (full-resolution pixels) on 90 % of them otherwise: its sub-pixel estimate is drawn toward
    whole pixels at half resolution (pixel locking; 12.5 px reads 12.1, 12.75 reads 12.25),
    which is why the cue's deviation STEREO_SIGMA_PX is 0.5 px."""
    rig = _scene_rig()
    pair = ms.RectifiedPair(rig)
    rng = np.random.default_rng(2)
    tex = cv2.GaussianBlur(rng.integers(0, 255, (240, 320)).astype(np.uint8), (0, 0), 1.0).astype(np.float32)
    for d in (12.0, 12.5, 12.75, 15.0):
        right = cv2.warpAffine(tex, np.float32([[1, 0, -d], [0, 1, 0]]), (320, 240), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REFLECT)
        D = ms.disparity_map(tex, right, pair)
        assert D.shape == (120, 160)
        inner = D[10:-10, 40:-10]  # the matcher cannot match the left border's first numDisparities columns
        found = inner[inner > 0]
        assert found.size > 0.8 * inner.size
        if d % 2 == 0:
            assert np.median(found) == d
        assert np.mean(np.abs(found - d) <= 0.75) > 0.9, (d, np.percentile(np.abs(found - d), [50, 90]))


def test_limb_stereo_loss_is_a_huber_loss_of_the_disparity(body):
    """Against a disparity map that is a constant d0 everywhere, an arm whose cylinders' facing
    surfaces lie at depths z gives the mean over its samples of the Huber loss of
    (baseline_px / z - d0) / STEREO_SIGMA_PX, computed here from the sample points by hand,
    capped at STEREO_BEHIND_CAP where d0 puts the surface more than STEREO_BEHIND_M behind; the
    samples behind the occlusion grid do not count, and with none left the loss is 0."""
    rig = _scene_rig()
    pair = ms.RectifiedPair(rig)
    T = pair.rect_from_world(rig)
    X = _stance(body)
    a, b, c = mdl.LIMBS["arm_left"]
    pts = mdl.extended(body, "arm_left", X[[a, b, c]])[None]
    radii = np.array([body.radii[k] for k in mdl.LIMB_CYLINDERS["arm_left"]])
    pc = pts[0] @ T[:3, :3].T + T[:3, 3]
    t = (np.arange(ms.STEREO_SAMPLES) + 0.5) / ms.STEREO_SAMPLES
    zf = np.concatenate([pc[k, 2] + t * (pc[k + 1, 2] - pc[k, 2]) - radii[k] for k in range(2)])
    Z = np.full((60, 80), np.inf, np.float32)
    pred = pair.baseline_px / zf
    for d0 in (np.mean(pred), np.mean(pred) + 0.6, np.mean(pred) - 0.6, 3.0, pred.max() + 10.0):
        D = np.full((120, 160), d0, np.float32)
        loss, n = ms.limb_stereo_loss(pair, T, pts, radii, D, Z, pair.size)[0]
        r = np.abs(pred - d0) / ms.STEREO_SIGMA_PX
        h = np.where(r < ms.STEREO_HUBER, 0.5 * r * r, ms.STEREO_HUBER * r - 0.5 * ms.STEREO_HUBER ** 2)
        # a map reading a surface far behind the limb (the background seen past it): capped
        h = np.where(pair.baseline_px / d0 - zf > ms.STEREO_BEHIND_M, np.minimum(h, ms.STEREO_BEHIND_CAP), h)
        assert n == 2 * ms.STEREO_SAMPLES and loss == pytest.approx(h.mean(), rel=1e-4)
        if d0 == 3.0:  # far behind every sample (the wall seen past a thin limb): the cap alone
            assert loss == pytest.approx(ms.STEREO_BEHIND_CAP)
        if d0 == np.mean(pred) - 0.6:  # a little behind (the limb itself): the full loss, not capped
            assert loss > 0 and not (pair.baseline_px / d0 - zf > ms.STEREO_BEHIND_M).any()
    assert r.min() > ms.STEREO_HUBER and loss > 5 * ms.STEREO_BEHIND_CAP  # far in front: the linear part, uncapped
    hidden = np.zeros((60, 80), np.float32)  # a surface at depth 0 in front of everything
    assert tuple(ms.limb_stereo_loss(pair, T, pts, radii, D, hidden, pair.size)[0]) == (0.0, 0.0)
    none = np.zeros((120, 160), np.float32)  # no correspondence found anywhere
    assert tuple(ms.limb_stereo_loss(pair, T, pts, radii, none, Z, pair.size)[0]) == (0.0, 0.0)


def test_hand_depth_finds_the_skin_patch_at_its_disparity_not_the_predicted_depth():
    """``hand_stereo``'s measurement: a textured skin disc at 2.0 m before a textured wall at
    4.0 m (each shifted by its own disparity in the right image); the hand predicted at the
    disc's pixel but 0.6 m too far. The depth must be the disc's (plus the stated half
    thickness), within what half a pixel of disparity makes; the deviation is z^2 0.5 px / (f B)
    or its floor; and
    a prediction over bare wall gives no measurement."""
    rig = _scene_rig()
    pair = ms.RectifiedPair(rig)
    T = pair.rect_from_world(rig)
    rng = np.random.default_rng(1)
    w, h = pair.size
    wall = cv2.GaussianBlur(rng.integers(60, 200, (h, w, 3)).astype(np.uint8), (0, 0), 1.5)
    skin = np.array([224, 172, 140], np.float32) * (0.85 + 0.3 * cv2.GaussianBlur(rng.random((h, w)), (0, 0), 1.2))[..., None]
    skin = np.clip(skin, 0, 255).astype(np.uint8)
    uv, z_true, r_px = (170.0, 130.0), 2.0, 14
    mask = np.zeros((h, w), np.uint8)
    cv2.circle(mask, (int(uv[0]), int(uv[1])), r_px, 1, -1)
    d_wall, d_hand = pair.baseline_px / 4.0, pair.baseline_px / z_true

    def view(shift_wall, shift_hand):
        Mw = np.float32([[1, 0, -shift_wall], [0, 1, 0]])
        Mh = np.float32([[1, 0, -shift_hand], [0, 1, 0]])
        bg = cv2.warpAffine(wall, Mw, (w, h), borderMode=cv2.BORDER_REFLECT)
        fg = cv2.warpAffine(skin, Mh, (w, h), borderMode=cv2.BORDER_REFLECT)
        m = cv2.warpAffine(mask, Mh, (w, h), flags=cv2.INTER_NEAREST) > 0
        out = bg.copy()
        out[m] = fg[m]
        return out

    left, right = view(0, 0), view(d_wall, d_hand)
    sk = hd.SkinChroma()
    sk.fit(skin[mask > 0])
    radius_m = r_px * z_true / pair.fx
    far = pair.ray(T, uv, z_true + 0.6)
    got = hd.hand_depth(pair, T, left, right, sk, far, radius_m)
    assert got is not None
    z, sigma = got
    assert sigma == pytest.approx(max(hd.HAND_MIN_SIGMA_M, z * z * hd.HAND_DISPARITY_SIGMA_PX / pair.baseline_px))
    # within the disparity's stated half pixel (the floor of the deviation is wider)
    assert abs(z - (z_true + hd.HAND_HALF_THICKNESS_M)) < z * z * hd.HAND_DISPARITY_SIGMA_PX / pair.baseline_px
    assert hd.hand_depth(pair, T, left, right, sk, pair.ray(T, (60.0, 60.0), z_true), radius_m) is None


def _truth(F=40):
    rng = np.random.default_rng(2)
    world = _stance(mdl.body_model(1.75))[None] + rng.normal(0, 0.001, (F, 16, 3))
    cam = _scene_rig().left
    uv, _ = cam.project(world)
    return cam, {"world": world, "uv": uv, "in_image": np.ones((F, 16), bool),
                 "cam_from_world": np.repeat(cam.cam_from_world[None], F, 0)}


def test_body_scores_split_a_depth_error():
    cam, truth = _truth()
    points = [f"person/{p}" for p in mdl.POINTS]
    axis = cam.world_from_cam[:3, 2]  # the optical axis in the world
    ests = [None] + [{"keypoints_3d_m": {p: truth["world"][f, k] + 0.1 * axis for k, p in enumerate(points)}}
                     for f in range(1, 40)]
    s = body_scores(ests, truth, points, "left", lambda f, X: cam.project(X)[0])
    assert s["body_init_frame"] == 1 and s["body_frames_scored"] == 39
    assert s["body_error3d_mean_mm"] == pytest.approx(100.0, abs=1e-6)
    assert s["body_depth_mean_mm"] == pytest.approx(100.0, abs=1e-6) and s["body_lateral_mean_mm"] < 1e-6
    assert s["body_depth_share"] == pytest.approx(1.0)
    assert s["body_limbs_lost"] == 0  # 10 cm in depth moves a point by a few pixels only


def test_body_scores_count_a_lost_limb():
    cam, truth = _truth()
    points = [f"person/{p}" for p in mdl.POINTS]
    w = points.index("person/wrist_right")
    ests = []
    for f in range(40):
        pts = {p: truth["world"][f, k].copy() for k, p in enumerate(points)}
        if 10 <= f < 10 + LIMB_LOST_FRAMES:
            pts[points[w]] = pts[points[w]] + [0, 0, 0.5]  # half a metre up: far off in the image
        ests.append({"keypoints_3d_m": pts})
    s = body_scores(ests, truth, points, "left", lambda f, X: cam.project(X)[0])
    assert s["body_limbs_lost"] == 1 and s["body_limb_longest_off_arm_right"] == LIMB_LOST_FRAMES
    assert s["body_limb_off_share_arm_left"] == 0.0
    ests[12] = None  # one frame shorter run of the offset, but a lost frame keeps the run going
    s2 = body_scores(ests, truth, points, "left", lambda f, X: cam.project(X)[0])
    assert s2["body_limb_longest_off_arm_right"] == LIMB_LOST_FRAMES and s2["body_frames_lost"] == 1


def test_the_stereo_options_reject_a_weight_that_is_not_positive():
    from trackers.catalog import get_tracker

    with pytest.raises(ValueError, match="stereo_weight"):
        get_tracker("mass-spring-body", limb_stereo=True, stereo_weight=0.0)
    assert get_tracker("mass-spring-body", limb_stereo=True).params["stereo_weight"] > 0
    for bad in (-0.1, 0.7):  # a share of the arms' particles, at most half of them
        with pytest.raises(ValueError, match="hand_proposal"):
            get_tracker("mass-spring-body", hand_proposal=bad)
    assert get_tracker("mass-spring-body").params["hand_proposal"] == pytest.approx(0.1)


SKIN_RGB = (224, 172, 140)  # chromaticity (0.417, 0.320): the skin prior's mean


def _disc(shape, centre, r):
    """Boolean mask of the pixels (centres at integers) within ``r`` of ``centre``."""
    yy, xx = np.mgrid[:shape[0], :shape[1]]
    return (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= r * r


def _hand_scene(body, hands_at, face=True):
    """A grey rectified left and right image pair with skin discs ``hands_at`` ((uv, depth of
    the surface, radius px), ...) and, with ``face``, a skin disc on the stance's head; the
    disparity map reads each disc's disparity on the disc and a wall 1 m away elsewhere; the
    right image has each disc shifted by its disparity over a random texture."""
    rig = _scene_rig()
    pair = ms.RectifiedPair(rig)
    T = pair.rect_from_world(rig)
    w, h = pair.size
    rng = np.random.default_rng(7)
    tex = cv2.GaussianBlur(rng.integers(60, 200, (h, w, 3)).astype(np.uint8), (0, 0), 1.5)
    skin = np.clip(np.array(SKIN_RGB, np.float32) * (0.9 + 0.2 * cv2.GaussianBlur(rng.random((h, w)), (0, 0), 1.2))[..., None],
                   0, 255).astype(np.uint8)
    grey_wall = np.full((h, w, 3), 120, np.uint8)
    left, right = grey_wall.copy(), grey_wall.copy()
    X = _stance(body)
    D = np.full((h // 2, w // 2), pair.baseline_px / 1.0, np.float32)
    discs = list(hands_at)
    if face:
        huv, hz = pair.project(T, X[mdl.HEAD])
        discs.append((huv, hz, pair.fx * body.radii["head"] / hz))
    for uv, z, r in discs:
        m = _disc((h, w), uv, r)
        left[m] = skin[m]
        d = pair.baseline_px / z
        shifted = cv2.warpAffine(skin, np.float32([[1, 0, -d], [0, 1, 0]]), (w, h), borderMode=cv2.BORDER_REFLECT)
        mr = cv2.warpAffine(m.astype(np.uint8), np.float32([[1, 0, -d], [0, 1, 0]]), (w, h), flags=cv2.INTER_NEAREST) > 0
        right[mr] = shifted[mr]
        D[cv2.resize(m.astype(np.uint8), (w // 2, h // 2), interpolation=cv2.INTER_NEAREST) > 0] = d
    return pair, T, left, right, X, D


def test_hand_candidates_find_the_skin_hand_at_its_disparity_not_the_face(body):
    """``hand_proposal``'s detector: a skin disc near the right arm's hanging hand (centred on a
    half-resolution pixel, so its half-resolution pixels' centroid is its centre), a skin face on
    the head. The right arm's candidate is the disc's centre (1e-9 px) at the disparity's depth
    plus the hand's half thickness (1e-6 m: the median of the disc's disparities); the face gives
    no candidate; a hand 1.6 head radii beside the face is found; a disc beyond both arms' reach
    is not; without a disparity map the depth comes from the correlation with the right image
    (within what half a pixel of disparity makes)."""
    from trackers.body import hands

    X = _stance(body)
    rig = _scene_rig()
    pair = ms.RectifiedPair(rig)
    T = pair.rect_from_world(rig)
    hand = X[mdl.LIMBS["arm_right"][2]] + np.array([0.0, -0.08, -0.03])
    uv, z = pair.project(T, hand)
    uv = 2 * np.floor(uv / 2) + 0.5  # the centre of a 2 x 2 block: a half-resolution pixel's centre
    pair, T, left, right, X, D = _hand_scene(body, [(uv, z, 5)])  # 10 px across: within a hand's length (21 px)
    cands = hands.hand_candidates(pair, T, left, hd.SkinChroma(), X, body, D)
    assert len(cands["arm_right"]) == 1
    cuv, cz = pair.project(T, cands["arm_right"][0])
    assert np.abs(cuv - uv).max() < 1e-9
    assert cz == pytest.approx(z + hd.HAND_HALF_THICKNESS_M, abs=1e-6)
    # the correlation instead of the map
    got = hands.hand_candidates(pair, T, left, hd.SkinChroma(), X, body, None, right)["arm_right"]
    assert len(got) == 1
    gz = pair.project(T, got[0])[1]
    assert abs(gz - (z + hd.HAND_HALF_THICKNESS_M)) < z * z * hd.HAND_DISPARITY_SIGMA_PX / pair.baseline_px
    # the face alone: no candidate for either arm
    pair, T, left, right, X, D = _hand_scene(body, [])
    assert hands.hand_candidates(pair, T, left, hd.SkinChroma(), X, body, D) == {"arm_left": [], "arm_right": []}
    # a hand raised beside the face, 1.6 head radii from its centre (the exclusion is 1.3)
    huv, hz = pair.project(T, X[mdl.HEAD])
    r_head = pair.fx * body.radii["head"] / hz
    beside = (huv[0] - 1.6 * r_head - 3, huv[1])  # its disc (3 px) wholly outside the face's
    pair, T, left, right, X, D = _hand_scene(body, [(beside, hz, 3)])
    found = hands.hand_candidates(pair, T, left, hd.SkinChroma(), X, body, D)
    assert any(np.abs(pair.project(T, c)[0] - beside).max() < 1.0 for c in found["arm_left"] + found["arm_right"])
    # a hand 1.2 m to the person's right of the right shoulder: out of reach
    far = X[mdl.LIMBS["arm_right"][0]] + np.array([0.0, -1.2, 0.0])
    fuv, fz = pair.project(T, far)
    pair, T, left, right, X, D = _hand_scene(body, [(fuv, fz, 6)], face=False)
    assert hands.hand_candidates(pair, T, left, hd.SkinChroma(), X, body, D) == {"arm_left": [], "arm_right": []}


def test_reach_arm_puts_the_hand_centre_on_the_target_with_the_bones_kept(body):
    """Two-bone inverse kinematics: for targets within reach, the bones keep their lengths
    (1e-9 m), the hand centre is the target, and the elbow is the nearest to the old one of the
    circle of elbows that do it (checked against 720 points of that circle); a target beyond
    reach gets the arm straight toward it."""
    from trackers.body import hands

    rng = np.random.default_rng(11)
    L1, L2 = body.limb_lengths[0]
    ext = body.end_extension[0]
    R = L2 + ext / 2
    S = rng.normal(0, 0.05, (200, 3)) + [0, 0.2, 1.4]
    En = S + rng.normal(0, 0.2, (200, 3))
    dirs = rng.normal(size=(200, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    dist = rng.uniform(abs(L1 - R) + 0.02, L1 + R - 0.02, (200, 1))
    C = S + dist * dirs
    E, W = hands.reach_arm(S, En, C, L1, L2, ext)
    assert np.allclose(np.linalg.norm(E - S, axis=1), L1, atol=1e-9)
    assert np.allclose(np.linalg.norm(W - E, axis=1), L2, atol=1e-9)
    from trackers.body.limbs import hand_centre
    hc = hand_centre(np.stack([S, E, W], 1), mdl.extended(body, "arm_left", np.stack([S, E, W], 1)))
    assert np.abs(hc - C).max() < 1e-9
    for k in range(0, 200, 20):  # the nearest elbow of the circle
        u = dirs[k]
        a = (L1 * L1 - R * R + dist[k, 0] ** 2) / (2 * dist[k, 0])
        h = np.sqrt(L1 * L1 - a * a)
        p = np.cross(u, [0, 0, 1.0])
        p /= np.linalg.norm(p)
        q = np.cross(u, p)
        t = np.linspace(0, 2 * np.pi, 720, endpoint=False)[:, None]
        circle = S[k] + a * u + h * (np.cos(t) * p + np.sin(t) * q)
        assert np.linalg.norm(E[k] - En[k]) <= np.linalg.norm(circle - En[k], axis=1).min() + 1e-12
    far = S + (L1 + R + 0.3) * dirs
    E, W = hands.reach_arm(S, En, far, L1, L2, ext)
    assert np.allclose(E, S + L1 * dirs) and np.allclose(W, S + (L1 + L2) * dirs)


def test_proposal_puts_the_hand_centre_on_a_candidate_and_keeps_the_shoulder(body, monkeypatch):
    """With the proposal's noise off, a proposed particle's hand centre (half-way along the
    forearm's extension past the wrist) is exactly one of the candidates, its shoulder is the
    particle's own and its bones their lengths, and about ``share`` of the particles are
    proposed."""
    from trackers.body import hands
    from trackers.body.limbs import hand_centre

    monkeypatch.setattr(hands, "PROPOSAL_SIGMA_M", 0.0)
    rng = np.random.default_rng(4)
    X = _stance(body)
    idx = list(mdl.LIMBS["arm_left"])
    parts = X[idx][None] + rng.normal(0, 0.02, (4000, 3, 3))
    C = [X[idx[2]] + np.array([0.2, 0.1, 0.3]), X[idx[2]] + np.array([0.3, 0.0, 0.1])]
    L, ext = body.limb_lengths[0], body.end_extension[0]
    out = hands.propose(parts, C, 0.3, L, ext, np.random.default_rng(5))
    moved = np.any(out != parts, axis=(1, 2))
    # the share: 3 binomial standard deviations of 4000 draws at 0.3
    assert abs(moved.mean() - 0.3) < 3 * np.sqrt(0.3 * 0.7 / 4000)
    assert np.array_equal(out[:, 0], parts[:, 0])
    assert np.allclose(np.linalg.norm(out[moved, 1] - out[moved, 0], axis=1), L[0], atol=1e-9)
    assert np.allclose(np.linalg.norm(out[moved, 2] - out[moved, 1], axis=1), L[1], atol=1e-9)
    hc = hand_centre(out[moved], mdl.extended(body, "arm_left", out[moved]))
    dist = np.min([np.linalg.norm(hc - c, axis=1) for c in C], axis=0)
    assert dist.max() < 1e-9
    assert 0.3 < np.mean(np.linalg.norm(hc - C[0], axis=1) < 1e-9) < 0.7  # both candidates drawn
    assert np.array_equal(hands.propose(parts, [], 0.3, L, ext, rng), parts)


def test_limb_filter_with_the_hand_proposal_catches_a_fast_raise(body):
    """The arm of :func:`test_limb_filter_recovers_a_raised_arm` raised in one frame (the wrist
    0.6 m away), with a skin hand drawn over the forearm's extension and a disparity map at the
    hand's depth: with the proposal the filter is within 5 px of every point after 3 frames
    (the arm 9 px wide); without it the wrist is still more than 20 px away."""
    from trackers.body import hands

    rig, pair, T, X, truth, left, E, colours, Z = _raised_arm_scene(body, SKIN_RGB)
    _, zh = pair.project(T, 0.5 * (truth[2] + mdl.extended(body, "arm_left", truth)[2]))
    D = np.full((120, 160), pair.baseline_px / (zh - body.radii["forearm_left"]), np.float32)
    errs = {}
    for share in (0.0, 0.1):
        f = LimbFilter("arm_left", body, np.random.default_rng(1))
        f.start(X)
        for _ in range(3):
            if share:
                cands = hands.hand_candidates(pair, T, left, hd.SkinChroma(), X, body, D)
                f.proposal = (cands["arm_left"], share)
            f.predict(X, X, rig.left.center_m, lambda p: np.ones(p.shape[:2]))
            mean, _ = f.weigh(X, lambda p: f.loglik(pair, T, E, left.astype(np.float32), colours, Z, float(E.mean()), p),
                              layers=3)
        uv_est, _ = pair.project(T, mean)
        uv_true, _ = pair.project(T, truth)
        errs[share] = np.linalg.norm(uv_est - uv_true, axis=1)
    assert errs[0.1].max() < 5.0, errs
    assert errs[0.0][2] > 20.0, errs
