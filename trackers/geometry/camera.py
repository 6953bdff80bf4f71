"""The camera as a tracker sees it: intrinsics, OpenCV lens model and pose, from calibration.

Frames: OpenCV's camera frame (x right, y down, z forward); ``cam_from_world`` (4, 4) maps
world points into it. Pixels (u, v) = (column, row), pixel centres at integer coordinates.
Distortion: OpenCV's ``k1 k2 p1 p2 k3`` applied to normalised coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraModel:
    """K (3, 3), dist (5,), cam_from_world (4, 4), size_px (width, height)."""

    K: np.ndarray
    dist: np.ndarray
    cam_from_world: np.ndarray
    size_px: tuple

    @classmethod
    def from_calibration(cls, cam) -> CameraModel:
        """From any calibrated camera with ``K``, ``dist``, ``world_from_cam`` and ``size_px``
        (a sequence's calibration, as the rig gives it to a tracker)."""
        return cls(np.array(cam.K, float), np.array(cam.dist, float), np.linalg.inv(np.array(cam.world_from_cam, float)),
                   tuple(int(v) for v in cam.size_px))

    def distort(self, xy) -> np.ndarray:
        """Normalised (..., 2) -> distorted normalised (..., 2)."""
        if not np.any(self.dist):
            return np.asarray(xy, float)
        k1, k2, p1, p2, k3 = self.dist
        x, y = xy[..., 0], xy[..., 1]
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        return np.stack([x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
                         y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y], -1)

    def to_pixels(self, xy) -> np.ndarray:
        """Normalised (..., 2) (undistorted) -> pixels (..., 2) through the lens."""
        d = self.distort(np.asarray(xy, float))
        K = self.K
        return np.stack([K[0, 0] * d[..., 0] + K[0, 1] * d[..., 1] + K[0, 2], K[1, 1] * d[..., 1] + K[1, 2]], -1)

    def undistort(self, xy_d, iterations: int = 20) -> np.ndarray:
        """Distorted normalised (..., 2) -> normalised (..., 2), by fixed-point iteration
        (as OpenCV's undistortPoints); exact for a distortion-free camera."""
        xy_d = np.asarray(xy_d, float)
        if not np.any(self.dist):
            return xy_d.copy()
        xy = xy_d.copy()
        for _ in range(iterations):
            xy = xy - (self.distort(xy) - xy_d)
        return xy

    def pixels_to_normalised(self, uv) -> np.ndarray:
        """Pixels (..., 2) -> undistorted normalised coordinates (..., 2)."""
        uv = np.asarray(uv, float)
        K = self.K
        y = (uv[..., 1] - K[1, 2]) / K[1, 1]
        x = (uv[..., 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
        return self.undistort(np.stack([x, y], -1))

    def to_cam(self, X_world) -> np.ndarray:
        X = np.asarray(X_world, float)
        return X @ self.cam_from_world[:3, :3].T + self.cam_from_world[:3, 3]

    def project(self, X_world) -> np.ndarray:
        """World points (..., 3) -> pixels (..., 2) (NaN behind the camera)."""
        Xc = self.to_cam(X_world)
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = np.where((Xc[..., 2] > 0)[..., None], Xc[..., :2] / Xc[..., 2:3], np.nan)
        return self.to_pixels(xy)
