"""Contour matching of report section 2.2 (trackers/shapes): the descriptor's invariance, the
sampling's count, the DP matcher on planted answers, inner distances against closed forms, the
bull's-eye score, and OpenCV's baselines."""

import math

import cv2
import numpy as np
import pytest

from trackers.shapes import idsc
from trackers.shapes.contour import arc_length, mask_contour, orient, resample, signed_area
from trackers.shapes.descriptor import cut, descriptor_distance, sample, turning_angles
from trackers.shapes.matching import match_closed, match_open, similarity_residual
from trackers.shapes.retrieval import METHODS, bullseye, bullseye_queries

COEF = ((3, 12, 0.3), (5, 8, 1.1), (2, 6, 2.0))


def _blob(n=600, rot=0.0, scale=1.0, roll=0, centre=(200.0, 200.0), coef=COEF):
    """An asymmetric closed curve r(t) = 60 + sum a cos(k t + phase), rotated, scaled, its
    first point moved by ``roll``; and the map of a point of the base curve onto it."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 60 + sum(a * np.cos(k * t + ph) for k, a, ph in coef)
    R = np.array([[math.cos(rot), -math.sin(rot)], [math.sin(rot), math.cos(rot)]])
    pts = np.stack([r * np.cos(t), r * np.sin(t)], 1) @ R.T * scale + centre
    return orient(np.roll(pts, roll, axis=0)), (lambda p: (np.asarray(p) - centre) @ R.T * scale + centre)


def test_contour_of_a_mask_runs_counter_clockwise():
    m = np.zeros((60, 80), np.uint8)
    cv2.rectangle(m, (10, 10), (50, 40), 1, -1)
    m[2:5, 70:75] = 1  # a smaller second region is ignored
    c = mask_contour(m)
    assert signed_area(c) < 0  # counter-clockwise on the screen (module convention)
    assert abs(abs(signed_area(c)) - 40 * 30) < 1e-9  # pixel centres of a 41 x 31 block
    with pytest.raises(ValueError, match="empty"):
        mask_contour(np.zeros((5, 5)))


def test_descriptor_is_rotation_and_scale_invariant():
    """The turning angles at corresponding points of a rotated and scaled copy of the same
    polygon are equal (to rounding, 1e-9 rad); of a copy resampled with another number of
    points, within 0.05 rad (the two polygons' arc lengths differ a little, so the same arc
    fraction is a slightly different point: measured 0.033 rad at 600 against 900 points,
    0.010 at 2000 against 3000)."""
    base, _ = _blob()
    L = arc_length(base)[-1]
    frac = np.linspace(0, 1, 50, endpoint=False)
    ref = turning_angles(base, frac * L)
    for n, rot, scale, tol in ((600, 0.7, 2.3, 1e-9), (600, -1.9, 0.5, 1e-9), (900, 2.5, 1.4, 0.05),
                               (450, -0.4, 0.7, 0.05)):
        other, _ = _blob(n=n, rot=rot, scale=scale)
        got = turning_angles(other, frac * arc_length(other)[-1])
        d = np.abs(np.angle(np.exp(1j * (got - ref))))
        assert d.max() < tol, (n, rot, scale, d.max())
    # convexity turns positively
    assert (turning_angles(*_circle_and_positions()) > 0).all()


def _circle_and_positions():
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    c = orient(np.stack([100 + 50 * np.cos(t), 100 + 30 * np.sin(t)], 1))
    return c, np.linspace(0, arc_length(c)[-1], 20, endpoint=False)


def test_sampling_gives_about_the_same_count_under_scale_and_rotation():
    """Within 2 samples (the count is rounded from an invariant total turning; the polygon's
    discretisation moves it by a fraction of a sample), and more samples on a more complex
    shape."""
    base, _ = _blob()
    m0 = len(sample(base))
    for rot, scale, roll in ((0.7, 2.0, 137), (2.0, 0.4, 55), (-1.0, 1.3, 301)):
        other, _ = _blob(rot=rot, scale=scale, roll=roll)
        assert abs(len(sample(other)) - m0) <= 2
    star, _ = _blob(coef=((7, 25, 0.0), (3, 8, 0.4)))
    assert len(sample(star)) > m0


def test_a_contour_matched_to_itself_has_distance_zero_and_others_more():
    base, _ = _blob()
    s = sample(base)
    m = match_closed(descriptor_distance(s.descriptors, s.descriptors))
    assert m.distance == 0.0
    assert (m.pairs[:, 0] == m.pairs[:, 1]).all() and len(m.pairs) == len(s)
    copy, _ = _blob(rot=1.1, scale=1.8, roll=211)
    other, _ = _blob(coef=((3, 12, 0.3), (4, 10, 1.1), (2, 6, 2.0)))
    d_copy = match_closed(descriptor_distance(s.descriptors, sample(copy).descriptors)).distance
    d_other = match_closed(descriptor_distance(s.descriptors, sample(other).descriptors)).distance
    assert d_copy < 0.5 * d_other


def test_open_segment_planted_in_a_closed_contour_is_found_at_its_place():
    """A part (a quarter of the outline) of a rotated, scaled, re-started copy is found on the
    original where it came from: both ends within one sample spacing of the truth (the two
    contours' samples do not sit at the same places); and its correspondences run in order."""
    base, _ = _blob()
    s = sample(base)
    copy, to = _blob(rot=0.7, scale=1.7, roll=137)
    c = sample(copy)
    spacing = np.max(np.diff(np.append(s.positions, s.positions[0] + s.perimeter)))
    inv = np.linalg.inv(np.array([[math.cos(0.7), -math.sin(0.7)], [math.sin(0.7), math.cos(0.7)]]))
    for start in (0.0, 0.3, 0.55, 0.8):
        part = cut(c, start * c.perimeter, (start + 0.25) * c.perimeter)
        m = match_open(descriptor_distance(part.descriptors, s.descriptors))
        truth0 = (part.points[0] - 200) @ inv.T / 1.7 + 200
        truth1 = (part.points[-1] - 200) @ inv.T / 1.7 + 200
        assert np.linalg.norm(s.points[m.start] - truth0) <= spacing
        assert np.linalg.norm(s.points[m.end] - truth1) <= spacing
        assert (np.diff(m.pairs[:, 0]) >= 0).all()
    with pytest.raises(ValueError, match="fewer than 2"):
        cut(s, 0.0, 0.1)


def test_inner_distance_equals_euclidean_on_a_convex_shape_and_goes_round_a_notch():
    """Convex: every segment lies inside, the inner distance is the straight one (exactly).
    A U: two points either side of the notch are joined round its bottom corners; within 2 %
    of that length (the shape's raster is dilated by a pixel, so the path may cut the corners
    by up to a pixel on each wall)."""
    c, _ = _circle_and_positions()
    c = resample(c, 100)
    d, _ = idsc.inner_distances(c)
    e = np.linalg.norm(c[:, None] - c[None], axis=2)
    np.testing.assert_allclose(d, e, atol=1e-9)
    u = orient(np.array([[0, 0], [40, 0], [40, 80], [60, 80], [60, 0], [100, 0], [100, 100], [0, 100]], float))
    ur = orient(resample(u, 200))
    d, _ = idsc.inner_distances(ur)
    i = int(np.argmin(np.linalg.norm(ur - [20, 0], axis=1)))
    j = int(np.argmin(np.linalg.norm(ur - [80, 0], axis=1)))
    a, b = ur[i], ur[j]
    want = np.linalg.norm(a - [40, 80]) + 20 + np.linalg.norm([60, 80] - b)
    assert d[i, j] == pytest.approx(want, rel=0.02)
    assert d[i, j] > 1.5 * np.linalg.norm(a - b)
    h = idsc.descriptors(resample(u, 100))
    np.testing.assert_allclose(h.sum(1), 1.0)


def test_bullseye_on_a_known_matrix():
    """Two classes of two: a perfect matrix scores 1; one where every query's nearest other
    shape is of the other class scores (1 + 1) / 2 per query only if its class-mate is within
    the top 4 (it always is with 4 shapes): 1; with three classes of two where class-mates are
    farthest, each query keeps itself among its top 4 and misses its mate: 0.5."""
    lab = ["a", "a", "b", "b"]
    D = np.array([[0, 1, 5, 5], [1, 0, 5, 5], [5, 5, 0, 1], [5, 5, 1, 0]], float)
    assert bullseye(D, lab)[0] == 1.0
    lab3 = ["a", "a", "b", "b", "c", "c"]
    D3 = np.ones((6, 6)) - np.eye(6)
    for i in range(0, 6, 2):
        D3[i, i + 1] = D3[i + 1, i] = 9.0  # the class-mate is the farthest
    assert bullseye(D3, lab3)[0] == 0.5
    score, per = bullseye_queries(D3[:2], lab3[:2], lab3)
    assert score == 0.5 and per.shape == (2,)


def test_methods_rank_a_copy_before_another_shape():
    """Every method (the report's and the three baselines) puts a rotated, scaled copy nearer
    than a different shape."""
    base, _ = _blob()
    copy, _ = _blob(rot=0.9, scale=1.5, roll=100)
    other, _ = _blob(coef=((2, 20, 0.0), (6, 6, 0.5)))
    for name, cls in METHODS.items():
        m = cls()
        fa, fb, fc = (m.prepare(x) for x in (base, copy, other))
        assert m.distance(fa, fb) < m.distance(fa, fc), name


def test_similarity_residual_against_scipy_procrustes():
    """The residual is 0 for a rotated, scaled, shifted copy and equals the square root of
    SciPy's Procrustes disparity (which standardises both sets and fits an orthogonal map) where
    the best map is a rotation; 1e-9 is rounding."""
    from scipy.spatial import procrustes

    rng = np.random.default_rng(1)
    p = rng.normal(size=(40, 2))
    rot = np.array([[0.6, -0.8], [0.8, 0.6]])
    assert similarity_residual(p, p @ rot.T * 2.5 + 7.0) < 1e-12
    q = p @ np.array([[1.3, 0.4], [-0.2, 0.9]]) + 0.1 * rng.normal(size=(40, 2))
    r = similarity_residual(p, q)
    assert 0.05 < r < 1
    assert r == pytest.approx(math.sqrt(procrustes(p, q)[2]), abs=1e-9)
    assert similarity_residual(q, p) == pytest.approx(r, abs=1e-12)
    with pytest.raises(ValueError, match="same shape"):
        similarity_residual(p, q[:-1])


def _figure(arm_at):
    """A 100 x 300 px rectangle with a 60 x 16 px arm out of its right side at height ``arm_at``."""
    y = float(arm_at)
    pts = [(0, 0), (100, 0), (100, y), (160, y), (160, y + 16), (100, y + 16), (100, 300), (0, 300)]
    return orient(resample(np.array(pts, float), 400))


def test_geometry_term_separates_the_same_pieces_in_another_layout():
    """The arm moved along the side leaves the local descriptors nearly alike (the DP alone
    gives a small distance) but moves the matched samples off a similar copy: the geometry term
    adds at least 0.3 (the residual is 0.47 here); a rotated, scaled copy gets nothing added."""
    a, b = _figure(60), _figure(200)
    rot = np.array([[0.6, -0.8], [0.8, 0.6]])
    copy = orient(a @ rot.T * 1.7 + 30.0)
    full, local = METHODS["elastic"](), METHODS["elastic_local"]()
    fa, fb, fc = (full.prepare(x) for x in (a, b, copy))
    assert local.distance(fa, fb) < 0.1
    assert full.distance(fa, fb) > local.distance(fa, fb) + 0.3
    assert full.distance(fa, fc) == pytest.approx(local.distance(fa, fc), abs=1e-9)


def _synthetic_set(path):
    """A shapes.npz in build-set's format: three classes of blobs (different harmonics), four
    instances each (rotated, scaled), with two 'joints' on each outline."""
    rng = np.random.default_rng(0)
    coefs = {"a": COEF, "b": ((3, 12, 0.3), (4, 10, 1.1), (2, 6, 2.0)), "c": ((2, 20, 0.0), (6, 6, 0.5))}
    pts, off, cls, subj, view, joints = [], [0], [], [], [], []
    for c, coef in coefs.items():
        for k in range(4):
            cont, _ = _blob(coef=coef, rot=rng.uniform(-3, 3), scale=rng.uniform(0.7, 1.5), roll=int(rng.integers(600)))
            pts.append(cont)
            off.append(off[-1] + len(cont))
            cls.append(c)
            subj.append(k + 1)
            view.append("0")
            joints.append(cont[[0, 150, 300, 450]])
    np.savez(path, hand_contour_points=np.concatenate(pts).astype(np.float32), hand_contour_offsets=np.array(off),
             hand_class=np.array(cls), hand_subject=np.array(subj), hand_view=np.array(view),
             hand_sequence=np.array(cls), hand_frame=np.zeros(len(cls), int), hand_area_px=np.ones(len(cls), int),
             hand_touches_border=np.zeros(len(cls), bool), hand_outside_share=np.zeros(len(cls)),
             hand_joints_px=np.stack(joints).astype(np.float32),
             hand_joint_names=np.array(["thumb_tip_end", "index_tip_end", "little_tip_end", "wrist"]))


def test_shapes_evaluate_end_to_end(tmp_path):
    """shapes evaluate on a set of three well-separated classes: every method retrieves them
    (bull's-eye 1 for the elastic matcher), the open prototypes find their class, the joints
    come over within a few pixels, the sweeps and figures are written."""
    import json

    from sim.cli import main as cli_main

    _synthetic_set(tmp_path / "shapes.npz")
    assert cli_main(["shapes", "evaluate", str(tmp_path), "-o", str(tmp_path / "e"), "-j", "1",
                     "--method", "elastic", "--method", "hu", "--method", "idsc"]) == 0
    doc = json.loads((tmp_path / "e" / "shapes_eval.json").read_text())
    k = doc["kinds"]["hand"]
    assert k["retrieval"]["elastic"]["bullseye"] == 1.0
    assert k["retrieval"]["elastic"]["pairs"] == 12 * 11 // 2
    assert k["open"]["accuracy_all_prototypes"] >= 0.75 and k["open"]["queries"] == 9
    assert set(k["sweeps"]) == {"noise_px", "occlusion", "scale"}
    assert len(k["sweeps"]["scale"]["bullseye"]["elastic"]) == 4
    for png in ("hand_retrieval.png", "hand_open.png", "hand_sweeps.png"):
        assert (tmp_path / "e" / png).stat().st_size > 5000


def test_shapes_commands_refuse_bad_input(tmp_path, capsys):
    from sim.cli import main as cli_main

    assert cli_main(["shapes", "evaluate", str(tmp_path), "-o", str(tmp_path / "e")]) == 2
    assert "no shapes.npz" in capsys.readouterr().err
    assert cli_main(["shapes", "evaluate", "-o", str(tmp_path / "e")]) == 2
    assert "give the set folder" in capsys.readouterr().err
    (tmp_path / "shapes.npz").write_bytes(b"junk")
    assert cli_main(["shapes", "evaluate", str(tmp_path), "-o", str(tmp_path / "e")]) == 2
    assert "unreadable shapes file" in capsys.readouterr().err


def test_silhouette_of_a_rendered_hand_posture(tmp_path):
    """build-set's silhouette of a rendered posture is the renderer's own hand pixels: the
    outline encloses the part mask (its polygon area is the mask's area less about half a
    pixel per boundary pixel, as pixel centres are traced), and the open hand's fingertips lie
    on it (within 10 px, the tips' ends being surface points)."""
    from sim import scenario
    from sim.dataset import Sequence
    from sim.harness.shapes import JOINTS, REPO, _silhouettes
    from sim.simulate import generate

    scn = scenario.load(REPO / "scenarios/shapes/hand_posture.yaml", overrides=["subject.posture=open"])
    seq = generate(scn, tmp_path / "open__p1__v0", log=lambda s: None)
    (row,) = _silhouettes(seq, "hand")
    s = Sequence(seq)
    parts = [str(p) for p in s.groundtruth["part_names"]]
    ids = [i for i, p in enumerate(parts) if p.startswith("hand/") and p not in ("hand/forearm", "hand/sleeve")]
    mask = np.isin(s.image("left", "parts", 0), ids)
    area = abs(signed_area(row["contour"]))
    assert mask.sum() - 0.75 * len(row["contour"]) - 5 <= area <= mask.sum()
    assert row["class"] == "open" and row["subject"] == 1 and not row["touches_border"]
    names = JOINTS["hand"]
    for tip in ("index_tip_end", "middle_tip_end", "ring_tip_end"):
        xy = row["joints"][names.index(tip)]
        assert np.linalg.norm(row["contour"] - xy, axis=1).min() < 10.0, tip
