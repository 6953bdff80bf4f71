"""Camera motion for the skin-colour tracker (report section 2.3: hands and faces "in the field
of view of a possibly moving camera").

**With odometry** (the rig's pose per frame, which the harness declares as a robot knows its
own head pose): between two frames the camera turns by ``R = cam_from_world(t) @
world_from_cam(t-1)``; for a rotation about the optical centre every image point moves by the
homography ``K R K^-1`` of the ideal (undistorted) image. The lens's distortion is handled
exactly: a pixel is undistorted into its ray, the ray rotated, and the result projected
through the lens again. The robot head pans about the vertical through the rig's centre, so
the left camera's centre also moves (4.5 cm x the angle); that translation is left out: for
a person 1.3 m away a pan of 1.3 degrees a frame (40 deg/s) moves the centre 1 mm, under
half a pixel of parallax. :func:`source_maps` gives, for every pixel of the new image, where
it was in the old one (to resample the background model), computed on a grid of
:data:`GRID_PX` and interpolated (the map is smooth); :func:`moved_points` carries points of
the old image into the new one (the hypotheses' pixels and centres).

**Without odometry**, :class:`GlobalMotion` detects that the image as a whole moves: phase
correlation (OpenCV) of consecutive grey frames reduced to :data:`DETECT_WIDTH` pixels wide,
whose peak is the dominant shift (the background's, when the people cover less of the image
than the background). A shift of at least ``min_shift_px`` per frame (pixels of a 640 px wide
image, scaled with the width) with a peak response of at least ``min_response`` counts as
camera motion; the tracker then
treats its background model as unknown and falls back to colour alone until the background
has been learned again (:class:`trackers.blobs.layer1.BackgroundModel`).
"""

from __future__ import annotations

import cv2
import numpy as np

GRID_PX = 16
DETECT_WIDTH = 160


def _rays(cam, uv) -> np.ndarray:
    xy = cam.undistort_normalized(cam.pixels_to_normalized(np.asarray(uv, float).reshape(-1, 2)))
    return np.c_[xy, np.ones(len(xy))]


def _project(cam, rays_cam) -> np.ndarray:
    z = rays_cam[:, 2:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = rays_cam[:, :2] / z
    uv = cam.normalized_to_pixels(cam.distort_normalized(xy))
    uv[(z[:, 0] <= 1e-9)] = np.nan
    return uv


def rotation_between(cam_from, cam_to) -> np.ndarray:
    """``to_from_from`` (3, 3): the rotation taking directions in ``cam_from``'s frame into
    ``cam_to``'s (the cameras' ``world_from_cam`` poses)."""
    return np.asarray(cam_to.world_from_cam, float)[:3, :3].T @ np.asarray(cam_from.world_from_cam, float)[:3, :3]


def rotation_angle_deg(R) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))))


def moved_points(cam_prev, cam_cur, uv_prev) -> np.ndarray:
    """Pixels (n, 2) of the previous image carried into the current one (module docstring);
    NaN where the point turns behind the camera."""
    R = rotation_between(cam_prev, cam_cur)
    return _project(cam_cur, _rays(cam_prev, uv_prev) @ R.T)


_GRID_CACHE: dict = {}


def _grid(cam, grid_px: int):
    """The node pixels of a ``grid_px`` grid over ``cam``'s image, their rays (the lens
    inverted once per camera model) and the remap tables that interpolate node values onto
    every pixel (bilinear between nodes)."""
    key = (tuple(np.round(cam.K.ravel(), 9)), tuple(np.round(cam.dist, 12)), tuple(cam.size_px), grid_px)
    g = _GRID_CACHE.get(key)
    if g is None:
        w, h = cam.size_px
        nu, nv = -(-(w - 1) // grid_px) + 1, -(-(h - 1) // grid_px) + 1
        uu, vv = np.meshgrid(np.arange(nu) * float(grid_px), np.arange(nv) * float(grid_px))
        rays = _rays(cam, np.c_[uu.ravel(), vv.ravel()])
        qx, qy = np.meshgrid(np.arange(w, dtype=np.float32) / grid_px, np.arange(h, dtype=np.float32) / grid_px)
        g = _GRID_CACHE[key] = ((nv, nu), rays, qx, qy)
        if len(_GRID_CACHE) > 8:
            _GRID_CACHE.pop(next(iter(_GRID_CACHE)))
    return g


def source_maps(cam_prev, cam_cur, grid_px: int = GRID_PX) -> tuple[np.ndarray, np.ndarray]:
    """``cv2.remap`` tables (H, W) float32: for every pixel of the current image, its
    position in the previous image (module docstring): exact at the nodes of a ``grid_px``
    grid, bilinear between them (the map is smooth: tests/test_blob_motion.py)."""
    shape, rays, qx, qy = _grid(cam_cur, grid_px)
    R = rotation_between(cam_cur, cam_prev)
    src = _project(cam_prev, rays @ R.T)
    src = np.nan_to_num(src, nan=-1e6).astype(np.float32)
    mx = cv2.remap(src[:, 0].reshape(shape), qx, qy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    my = cv2.remap(src[:, 1].reshape(shape), qx, qy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return mx, my


class GlobalMotion:
    """Detects that the whole image moves between consecutive frames (module docstring)."""

    def __init__(self, min_shift_px: float = 1.0, min_response: float = 0.05):
        self.min_shift_px, self.min_response = min_shift_px, min_response
        self.prev = None
        self.window = None
        self.last_shift = (0.0, 0.0)
        self.last_response = 0.0

    def moving(self, rgb) -> bool:
        """Whether the image moved since the previous call's (the first call: no)."""
        h, w = rgb.shape[:2]
        k = DETECT_WIDTH / w
        g = cv2.resize(cv2.cvtColor(np.ascontiguousarray(rgb, np.uint8), cv2.COLOR_RGB2GRAY), None, fx=k, fy=k,
                       interpolation=cv2.INTER_AREA).astype(np.float32)
        prev, self.prev = self.prev, g
        if prev is None or prev.shape != g.shape:
            return False
        if self.window is None or self.window.shape != g.shape:
            self.window = cv2.createHanningWindow(g.shape[::-1], cv2.CV_32F)
        (dx, dy), resp = cv2.phaseCorrelate(prev, g, self.window)
        self.last_shift, self.last_response = (dx / k, dy / k), float(resp)
        return bool(np.hypot(dx, dy) / k >= self.min_shift_px * w / 640.0 and resp >= self.min_response)
