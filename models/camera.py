"""Calibrated cameras and stereo rigs in the OpenCV convention.

Conventions (docs/ARCHITECTURE.md):
- Camera frame: x right, y down, z forward (OpenCV). ``world_from_cam`` is the 4x4 pose of
  the camera in the world; ``cam_from_world`` its inverse.
- Pixels: (u, v) = (column, row) with pixel *centres* at integer coordinates, so the centre
  of a W x H image is ((W-1)/2, (H-1)/2).
- Distortion: OpenCV's five-parameter model (k1, k2, p1, p2, k3) applied to normalised
  coordinates, exactly as ``cv2.projectPoints`` does.

MuJoCo renders pinhole images of any K without skew (its camera intrinsics: focal lengths
and principal-point offset in pixels), but no lens distortion. A camera with distortion is
produced by rendering a *render camera* with the same pose and focal lengths
(:func:`render_camera_for`) and resampling it with :func:`distortion_maps`. The conversion between a :class:`Camera` and a MuJoCo camera lives
in exactly two functions, :func:`camera_to_mujoco` and :func:`camera_from_mujoco`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

#: Rotation taking MuJoCo camera axes (x right, y up, looking down -z) to OpenCV camera
#: axes (x right, y down, looking down +z); it is its own inverse.
CV_FROM_MJ_CAM = np.diag([1.0, -1.0, -1.0])


def _frozen(a, shape=None, dtype=float) -> np.ndarray:
    out = np.array(a, dtype=dtype, copy=True)
    if shape is not None and out.shape != shape:
        raise ValueError(f"expected shape {shape}, got {out.shape}")
    out.setflags(write=False)
    return out


def look_at(eye_m, target_m, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``world_from_cam`` (4x4) of an OpenCV camera at ``eye_m`` looking at ``target_m``.

    The image's down direction (+y) is the projection of ``-up``. Raises ValueError when the
    viewing direction is parallel to ``up`` or eye and target coincide.
    """
    eye = np.asarray(eye_m, float)
    z = np.asarray(target_m, float) - eye
    n = np.linalg.norm(z)
    if n < 1e-12:
        raise ValueError("look_at: eye and target coincide")
    z /= n
    x = np.cross(z, np.asarray(up, float))
    nx = np.linalg.norm(x)
    if nx < 1e-9:
        raise ValueError("look_at: viewing direction is parallel to the up vector")
    x /= nx
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def rotation_about(axis, angle_rad: float) -> np.ndarray:
    """3x3 rotation by ``angle_rad`` about unit ``axis`` (right-handed)."""
    rvec = np.asarray(axis, float) / np.linalg.norm(axis) * angle_rad
    R, _ = cv2.Rodrigues(rvec)
    return R


def _fold_back_radius(dist) -> float:
    """The ideal normalised radius where the radial distortion of ``dist`` stops increasing."""
    k1, k2, _, _, k3 = dist
    if k1 == 0 and k2 == 0 and k3 == 0:
        return math.inf
    r = np.linspace(0, 4, 40001)[1:]
    r2 = r * r
    slope = 1 + 3 * k1 * r2 + 5 * k2 * r2 * r2 + 7 * k3 * r2 ** 3  # d/dr of the distorted radius
    bad = np.flatnonzero(slope <= 0)
    return float(r[bad[0] - 1]) if len(bad) else math.inf


def _points(a, k: int) -> np.ndarray:
    """``a`` as a float array of k-vectors: (..., k) kept, a single k-vector made (1, k)."""
    a = np.asarray(a, float)
    if a.ndim < 2:
        a = a.reshape(-1, k)
    if a.shape[-1] != k:
        raise ValueError(f"expected points with {k} coordinates in the last axis, got shape {a.shape}")
    return a


@dataclass(frozen=True)
class Camera:
    """A calibrated camera.

    Attributes:
        name: camera name (``left``, ``right``, ...).
        K: (3, 3) intrinsic matrix in pixels, ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``.
        dist: (5,) distortion ``k1 k2 p1 p2 k3`` (OpenCV order).
        world_from_cam: (4, 4) rigid pose of the camera frame in the world, metres.
        size_px: (width, height) in pixels.
    """

    name: str
    K: np.ndarray
    dist: np.ndarray
    world_from_cam: np.ndarray
    size_px: tuple[int, int]
    cam_from_world: np.ndarray = field(init=False, repr=False, compare=False)
    #: Largest ideal normalised radius the lens images: where the radial distortion
    #: ``r (1 + k1 r^2 + k2 r^4 + k3 r^6)`` stops increasing (inf without radial terms).
    #: Beyond it the polynomial folds back and would put far off-axis points inside the
    #: image; :meth:`project` and :meth:`lens_to_pixels` return NaN for them. Tangential
    #: terms are not considered. Computed once, on a grid of 1e-4 in r up to 4.
    max_radius: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        K = _frozen(self.K, (3, 3))
        dist = _frozen(self.dist if self.dist is not None else np.zeros(5))
        if dist.shape != (5,):
            raise ValueError(f"camera {self.name}: distortion must have 5 values (k1 k2 p1 p2 k3)")
        T = _frozen(self.world_from_cam, (4, 4))
        w, h = (int(v) for v in self.size_px)
        if w <= 0 or h <= 0:
            raise ValueError(f"camera {self.name}: image size must be positive, got {self.size_px}")
        if not (K[0, 0] > 0 and K[1, 1] > 0):
            raise ValueError(f"camera {self.name}: focal lengths must be positive")
        R = T[:3, :3]
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError(f"camera {self.name}: world_from_cam rotation is not a rotation")
        inv = np.eye(4)
        inv[:3, :3] = R.T
        inv[:3, 3] = -R.T @ T[:3, 3]
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", dist)
        object.__setattr__(self, "world_from_cam", T)
        object.__setattr__(self, "size_px", (w, h))
        object.__setattr__(self, "cam_from_world", _frozen(inv))
        object.__setattr__(self, "max_radius", _fold_back_radius(dist))

    # -- basic properties -------------------------------------------------------------
    @property
    def width(self) -> int:
        return self.size_px[0]

    @property
    def height(self) -> int:
        return self.size_px[1]

    @property
    def center_m(self) -> np.ndarray:
        return self.world_from_cam[:3, 3]

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.dist != 0))

    def check_lens(self):
        """Raise ValueError unless the lens model is one-to-one over the whole image, so that
        every pixel has a unique viewing ray (undistortion converges to it)."""
        if not self.has_distortion:
            return
        w, h = self.size_px
        border = np.array([[u, v] for u in (-0.5, (w - 1) / 2, w - 0.5) for v in (-0.5, (h - 1) / 2, h - 0.5)])
        xy_d = self.pixels_to_normalized(border)
        xy = self.undistort_normalized(xy_d)
        ok = np.all(np.isfinite(xy)) and np.abs(self.distort_normalized(xy) - xy_d).max() < 1e-9
        if not ok or np.hypot(xy[:, 0], xy[:, 1]).max() >= self.max_radius:
            raise ValueError(f"camera {self.name}: the lens distortion folds back inside the image "
                             "(the image corners have no unique viewing ray)")
        # each ray must be the one before the fold, and on the same side as its pixel
        if np.any(np.sign(np.round(xy, 12)) != np.sign(np.round(xy_d, 12))):
            raise ValueError(f"camera {self.name}: the lens distortion maps image corners to the wrong side")

    @property
    def is_renderable(self) -> bool:
        """True when MuJoCo can render this camera directly: no distortion, no skew."""
        return not self.has_distortion and self.K[0, 1] == 0

    def with_pose(self, world_from_cam) -> "Camera":
        return dataclasses.replace(self, world_from_cam=world_from_cam)

    def rvec_tvec(self) -> tuple[np.ndarray, np.ndarray]:
        """(rvec, tvec) of ``cam_from_world`` as ``cv2.projectPoints`` takes them."""
        rvec, _ = cv2.Rodrigues(self.cam_from_world[:3, :3])
        return rvec.ravel(), self.cam_from_world[:3, 3].copy()

    # -- projection -------------------------------------------------------------------
    # Every method takes points with any leading shape, (..., 3) or (..., 2), and keeps it (a
    # single point becomes (1, k)); the arithmetic is element-wise, so a stack of poses is
    # projected in one call.
    def to_cam(self, points_world) -> np.ndarray:
        """(..., 3) world points -> (..., 3) camera-frame points, metres."""
        p = _points(points_world, 3)
        return p @ self.cam_from_world[:3, :3].T + self.cam_from_world[:3, 3]

    def distort_normalized(self, xy) -> np.ndarray:
        """Apply the lens model to (..., 2) ideal normalised coordinates (x/z, y/z)."""
        xy = _points(xy, 2)
        k1, k2, p1, p2, k3 = self.dist
        x, y = xy[..., 0], xy[..., 1]
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=-1)

    def undistort_normalized(self, xy_d, iterations: int = 30) -> np.ndarray:
        """Invert :meth:`distort_normalized` on (..., 2) by Newton iteration from the distorted
        point itself (to ~1e-12 in normalised units inside the image for the presets; the
        root found is the one before the fold-back radius for every pixel of an image that
        :meth:`check_lens` accepts)."""
        xy_d = _points(xy_d, 2)
        if not self.has_distortion:
            return xy_d.copy()
        xy = xy_d.copy()
        eps = 1e-7
        for _ in range(iterations):
            f = self.distort_normalized(xy) - xy_d
            if np.max(np.abs(f), initial=0.0) < 1e-14:
                break
            jx = (self.distort_normalized(xy + [eps, 0]) - self.distort_normalized(xy - [eps, 0])) / (2 * eps)
            jy = (self.distort_normalized(xy + [0, eps]) - self.distort_normalized(xy - [0, eps])) / (2 * eps)
            a, b, c, d = jx[..., 0], jy[..., 0], jx[..., 1], jy[..., 1]
            det = a * d - b * c
            xy = xy - np.stack([(d * f[..., 0] - b * f[..., 1]) / det, (-c * f[..., 0] + a * f[..., 1]) / det], -1)
        return xy

    def normalized_to_pixels(self, xy) -> np.ndarray:
        """(..., 2) normalised coordinates -> pixels through K only (no lens)."""
        xy = _points(xy, 2)
        K = self.K
        u = K[0, 0] * xy[..., 0] + K[0, 1] * xy[..., 1] + K[0, 2]
        v = K[1, 1] * xy[..., 1] + K[1, 2]
        return np.stack([u, v], axis=-1)

    def pixels_to_normalized(self, uv) -> np.ndarray:
        """(..., 2) pixels -> (distorted) normalised coordinates through K^-1 only."""
        uv = _points(uv, 2)
        K = self.K
        y = (uv[..., 1] - K[1, 2]) / K[1, 1]
        x = (uv[..., 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
        return np.stack([x, y], axis=-1)

    def lens_to_pixels(self, xy) -> np.ndarray:
        """(..., 2) ideal normalised coordinates -> (..., 2) pixels through the lens; NaN
        beyond :attr:`max_radius` (the lens does not image those directions)."""
        xy = _points(xy, 2)
        if not self.has_distortion:
            return self.normalized_to_pixels(xy)
        beyond = np.hypot(xy[..., 0], xy[..., 1]) > self.max_radius
        d = self.distort_normalized(xy)
        d[beyond] = np.nan
        return self.normalized_to_pixels(d)

    def rays_from_pixels(self, uv) -> np.ndarray:
        """(..., 2) pixels -> (..., 2) ideal normalised coordinates (x/z, y/z) of their
        viewing rays (lens undone)."""
        return self.undistort_normalized(self.pixels_to_normalized(uv))

    def project(self, points_world, distorted: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Project (..., 3) world points.

        Returns ``(uv, z)``: (..., 2) pixel coordinates (distorted by the lens model unless
        ``distorted=False``, which gives the ideal pinhole pixel with the same K) and (...,)
        depth along the optical axis in metres. Points behind the camera (z <= 0) get NaN
        pixel coordinates; so do, when distorted, points beyond the lens's
        :attr:`max_radius` (the lens does not image them).
        """
        pc = self.to_cam(points_world)
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = pc[..., :2] / z[..., None]
        xy[z <= 0] = np.nan
        if distorted and self.has_distortion:
            beyond = np.hypot(xy[..., 0], xy[..., 1]) > self.max_radius
            xy = self.distort_normalized(xy)
            xy[beyond] = np.nan
        return self.normalized_to_pixels(xy), z

    def in_image(self, uv) -> np.ndarray:
        """(...,) bool: pixel coordinates inside the image (pixel centres 0..W-1, so the image
        spans [-0.5, W-0.5) x [-0.5, H-0.5))."""
        uv = _points(uv, 2)
        w, h = self.size_px
        with np.errstate(invalid="ignore"):
            return (uv[..., 0] >= -0.5) & (uv[..., 0] < w - 0.5) & (uv[..., 1] >= -0.5) & (uv[..., 1] < h - 0.5)

    def undistort_pixels(self, uv) -> np.ndarray:
        """Distorted pixel coordinates -> ideal pinhole pixel coordinates (same K)."""
        return self.normalized_to_pixels(self.rays_from_pixels(uv))


#: Largest render, in pixels a side (llvmpipe's framebuffer limit is 16384).
MAX_RENDER_PX = 8192


def render_camera_for(cam: Camera, margin_px: int = 2) -> Camera:
    """The distortion-free camera MuJoCo renders so that ``cam``'s image can be resampled
    from it: same pose and focal lengths, an image just large enough (plus ``margin_px``) to
    cover every pixel of ``cam`` after undistortion, and a principal point shifted by whole
    pixels only. Returns ``cam`` itself when it has no distortion.

    Why whole pixels: part ids and depth are resampled nearest-neighbour (an id cannot be
    interpolated); with an integer shift, the undistorted part of the mapping lands exactly on
    pixel centres, and only the lens warp itself is quantised (measured: silhouette centroids
    within 0.25 px of the closed form, with no systematic shift)."""
    if cam.is_renderable:
        return cam
    if cam.K[0, 1] != 0:
        raise ValueError(f"camera {cam.name}: skewed pixels cannot be rendered")
    cam.check_lens()
    w, h = cam.size_px
    u = np.arange(-0.5, w, 0.5)
    v = np.arange(-0.5, h, 0.5)
    border = np.concatenate([
        np.stack([u, np.full_like(u, -0.5)], 1), np.stack([u, np.full_like(u, h - 0.5)], 1),
        np.stack([np.full_like(v, -0.5), v], 1), np.stack([np.full_like(v, w - 0.5), v], 1),
    ])
    ideal = cam.normalized_to_pixels(cam.undistort_normalized(cam.pixels_to_normalized(border)))
    left = int(math.ceil(-ideal[:, 0].min())) + margin_px  # extra columns left of column 0
    top = int(math.ceil(-ideal[:, 1].min())) + margin_px
    rw = left + int(math.ceil(ideal[:, 0].max())) + margin_px + 1
    rh = top + int(math.ceil(ideal[:, 1].max())) + margin_px + 1
    if rw > MAX_RENDER_PX or rh > MAX_RENDER_PX or rw * rh > 16 * w * h:
        raise ValueError(f"camera {cam.name}: the lens needs a {rw}x{rh} undistorted render to cover its image "
                         f"(at most {MAX_RENDER_PX} px a side and 16 times the image); the field of view is too wide")
    K = cam.K.copy()
    K[0, 2] += left
    K[1, 2] += top
    return Camera(cam.name + "_render", K, np.zeros(5), cam.world_from_cam, (rw, rh))


def distortion_maps(cam: Camera, render_cam: Camera) -> tuple[np.ndarray, np.ndarray]:
    """``cv2.remap`` tables (float32, shape (H, W)) giving, for every pixel of ``cam``, where
    to sample the ideal image rendered by ``render_cam`` (same pose)."""
    w, h = cam.size_px
    uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    uv = np.stack([uu.ravel(), vv.ravel()], 1)
    xy = cam.undistort_normalized(cam.pixels_to_normalized(uv))
    src = render_cam.normalized_to_pixels(xy)
    return src[:, 0].reshape(h, w).astype(np.float32), src[:, 1].reshape(h, w).astype(np.float32)


# -- the one conversion to and from MuJoCo ------------------------------------------------
#: Pixel pitch given to MuJoCo cameras. MuJoCo takes intrinsics in length units over a
#: sensor size; any pitch gives the same image, this one keeps the numbers readable.
MJ_PIXEL_PITCH_M = 1e-5


def camera_to_mujoco(cam: Camera) -> dict:
    """MuJoCo camera attributes (world frame) rendering the distortion-free camera ``cam``.

    Returns ``{"pos", "quat" (w x y z), "resolution", "sensor_size", "focal_pixel",
    "principal_pixel"}``. Measured on MuJoCo 4.0: the optical axis lands at pixel
    ``((W-1)/2 - px, (H-1)/2 - py)`` for ``principal_pixel = (px, py)`` in the pixel-centre
    convention, so ``px = (W-1)/2 - cx`` and ``py = (H-1)/2 - cy``.
    """
    if not cam.is_renderable:
        raise ValueError(f"camera {cam.name}: MuJoCo renders no lens distortion; use render_camera_for")
    R_mj = cam.world_from_cam[:3, :3] @ CV_FROM_MJ_CAM
    quat = np.zeros(4)
    import mujoco

    mujoco.mju_mat2Quat(quat, R_mj.ravel())
    w, h = cam.size_px
    K = cam.K
    return {
        "pos": cam.world_from_cam[:3, 3].copy(), "quat": quat, "resolution": [w, h],
        "sensor_size": [w * MJ_PIXEL_PITCH_M, h * MJ_PIXEL_PITCH_M],
        "focal_pixel": [K[0, 0], K[1, 1]],
        "principal_pixel": [(w - 1) / 2 - K[0, 2], (h - 1) / 2 - K[1, 2]],
    }


def camera_from_mujoco(model, data, cam_id: int, *, size_px=None, name: str | None = None) -> Camera:
    """The :class:`Camera` that MuJoCo camera ``cam_id`` renders in the current ``data``
    (uses ``data.cam_xpos``/``cam_xmat``, so run kinematics first). Cameras given by intrinsics
    use their own resolution; ``fovy`` cameras need ``size_px``."""
    import mujoco

    sensor = model.cam_sensorsize[cam_id]
    if sensor[0] > 0:
        w, h = (int(v) for v in model.cam_resolution[cam_id])
        fx_l, fy_l, px_l, py_l = model.cam_intrinsic[cam_id]
        sx, sy = w / sensor[0], h / sensor[1]
        K = np.array([[fx_l * sx, 0, (w - 1) / 2 - px_l * sx], [0, fy_l * sy, (h - 1) / 2 - py_l * sy], [0, 0, 1.0]])
    else:
        if size_px is None:
            raise ValueError("camera_from_mujoco: a fovy camera needs size_px")
        w, h = size_px
        f = h / (2 * math.tan(math.radians(float(model.cam_fovy[cam_id])) / 2))
        K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = data.cam_xmat[cam_id].reshape(3, 3) @ CV_FROM_MJ_CAM
    T[:3, 3] = data.cam_xpos[cam_id]
    nm = name or mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, cam_id)
    return Camera(nm, K, np.zeros(5), T, (w, h))


# -- stereo ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Rectification:
    """What ``cv2.stereoRectify`` returns (alpha=0, CALIB_ZERO_DISPARITY)."""

    R1: np.ndarray
    R2: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    Q: np.ndarray


@dataclass(frozen=True)
class StereoRig:
    """Two cameras of the same image size; ``left`` is the reference camera."""

    left: Camera
    right: Camera

    def __post_init__(self):
        if self.left.size_px != self.right.size_px:
            raise ValueError("stereo rig: left and right image sizes differ")

    @property
    def cameras(self) -> tuple[Camera, Camera]:
        return (self.left, self.right)

    @property
    def right_from_left(self) -> np.ndarray:
        return self.right.cam_from_world @ self.left.world_from_cam

    @property
    def baseline_m(self) -> float:
        return float(np.linalg.norm(self.right.center_m - self.left.center_m))

    def rectification(self) -> Rectification:
        T = self.right_from_left
        R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(
            self.left.K, self.left.dist.reshape(1, 5), self.right.K, self.right.dist.reshape(1, 5), self.left.size_px,
            T[:3, :3].copy(), T[:3, 3].reshape(3, 1).copy(), flags=cv2.CALIB_ZERO_DISPARITY, alpha=0,
        )
        return Rectification(*(_frozen(m) for m in (R1, R2, P1, P2, Q)))

    def rectify_points(self, uv_left, uv_right, rect: Rectification | None = None):
        """Distorted pixel coordinates (..., 2) -> rectified pixel coordinates (..., 2) in each
        camera."""
        rect = rect or self.rectification()
        out = []
        for cam, uv, R, P in ((self.left, uv_left, rect.R1, rect.P1), (self.right, uv_right, rect.R2, rect.P2)):
            uv = _points(uv, 2)
            xy = cam.rays_from_pixels(uv.reshape(-1, 2))
            ray = np.column_stack([xy, np.ones(len(xy))]) @ R.T
            p = ray @ P[:, :3].T
            out.append((p[:, :2] / p[:, 2:3]).reshape(uv.shape))
        return out[0], out[1]

    def triangulate(self, uv_left, uv_right) -> np.ndarray:
        """Linear (DLT) triangulation of (..., 2) distorted pixel pairs -> (..., 3) world points."""
        uv_left, uv_right = _points(uv_left, 2), _points(uv_right, 2)
        if uv_left.shape != uv_right.shape:
            raise ValueError(f"triangulate: {uv_left.shape} left pixels against {uv_right.shape} right ones")
        P = [cam.cam_from_world[:3, :] for cam in self.cameras]
        xl = self.left.rays_from_pixels(uv_left.reshape(-1, 2))
        xr = self.right.rays_from_pixels(uv_right.reshape(-1, 2))
        X = cv2.triangulatePoints(P[0], P[1], xl.T, xr.T)
        return (X[:3] / X[3]).T.reshape(uv_left.shape[:-1] + (3,))


# -- presets from the report ----------------------------------------------------------------
#: Robot head of the attached ICRA paper (section 2.1): two Point Grey Dragonfly cameras,
#: 640x480, 4 mm M12 micro lenses "with significant radial distortion" that show a whole
#: person at 2-3 m. Dragonfly pixels are 7.4 um, so f = 4 mm / 7.4 um = 540.5 px (a 61 x 48
#: degree field of view). The baseline is that of the ARMAR-III head's wide-angle pair, 90 mm.
#: The distortion coefficients are typical of a 4 mm M12 lens on a 1/3" sensor (about 13 %
#: barrel at the image corners); the paper does not publish its calibration.
ROBOT_HEAD = {
    "size_px": (640, 480),
    "focal_px": 540.5,
    "principal_offset_px": (3.2, -2.4),
    "distortion": (-0.32, 0.12, 0.0005, -0.0003, -0.02),
    "baseline_m": 0.09,
    "toe_in_deg": 0.0,
}
#: External binocular pair of the grasp study (section 3.3, Figures 3.21-3.22): 30 fps,
#: looking at the table from an observation point "similar to the viewpoint of a humanoid
#: robot". The report gives no optics; we choose an 8 mm-class lens (f = 800 px at 640x480,
#: a 44 x 33 degree view), a 0.20 m baseline whose optical axes converge on the scenario's
#: look-at point (``toe_in_deg: converge``), and negligible distortion (a pinhole), which
#: makes it render without a remap.
GRASP_LAB = {
    "size_px": (640, 480),
    "focal_px": 800.0,
    "principal_offset_px": (0.0, 0.0),
    "distortion": (0.0, 0.0, 0.0, 0.0, 0.0),
    "baseline_m": 0.20,
    "toe_in_deg": "converge",
}
RIG_PRESETS = {"robot-head": ROBOT_HEAD, "grasp-lab": GRASP_LAB}


def make_stereo_rig(
    world_from_rig,
    size_px,
    focal_px: float,
    *, baseline_m: float,
    distortion=(0, 0, 0, 0, 0),
    principal_offset_px=(0.0, 0.0),
    toe_in_deg: float = 0.0,
) -> StereoRig:
    """Build a stereo rig whose frame ``world_from_rig`` (OpenCV axes: x to the right camera,
    y down, z forward) sits midway between the two optical centres. Each camera turns
    inwards by ``toe_in_deg`` about the rig's y axis. Both cameras share the intrinsics."""
    w, h = (int(v) for v in size_px)
    K = np.array([
        [focal_px, 0, (w - 1) / 2 + principal_offset_px[0]],
        [0, focal_px, (h - 1) / 2 + principal_offset_px[1]],
        [0, 0, 1.0],
    ])
    world_from_rig = np.asarray(world_from_rig, float)
    cams = []
    for name, sign in (("left", -1.0), ("right", 1.0)):
        rig_from_cam = np.eye(4)
        # the left camera turns right (towards +x), the right one left
        rig_from_cam[:3, :3] = rotation_about([0, 1, 0], -sign * math.radians(toe_in_deg))
        rig_from_cam[0, 3] = sign * baseline_m / 2
        cams.append(Camera(name, K, np.asarray(distortion, float), world_from_rig @ rig_from_cam, (w, h)))
    return StereoRig(*cams)
