"""What every renderer shares: the :class:`View` it returns, the :class:`Renderer` protocol,
the clip planes, and the :class:`Lens` that resamples a distortion-free render into the real
camera's image.

Lens: both backends render the camera's distortion-free *render camera*
(``models.camera.render_camera_for``) and, when the real camera has lens distortion,
resample with ``cv2.remap``: bilinear for RGB; nearest-neighbour for part ids (an id cannot
be interpolated; measured: silhouette centroids within 0.25 px of the closed form); for
depth, bilinear where the 2x2 source pixels lie within :data:`DEPTH_BLEND_MAX_M` of each
other (one smooth surface) and nearest elsewhere, so no depth is ever invented between two
surfaces.

Depth images are float32 metres along the optical axis; 0 means no surface (beyond zfar).
Part images are uint8 part ids (see ``Scene.part_names``); 0 means no surface.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from models.camera import distortion_maps, render_camera_for

#: Clip planes of every camera, m. The scene fixes MuJoCo's model extent to 1 m so that these
#: are MuJoCo's znear and zfar exactly (its clip planes are fractions of the extent).
ZNEAR_M, ZFAR_M = 0.01, 50.0

#: Largest depth spread of the 2x2 source pixels across which distorted depth is interpolated.
DEPTH_BLEND_MAX_M = 0.01


@dataclass
class View:
    """One camera's rendered buffers (row 0 is the top of the image)."""

    rgb: np.ndarray  # (H, W, 3) uint8
    depth_m: np.ndarray  # (H, W) float32, 0 = no surface
    parts: np.ndarray  # (H, W) uint8 part ids, 0 = none


class Lens:
    """Resampling from a camera's render camera to the camera itself (or nothing)."""

    def __init__(self, cam):
        self.cam = cam
        self.render_cam = render_camera_for(cam)
        self.maps = None if self.render_cam is cam else distortion_maps(cam, self.render_cam)
        if self.maps is not None:
            # top-left pixel of each bilinear 2x2 footprint (nearest of map - 0.5 = floor)
            self.maps_floor = (self.maps[0] - 0.5, self.maps[1] - 0.5)
            self._kernel = np.ones((2, 2), np.uint8)

    def apply(self, rgb, depth, parts) -> View:
        if self.maps is None:
            return View(rgb, depth, parts)
        mx, my = self.maps
        fx, fy = self.maps_floor
        rep = cv2.BORDER_REPLICATE
        near = cv2.remap(depth, mx, my, cv2.INTER_NEAREST, borderMode=rep)
        lin = cv2.remap(depth, mx, my, cv2.INTER_LINEAR, borderMode=rep)
        # 2x2 max/min anchored at the top-left pixel: dilate/erode with the anchor at (0, 0)
        hi = cv2.remap(cv2.dilate(depth, self._kernel, anchor=(0, 0), borderType=rep), fx, fy, cv2.INTER_NEAREST, borderMode=rep)
        lo = cv2.remap(cv2.erode(depth, self._kernel, anchor=(0, 0), borderType=rep), fx, fy, cv2.INTER_NEAREST, borderMode=rep)
        smooth = (lo > 0) & (hi - lo <= DEPTH_BLEND_MAX_M)
        return View(
            cv2.remap(rgb, mx, my, cv2.INTER_LINEAR, borderMode=rep),
            np.where(smooth, lin, near).astype(np.float32),
            cv2.remap(parts, mx, my, cv2.INTER_NEAREST, borderMode=rep),
        )


class Renderer(Protocol):
    """A rendering backend (:func:`sim.render.make_renderer` makes one). A context manager:
    GL resources are released by :meth:`close`. ``capture`` does the GL work of one view
    (in the simulation thread); ``develop`` turns a capture into a :class:`View` and may run
    in another thread; ``render`` is the two in one."""

    def __enter__(self) -> "Renderer": ...

    def __exit__(self, *exc) -> None: ...

    def close(self) -> None: ...

    def capture(self, data, index: int): ...

    def develop(self, capture) -> View: ...

    def render(self, data, index: int) -> View: ...
