"""Camera motion and depth for the skin-blob tracker (trackers/blobs/motion.py, depth.py)
against closed forms: a rotation about the optical centre maps pixels by K R K^-1 (no
distortion), and OpenCV's own distortion model for the lens."""

import cv2
import numpy as np
import pytest

from models.camera import Camera, look_at, rotation_about
from trackers.blobs import motion
from trackers.blobs.layer1 import BackgroundModel


def _cams(dist=(0, 0, 0, 0, 0), angle_deg=3.0):
    K = np.array([[540.5, 0, 322.7], [0, 540.5, 237.1], [0, 0, 1.0]])
    W0 = look_at([1.3, 0, 1.45], [0, 0, 1.25])
    R = np.eye(4)
    R[:3, :3] = rotation_about([0, 0, 1], np.radians(angle_deg))
    W1 = W0.copy()
    W1[:3, :3] = R[:3, :3] @ W0[:3, :3]  # turned about the vertical through its own centre
    return Camera("a", K, np.array(dist, float), W0, (640, 480)), Camera("b", K, np.array(dist, float), W1, (640, 480))


def test_moved_points_are_the_rotation_homography():
    a, b = _cams()
    uv = np.random.default_rng(0).uniform([0, 0], [639, 479], (200, 2))
    Rba = b.world_from_cam[:3, :3].T @ a.world_from_cam[:3, :3]
    Hm = a.K @ Rba @ np.linalg.inv(a.K)
    want = cv2.perspectiveTransform(uv.reshape(-1, 1, 2), Hm).reshape(-1, 2)
    assert np.abs(motion.moved_points(a, b, uv) - want).max() < 1e-6


def test_source_maps_invert_moved_points_with_a_distorted_lens():
    """With the robot head's lens: a point carried into the new view and looked up in the maps
    comes back to where it was (the maps are a 16 px grid interpolated: 0.05 px here)."""
    a, b = _cams(dist=(-0.32, 0.12, 0.0005, -0.0003, -0.02))
    mx, my = motion.source_maps(a, b)
    uv = np.random.default_rng(1).uniform([100, 80], [540, 400], (300, 2))
    new = motion.moved_points(a, b, uv)
    inside = (new[:, 0] > 1) & (new[:, 0] < 638) & (new[:, 1] > 1) & (new[:, 1] < 478)
    back = np.stack([cv2.remap(m, new[inside, 0].astype(np.float32).reshape(-1, 1), new[inside, 1].astype(np.float32).reshape(-1, 1),
                               cv2.INTER_LINEAR).ravel() for m in (mx, my)], 1)
    assert inside.sum() > 200
    assert np.abs(back - uv[inside]).max() < 0.05
    # and OpenCV's projection agrees with the lens model used for the mapping
    X = np.c_[np.random.default_rng(2).normal(0, 0.3, (50, 2)), np.full(50, 2.0)]
    cv_uv = cv2.projectPoints(X, np.zeros(3), np.zeros(3), a.K, a.dist)[0].reshape(-1, 2)
    assert np.abs(motion._project(a, X) - cv_uv).max() < 1e-6


def test_a_warped_background_sees_no_foreground_in_a_turned_view():
    """A textured wall seen before and after a 2 degree turn: the still-camera model calls much
    of the turned view foreground, the warped model almost none (the new strip at the border
    is relearned, never foreground)."""
    a, b = _cams(angle_deg=2.0)
    rng = np.random.default_rng(3)
    tex = cv2.GaussianBlur(rng.uniform(0, 255, (900, 1400)).astype(np.float32), (0, 0), 4)
    tex = cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX)

    def view(cam):
        """The wall as a panorama far away: each pixel looks the texture up by its ray's
        azimuth and elevation."""
        uu, vv = np.meshgrid(np.arange(640.0), np.arange(480.0))
        rays = motion._rays(cam, np.c_[uu.ravel(), vv.ravel()]) @ cam.world_from_cam[:3, :3].T
        az = np.angle(-rays[:, 0] - 1j * rays[:, 1])  # 0 straight ahead (the camera looks along -x)
        el = rays[:, 2] / np.linalg.norm(rays[:, :2], axis=1)
        col = (700 + 900 * az).astype(np.float32).reshape(480, 640)
        row = (450 + 900 * el).astype(np.float32).reshape(480, 640)
        g = cv2.remap(tex, col, row, cv2.INTER_LINEAR)
        return np.dstack([g] * 3).astype(np.uint8)

    va, vb = view(a), view(b)
    still, warped = BackgroundModel(), BackgroundModel()
    for _ in range(6):
        still.apply(va)
        warped.apply(va)
    warped.warp(*motion.source_maps(a, b))
    fg_still, fg_warped = still.apply(vb), warped.apply(vb)
    assert fg_still.mean() > 0.2
    assert fg_warped.mean() < 0.01
    known = warped.known()
    assert known is not None and 0.9 < known.mean() < 1.0  # the strip that came into view is relearning
    assert still.known() is None


def test_global_motion_detects_a_shifted_image_and_not_a_still_one():
    rng = np.random.default_rng(4)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (480, 700)).astype(np.float32), (0, 0), 3).astype(np.uint8)
    gm = motion.GlobalMotion(min_shift_px=1.0)
    f0 = np.dstack([base[:, :640]] * 3)
    assert not gm.moving(f0)
    assert not gm.moving(f0.copy())
    f1 = np.dstack([base[:, 8:648]] * 3)  # the scene moved 8 px to the left
    assert gm.moving(f1)
    assert gm.last_shift[0] == pytest.approx(-8, abs=1.0)


def test_the_tracker_follows_a_panning_head_with_and_without_odometry(tmp_path):
    """The skin-blob scene at 160x120 while the head pans 20 degrees at 20 deg/s: the
    still-camera tracker (camera_motion=none) sees the moving background as skin-coloured
    foreground, the default tracker does not, with the declared odometry and without it
    (measured: MOTA 1.0 both ways against 0.8 or less still; 0.9 leaves a few frames of
    rendering differences)."""
    from conftest import REPO

    from sim import scenario
    from sim.harness.scoring import score
    from sim.harness.tracking import track
    from sim.simulate import generate

    small = ["rig.size_px=[160,120]", "rig.focal_px=135", "duration_s=2.5"]
    pan = ["rig.pan_start_s=1.0", "rig.pan_rate_deg_s=20", "rig.pan_max_deg=20"]
    seq = generate(scenario.load(REPO / "scenarios/blobs/face_hands.yaml", overrides=small + pan), tmp_path / "s",
                   log=lambda s: None)
    train = generate(scenario.load(REPO / "scenarios/blobs/face_hands.yaml", overrides=small, seed=7), tmp_path / "t",
                     log=lambda s: None)
    got = {}
    for name, params, odo in (("still", {"camera_motion": "none"}, True), ("odometry", {}, True), ("detected", {}, False)):
        res = track("skin-blobs", seq, tmp_path / f"{name}.json", train=train, params=params, odometry=odo)
        got[name] = score(res, tmp_path / name)
    assert got["odometry"]["mota"] >= 0.9 and got["odometry"]["idf1"] >= 0.9
    assert got["detected"]["mota"] >= 0.9
    assert got["still"]["false_positives"] > got["odometry"]["false_positives"] + 10
