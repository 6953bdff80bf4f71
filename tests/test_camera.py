"""Camera model against OpenCV, MuJoCo's camera, rectification and triangulation."""

import math

import cv2
import mujoco
import numpy as np
import pytest

from models.camera import (GRASP_LAB, ROBOT_HEAD, Camera, camera_from_mujoco, camera_to_mujoco, distortion_maps,
                        look_at, make_stereo_rig, render_camera_for)


def preset_rig(preset):
    T = look_at([-1.0, 0.2, 1.3], [0.1, 0.0, 0.8])
    return make_stereo_rig(T, preset["size_px"], preset["focal_px"], baseline_m=preset["baseline_m"], distortion=preset["distortion"],
                           principal_offset_px=preset["principal_offset_px"], toe_in_deg=2.0)


def points_in_view(cam, rng, n=500, zmin=0.5, zmax=4.0):
    """World points whose projection lies inside ``cam``'s image (by construction)."""
    w, h = cam.size_px
    uv = rng.uniform([0, 0], [w - 1, h - 1], (n, 2))
    xy = cam.undistort_normalized(cam.pixels_to_normalized(uv))
    z = rng.uniform(zmin, zmax, n)
    pc = np.column_stack([xy * z[:, None], z])
    return pc @ cam.world_from_cam[:3, :3].T + cam.world_from_cam[:3, 3]


@pytest.mark.parametrize("preset", [ROBOT_HEAD, GRASP_LAB], ids=["robot-head", "grasp-lab"])
def test_projection_equals_opencv(preset):
    rng = np.random.default_rng(1)
    for cam in preset_rig(preset).cameras:
        X = points_in_view(cam, rng)
        rvec, tvec = cam.rvec_tvec()
        ref, _ = cv2.projectPoints(X, rvec, tvec, cam.K, cam.dist)
        uv, z = cam.project(X)
        # both evaluate the same polynomial in float64: 1e-6 px leaves a 1e3 margin over rounding
        assert np.abs(uv - ref.reshape(-1, 2)).max() < 1e-6
        ref0, _ = cv2.projectPoints(X, rvec, tvec, cam.K, np.zeros(5))
        uv0, _ = cam.project(X, distorted=False)
        assert np.abs(uv0 - ref0.reshape(-1, 2)).max() < 1e-6
        assert np.allclose(z, cam.to_cam(X)[:, 2])


def test_robot_head_distortion_is_noticeable_and_invertible():
    cam = preset_rig(ROBOT_HEAD).left
    corner = np.array([[0.0, 0.0]])
    ideal = cam.undistort_pixels(corner)
    # "significant radial distortion": the image corner is tens of pixels from its pinhole position
    assert np.linalg.norm(ideal - corner) > 30
    xy = np.random.default_rng(2).uniform(-0.6, 0.6, (1000, 2))
    back = cam.undistort_normalized(cam.distort_normalized(xy))
    assert np.abs(back - xy).max() < 1e-12  # Newton converges to machine precision


def test_behind_camera_is_nan_and_in_image_bounds():
    cam = preset_rig(GRASP_LAB).left
    behind = cam.world_from_cam[:3, 3] - cam.world_from_cam[:3, 2]
    uv, z = cam.project(behind[None])
    assert z[0] < 0 and np.isnan(uv).all() and not cam.in_image(uv)[0]
    w, h = cam.size_px
    inside = cam.in_image([[-0.5, -0.5], [w - 0.51, h - 0.51], [w - 0.5, 0], [0, -0.51]])
    assert inside.tolist() == [True, True, False, False]


def test_mujoco_round_trip():
    # unequal focal lengths and an off-centre principal point exercise every intrinsic
    base = preset_rig(GRASP_LAB).right
    cam = Camera("c", [[810.0, 0, 330.2], [0, 790.0, 231.7], [0, 0, 1]], np.zeros(5), base.world_from_cam, (640, 480))
    mj = camera_to_mujoco(cam)
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body()
    body.pos, body.quat = [0.3, -0.2, 0.1], [0.9, 0.1, 0.3, -0.2]  # cameras may sit in a moving body
    body.quat = list(np.array(body.quat) / np.linalg.norm(body.quat))
    c = spec.worldbody.add_camera()
    c.pos, c.quat = list(mj["pos"]), list(mj["quat"])
    c.resolution, c.sensor_size, c.focal_pixel, c.principal_pixel = (
        mj["resolution"], mj["sensor_size"], mj["focal_pixel"], mj["principal_pixel"])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    back = camera_from_mujoco(model, data, 0, name=cam.name)
    # MuJoCo stores intrinsics as float32 lengths: 1e-4 px is float32 precision at f = 800 px
    assert np.allclose(back.K, cam.K, atol=1e-4)
    assert np.allclose(back.world_from_cam, cam.world_from_cam, atol=1e-9)
    with pytest.raises(ValueError, match="distortion"):
        camera_to_mujoco(preset_rig(ROBOT_HEAD).left)


def test_render_camera_and_maps_cover_the_distorted_image():
    cam = preset_rig(ROBOT_HEAD).left
    rc = render_camera_for(cam)
    assert rc.is_renderable and rc.width > cam.width
    # the render camera differs from the camera by a whole-pixel shift of the principal point
    shift = rc.K[:2, 2] - cam.K[:2, 2]
    assert np.allclose(shift, np.round(shift)) and np.allclose(rc.K[[0, 1], [0, 1]], cam.K[[0, 1], [0, 1]])
    mx, my = distortion_maps(cam, rc)
    assert mx.min() >= 0 and my.min() >= 0 and mx.max() <= rc.width - 1 and my.max() <= rc.height - 1
    # a world point lands where the map says: project it in both cameras
    X = points_in_view(cam, np.random.default_rng(3), 200)
    uv, _ = cam.project(X)
    uvr, _ = rc.project(X)
    col, row = np.rint(uv).astype(int).T
    ok = (col >= 0) & (col < cam.width) & (row >= 0) & (row < cam.height)
    # sample the map at the nearest pixel; the map is smooth, so the error is < 1 px of offset
    err = np.hypot(mx[row[ok], col[ok]] - uvr[ok, 0], my[row[ok], col[ok]] - uvr[ok, 1])
    assert err.max() < 1.0
    lab = preset_rig(GRASP_LAB).left
    assert render_camera_for(lab) is lab


@pytest.mark.parametrize("preset", [ROBOT_HEAD, GRASP_LAB], ids=["robot-head", "grasp-lab"])
def test_rectification_rows_disparity_and_triangulation(preset):
    rig = preset_rig(preset)
    rect = rig.rectification()
    rng = np.random.default_rng(4)
    X = points_in_view(rig.left, rng, 300, 0.8, 3.0)
    uvl, _ = rig.left.project(X)
    uvr, _ = rig.right.project(X)
    rl, rr = rig.rectify_points(uvl, uvr, rect)
    assert np.abs(rl[:, 1] - rr[:, 1]).max() < 1e-6  # exact geometry: only rounding remains
    # disparity = f B / Z with Z the depth in the rectified left frame
    Z = (rig.left.to_cam(X) @ rect.R1.T)[:, 2]
    f = rect.P1[0, 0]
    B = -rect.P2[0, 3] / rect.P2[0, 0]
    assert np.isclose(B, rig.baseline_m, rtol=1e-12)
    assert np.abs((rl[:, 0] - rr[:, 0]) - f * B / Z).max() < 1e-6
    # OpenCV's own rectified projection agrees with ours (its iterative undistortion is looser)
    cvl = cv2.undistortPoints(uvl.reshape(-1, 1, 2), rig.left.K, rig.left.dist, R=rect.R1, P=rect.P1,
                              criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14))
    assert np.abs(cvl.reshape(-1, 2) - rl).max() < 1e-3
    Xt = rig.triangulate(uvl, uvr)
    assert np.abs(Xt - X).max() < 1e-7


def test_stereo_rig_geometry():
    """Against the closed form of make_stereo_rig: parallel cameras B apart along the rig's x
    (right_from_left a pure translation of -B in x), the optical centres symmetric about the
    rig's origin; with a toe-in of t each camera turns by t towards the other, so the optical
    axes meet on the rig's z axis at (B/2) / tan t."""
    rig = preset_rig(ROBOT_HEAD)
    B = ROBOT_HEAD["baseline_m"]
    assert math.isclose(rig.baseline_m, B, rel_tol=1e-12)
    world_from_rig = look_at([0, 0, 1.2], [2.0, 0.5, 1.0])
    T = make_stereo_rig(world_from_rig, (640, 480), focal_px=500.0, baseline_m=B).right_from_left
    assert np.allclose(T[:3, :3], np.eye(3), atol=1e-12) and np.allclose(T[:3, 3], [-B, 0, 0], atol=1e-12)
    toe = 4.0
    r = make_stereo_rig(world_from_rig, (640, 480), focal_px=500.0, baseline_m=B, toe_in_deg=toe)
    rig_from = [np.linalg.inv(world_from_rig) @ c.world_from_cam for c in r.cameras]
    assert np.allclose((rig_from[0][:3, 3] + rig_from[1][:3, 3]) / 2, 0, atol=1e-12)
    assert np.allclose(rig_from[1][:3, 3] - rig_from[0][:3, 3], [B, 0, 0], atol=1e-12)
    z_left, z_right = rig_from[0][:3, 2], rig_from[1][:3, 2]
    assert math.degrees(math.acos(z_left @ z_right)) == pytest.approx(2 * toe, abs=1e-9)
    assert z_left[0] > 0 > z_right[0]  # each looks inwards
    meet = B / 2 / math.tan(math.radians(toe))
    for cam in r.cameras:
        uv, _ = cam.project((world_from_rig @ [0, 0, meet, 1])[:3])
        assert np.allclose(uv[0], cam.K[:2, 2], atol=1e-6)
    # the image's down direction is the world's down, projected: image y of both points down
    assert rig.left.world_from_cam[2, 1] < 0 and rig.right.world_from_cam[2, 1] < 0


def test_invalid_cameras_raise():
    K = np.array([[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1.0]])
    with pytest.raises(ValueError, match="size"):
        Camera("c", K, np.zeros(5), np.eye(4), (0, 480))
    with pytest.raises(ValueError, match="focal"):
        Camera("c", np.diag([-1.0, 500, 1]), np.zeros(5), np.eye(4), (640, 480))
    bad = np.eye(4)
    bad[0, 0] = 2
    with pytest.raises(ValueError, match="rotation"):
        Camera("c", K, np.zeros(5), bad, (640, 480))
    with pytest.raises(ValueError, match="parallel"):
        look_at([0, 0, 1], [0, 0, 0])
    with pytest.raises(ValueError, match="coincide"):
        look_at([0, 0, 1], [0, 0, 1])


def test_points_beyond_the_lens_fold_are_not_imaged():
    cam = preset_rig(ROBOT_HEAD).left
    assert 1.0 < cam.max_radius < 3.0  # the polynomial of the preset turns around near 60 degrees
    # a point 66 degrees off axis: OpenCV's polynomial folds it back into the image
    ang = np.radians(66)
    pc = np.array([[np.sin(ang), 0, np.cos(ang)]])
    X = pc @ cam.world_from_cam[:3, :3].T + cam.world_from_cam[:3, 3]
    rvec, tvec = cam.rvec_tvec()
    folded, _ = cv2.projectPoints(X, rvec, tvec, cam.K, cam.dist)
    assert 0 <= folded[0, 0, 0] < cam.width  # what the bare polynomial would claim
    uv, _ = cam.project(X)
    assert np.isnan(uv).all() and not cam.in_image(uv).any()
    with pytest.raises(ValueError, match="folds back"):
        Camera("wide", np.array([[250.0, 0, 319.5], [0, 250, 239.5], [0, 0, 1]]), cam.dist, np.eye(4), (640, 480)).check_lens()


def test_converging_pair_centres_the_look_at_point(tmp_path):
    from sim import scenario
    from sim.rig import rig_from_scenario

    doc = {"schema_version": 1, "name": "c", "duration_s": 0.1,
           "rig": {"preset": "grasp-lab", "position_m": [-0.95, 0, 1.3], "look_at_m": [0, 0, 0.8]}}
    scn = scenario.resolve(doc, "c", tmp_path)
    rig = rig_from_scenario(scn)
    for cam in rig.cameras:
        uv, _ = cam.project(np.array([[0, 0, 0.8]]))
        # the look-at point lies on both optical axes: it projects to the principal point
        assert np.allclose(uv[0], cam.K[:2, 2], atol=1e-9)


def test_projection_keeps_any_leading_shape():
    """Stacks of points (poses x samples) give the same numbers as the flat list, through the
    lens and back, and through the stereo pair (rectification and triangulation)."""
    rig = preset_rig(ROBOT_HEAD)
    rng = np.random.default_rng(5)
    X = points_in_view(rig.left, rng, n=60).reshape(3, 20, 3)
    for cam in rig.cameras:
        uv, z = cam.project(X)
        uv_flat, z_flat = cam.project(X.reshape(-1, 3))
        assert uv.shape == (3, 20, 2) and z.shape == (3, 20)
        assert np.array_equal(uv.reshape(-1, 2), uv_flat) and np.array_equal(z.ravel(), z_flat)
        pc = cam.to_cam(X)
        assert pc.shape == (3, 20, 3)
        assert np.allclose(cam.rays_from_pixels(uv), pc[..., :2] / pc[..., 2:3], atol=1e-9)
    uvl, _ = rig.left.project(X)
    uvr, _ = rig.right.project(X)
    assert np.abs(rig.triangulate(uvl, uvr) - X).max() < 1e-7
    rl, rr = rig.rectify_points(uvl, uvr)
    assert rl.shape == (3, 20, 2) and np.abs(rl[..., 1] - rr[..., 1]).max() < 1e-6
    with pytest.raises(ValueError, match="triangulate"):
        rig.triangulate(uvl, uvr[:2])
