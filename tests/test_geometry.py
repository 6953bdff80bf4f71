"""trackers.geometry: quadrics, conics and occlusion against closed forms and OpenCV
(report eqs. 3.1-3.60). Property tests draw random shapes and cameras with hypothesis."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from trackers.geometry import conic as cn
from trackers.geometry import quadric as qd
from models.camera import Camera
from trackers.geometry.occlusion import visibility

seeds = st.integers(0, 2**32 - 1)


def _rigid(rng, t_scale=0.1):
    H = np.eye(4)
    H[:3, :3] = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
    H[:3, 3] = rng.uniform(-t_scale, t_scale, 3)
    return H


def _ellipsoid_in_front(rng):
    """A random ellipsoid 0.25-0.6 m in front of a camera at the origin: (Q, A, t) with
    the solid = A (unit ball) + t."""
    axes = rng.uniform(0.005, 0.05, 3)
    R = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
    t = np.array([*rng.uniform(-0.1, 0.1, 2), rng.uniform(0.25, 0.6)])
    H = np.eye(4)
    H[:3, :3], H[:3, 3] = R, t
    return qd.transform(qd.ellipsoid(*axes), H), R * axes, t


def _contour_generator(A, t, n=24):
    """Closed form: the contour generator, seen from the origin, of the ellipsoid A(ball) + t.
    In the ball's coordinates the camera is at c = A^-1 (0 - t); the tangent points from c
    form the circle of centre c / |c|^2 and radius sqrt(1 - 1/|c|^2) in the plane normal to
    c; the affine map A carries tangency over."""
    c = np.linalg.solve(A, -t)
    d = np.linalg.norm(c)
    u = c / d
    e1 = np.cross(u, [1.0, 0, 0] if abs(u[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    a = 2 * np.pi * np.arange(n) / n
    P = u / d + np.sqrt(1 - 1 / d ** 2) * (np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2)
    return P @ A.T + t


@settings(max_examples=60, deadline=None)
@given(seeds)
def test_a_moved_quadric_holds_the_moved_points(seed):
    """(3.13): X on Q  =>  H X on H^-T Q H^-1; planes move as H^-T pi."""
    rng = np.random.default_rng(seed)
    Q, A, t = _ellipsoid_in_front(rng)
    a = rng.normal(size=(20, 3))
    X = (a / np.linalg.norm(a, axis=1, keepdims=True)) @ A.T + t  # on the surface
    H = _rigid(rng, 1.0)
    Xm = X @ H[:3, :3].T + H[:3, 3]
    assert np.abs(qd.quadric_value(qd.transform(Q, H), Xm)).max() < 1e-8
    planes = qd.slab(2, -0.1, 0.2)
    Xin = np.array([[0.3, -0.2, 0.05]])
    assert qd.in_slab(qd.transform_planes(planes, H), Xin @ H[:3, :3].T + H[:3, 3]).all()


def test_plane_pair_and_slab_match_the_report():
    """(3.10): the pair y = y1, y = y2 as a matrix; with inward normals X^T Pi X >= 0 exactly
    between the planes (3.16)."""
    y1, y2 = 0.2, 0.5
    P = qd.plane_pair([0, 1, 0, -y1], [0, 1, 0, -y2])
    assert P == pytest.approx(np.array([[0, 0, 0, 0], [0, 1, 0, -(y1 + y2) / 2], [0, 0, 0, 0],
                                        [0, -(y1 + y2) / 2, 0, y1 * y2]]))
    S = qd.slab(1, y1, y2)
    Pi = qd.plane_pair(S[0], S[1])
    for y, inside in ((0.1, False), (0.3, True), (0.6, False)):
        assert (qd.quadric_value(Pi, [0.7, y, -3.0]) >= 0) == inside
    assert np.linalg.matrix_rank(P) == 2 and np.linalg.matrix_rank(qd.cone_y(1, 2, 3)) == 3


@settings(max_examples=60, deadline=None)
@given(seeds)
def test_ray_entry_matches_the_closed_form_for_spheres_and_truncated_cylinders(seed):
    rng = np.random.default_rng(seed)
    c, r = rng.uniform(-0.2, 0.2, 3) + [0, 0, 0.6], rng.uniform(0.01, 0.1)
    H = np.eye(4)
    H[:3, 3] = c
    d = rng.normal(size=(50, 3)) * 0.1 + c
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t = qd.ray_entry(qd.transform(qd.sphere(r), H), None, np.zeros(3), direction=d)
    b = d @ c
    disc = b * b - (c @ c - r * r)
    expect = np.where(disc >= 0, b - np.sqrt(np.maximum(disc, 0)), np.inf)
    expect = np.where(expect < 0, np.inf, expect)  # behind the camera (the camera is outside)
    assert np.allclose(np.where(np.isinf(expect), 1e9, expect), np.where(np.isinf(t), 1e9, t), atol=1e-9)
    # a cylinder x^2 + z^2 <= R^2 cut to 0 <= y <= h, hit along rays parallel to y from below
    R, h = 0.05, 0.1
    o = np.array([[0.01, -1.0, 0.02], [0.2, -1.0, 0.0]])
    tt = qd.ray_entry(qd.cylinder_y(R, R), qd.slab(1, 0.0, h), o, direction=np.array([[0, 1.0, 0]] * 2))
    assert tt[0] == pytest.approx(1.0) and np.isinf(tt[1])  # enters at the cap plane y = 0; the other misses


@settings(max_examples=60, deadline=None)
@given(seeds)
def test_conic_of_a_quadric_holds_its_contour_generator_and_its_image(seed):
    """(3.28): the contour generator (closed form) lies on the conic, x^T C x = 0; every
    surface point projects inside it (x^T C x >= 0 with this sign of C for a camera
    outside); the depth of (3.29) recovers the generator point; the tangent line of (3.30)
    holds the point and is orthogonal to the outline's direction."""
    rng = np.random.default_rng(seed)
    Q, A, t = _ellipsoid_in_front(rng)
    C = cn.conic_normalised(Q)
    Cn = C / np.linalg.norm(C)
    G = _contour_generator(A, t)
    x = G / G[:, 2:3]
    val = np.einsum("ni,ij,nj->n", x, Cn, x)
    assert np.abs(val).max() < 1e-9
    assert cn.contour_depth(Q, x) == pytest.approx(G[:, 2], rel=1e-7)
    a = rng.normal(size=(200, 3))
    S = (a / np.linalg.norm(a, axis=1, keepdims=True)) @ A.T + t
    xs = S / S[:, 2:3]
    assert (np.einsum("ni,ij,nj->n", xs, Cn, xs) > -1e-9).all()
    l = cn.tangent_line(C, x)
    assert np.abs(np.einsum("ni,ni->n", l, x)).max() < 1e-9 * np.abs(l).max()
    tang = np.roll(x, -1, 0)[:, :2] - np.roll(x, 1, 0)[:, :2]
    n = cn.outline_normal(C, x)
    assert np.abs(np.einsum("ni,ni->n", n, tang / np.linalg.norm(tang, axis=1, keepdims=True))).max() < 0.05


@settings(max_examples=60, deadline=None)
@given(seeds)
def test_general_and_simplified_conics_agree(seed):
    """(3.26) for P = K [R t] equals (3.28) of the quadric in the camera frame, carried by
    the homography K: C_general ~ K^-T C_normalised K^-1 (up to scale); and for P = [I 0]
    the two forms are equal up to scale."""
    rng = np.random.default_rng(seed)
    Qc, _, _ = _ellipsoid_in_front(rng)
    cam_from_world = _rigid(rng, 0.5)
    Qw = qd.transform(Qc, np.linalg.inv(cam_from_world))  # the same quadric in the world
    K = np.array([[rng.uniform(300, 900), rng.uniform(-2, 2), rng.uniform(100, 400)], [0, rng.uniform(300, 900),
                  rng.uniform(100, 300)], [0, 0, 1]])
    Cg = cn.conic_general(Qw, K @ cam_from_world[:3])
    Ki = np.linalg.inv(K)
    Cs = Ki.T @ cn.conic_normalised(Qc) @ Ki
    unit = lambda M: M / np.linalg.norm(M) * np.sign(M.flat[np.abs(M).argmax()])  # noqa: E731
    assert unit(Cg) == pytest.approx(unit(Cs), abs=1e-9)
    assert unit(cn.conic_general(Qc, np.hstack([np.eye(3), np.zeros((3, 1))]))) == pytest.approx(
        unit(cn.conic_normalised(Qc)), abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(seeds)
def test_factorised_ellipse_redraws_the_conic(seed):
    """(3.34-3.53): V^-T D V^-1 ~ C, and the drawn points lie on C."""
    rng = np.random.default_rng(seed)
    Q, _, _ = _ellipsoid_in_front(rng)
    C = cn.conic_normalised(Q)
    D, V = cn.factorise(C)
    Vi = np.linalg.inv(V)
    R = Vi.T @ D @ Vi
    assert R / np.linalg.norm(R) == pytest.approx(C / np.linalg.norm(C) * np.sign(C[2, 2] * R[2, 2]), abs=1e-9)
    x, ok = cn.ellipse_points(C, np.linspace(0, 2 * np.pi, 40))
    assert ok and np.abs(np.einsum("ni,ij,nj->n", x, C / np.linalg.norm(C), x)).max() < 1e-9
    with pytest.raises(qd.GeometryError, match="not central"):
        cn.factorise(np.array([[1.0, 0, 0], [0, 0, 0], [0, 0, -1]]))  # two parallel lines


@settings(max_examples=40, deadline=None)
@given(seeds)
def test_a_cone_projects_to_a_line_pair_clipped_where_its_generators_leave_the_slab(seed):
    """(3.58-3.60): a cone's conic has rank 2 and splits into two lines whose product is the
    conic; the generator line through two back-projected outline points meets the two
    truncating planes at its clip points (each on one plane)."""
    rng = np.random.default_rng(seed)
    k = rng.uniform(0.05, 0.3)
    H = _rigid(rng, 0.05)
    H[2, 3] += 0.5
    Q = qd.transform(qd.cone_y(1.0, 1 / k, 1.0), H)
    planes = qd.transform_planes(qd.slab(1, 0.05, 0.12), H)
    C = cn.conic_normalised(Q)
    assert np.linalg.svd(C, compute_uv=False)[2] < 1e-9 * np.abs(C).max()
    (l1, l2), real = cn.line_pair(C)
    if not real:  # the camera is inside the double cone's extent: no outline of its own
        return
    M = np.outer(l1, l2) + np.outer(l2, l1)
    assert M / np.linalg.norm(M) == pytest.approx(C / np.linalg.norm(C) * np.sign(np.sum(M * C)), abs=1e-7)
    # two points on line 1 near the image centre
    p0 = -l1[2] * l1[:2] / (l1[:2] @ l1[:2])
    dirn = np.array([-l1[1], l1[0]]) / np.linalg.norm(l1[:2])
    xs = [np.array([*(p0 + s * dirn), 1.0]) for s in (-0.05, 0.05)]
    X = [np.append(cn.contour_depth(Q, x) * x, 1.0) for x in xs]
    assert abs(qd.quadric_value(Q, X[0]) / np.linalg.norm(Q)) < 1e-9  # on the cone
    E, ok = cn.clip_generator_line(X[0], X[1], qd.plane_pair(planes[0], planes[1]))
    if ok:
        E = E / E[:, 3:4]
        on_plane = np.abs(E @ planes.T).min(axis=1)
        assert on_plane.max() < 1e-9


def test_opencv_projection_and_undistortion():
    """The camera's lens against cv2.projectPoints; undistort inverts it."""
    rng = np.random.default_rng(3)
    K = np.array([[700.0, 0.0, 330], [0, 705, 250], [0, 0, 1]])  # projectPoints ignores a skew
    dist = np.array([-0.21, 0.09, 0.001, -0.0015, -0.02])
    cam = Camera("c", K, dist, np.linalg.inv(_rigid(rng, 0.2)), (640, 480))
    X = rng.uniform([-0.3, -0.2, 0.8], [0.3, 0.2, 1.5], (100, 3))
    Xw = (X - cam.cam_from_world[:3, 3]) @ cam.cam_from_world[:3, :3]  # world points that land at X in the camera
    rvec, _ = cv2.Rodrigues(cam.cam_from_world[:3, :3])
    ref, _ = cv2.projectPoints(Xw, rvec, cam.cam_from_world[:3, 3], K, dist)
    uv, _ = cam.project(Xw)
    assert uv == pytest.approx(ref.reshape(-1, 2), abs=1e-6)
    xy = cam.rays_from_pixels(uv)
    assert xy == pytest.approx(X[:, :2] / X[:, 2:3], abs=1e-9)


def _sphere_outline(c, r, n=64):
    """Outline samples of a sphere at c (camera frame): the closed-form contour generator."""
    return _contour_generator(np.eye(3) * r, np.asarray(c, float), n)


@settings(max_examples=40, deadline=None)
@given(seeds)
def test_visibility_never_improves_when_an_occluder_moves_in_front(seed):
    """A sphere's outline samples, then a second sphere put on the line of sight between
    them and the camera at a random depth: every sample hidden before stays hidden, and
    moving the occluder nearer the camera along that line hides at least as many."""
    rng = np.random.default_rng(seed)
    c = np.array([*rng.uniform(-0.05, 0.05, 2), 0.6])
    r = 0.03
    X = _sphere_outline(c, r)[None]
    valid = np.ones(X.shape[:2], bool)
    owner = np.zeros(X.shape[1], int)
    Hs = np.eye(4)
    Hs[:3, 3] = c
    Q0 = qd.transform(qd.sphere(r), Hs)
    far = np.array([[1.0, 0, 0, 1e3], [-1.0, 0, 0, 1e3]])
    alone = visibility(Q0[None, None], far[None, None], c[None, None], bound=np.array([r]), X=X, valid=valid, owner=owner)
    assert alone.all()
    aim = c + rng.uniform(-1, 1, 3) * r
    ro = rng.uniform(0.005, 0.02)
    prev = np.ones_like(alone)
    for depth in sorted(rng.uniform(0.1, 0.5, 4), reverse=True):  # nearer and nearer
        oc = aim / aim[2] * depth
        Ho = np.eye(4)
        Ho[:3, 3] = oc
        Qs = np.stack([Q0, qd.transform(qd.sphere(ro), Ho)])[None]
        vis = visibility(Qs, np.stack([far, far])[None], np.stack([c, oc])[None], bound=np.array([r, ro]), X=X, valid=valid, owner=owner)
        assert not (vis & ~alone).any()
        assert not (vis & ~prev).any()  # nearer the camera hides a superset
        prev = vis


@settings(max_examples=60, deadline=None)
@given(seeds)
def test_ellipse_arcs_end_where_the_contour_generator_crosses_a_clipping_plane(seed):
    """(3.54-3.57): at the two parameters found, the contour-generator point (image point on
    the conic lifted by its depth, 3.29) lies on the plane; a plane that misses the
    generator gives no crossing."""
    rng = np.random.default_rng(seed)
    Q, A, t = _ellipsoid_in_front(rng)
    C = cn.conic_normalised(Q)
    nrm = rng.normal(size=3)
    nrm /= np.linalg.norm(nrm)
    through = t + A @ (rng.uniform(-0.5, 0.5, 3))  # a plane through the solid's inside
    plane = np.append(nrm, -nrm @ through)
    ts, ok = cn.ellipse_plane_crossings(Q, C, plane)
    G = _contour_generator(A, t, 400)
    side = G @ nrm - nrm @ through
    if np.signbit(side).all() or (~np.signbit(side)).all():
        assert not ok  # the generator lies on one side: no arc end
        return
    assert ok
    x, good = cn.ellipse_points(C, ts)
    X = cn.contour_depth(Q, x)[:, None] * x
    assert good and np.abs(X @ nrm - nrm @ through).max() < 1e-9
    far = np.append(nrm, -nrm @ t - 10.0)  # 10 m away
    assert not cn.ellipse_plane_crossings(Q, C, far)[1]
