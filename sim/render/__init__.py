"""Rendering: per camera an RGB image, metric depth along the optical axis, and part ids.

Two backends draw the same :class:`~sim.scene.Scene` with the same calibration:
:mod:`.mujoco_backend` (default, MuJoCo's OpenGL renderer) and :mod:`.pyrender_backend`, an
independent rasteriser used to cross-check; :mod:`.tessellation` gives pyrender MuJoCo's own
meshes of its primitives. What they share (the :class:`~.base.View`, the
:class:`~.base.Renderer` protocol, the clip planes and the lens resampling) is in :mod:`.base`.
"""

from __future__ import annotations

from .base import ZFAR_M, ZNEAR_M, Renderer, View
from .mujoco_backend import MujocoRenderer, gl_backend

__all__ = ["BACKENDS", "ZFAR_M", "ZNEAR_M", "MujocoRenderer", "Renderer", "View", "gl_backend", "make_renderer"]

BACKENDS = ("mujoco", "pyrender")


def make_renderer(scene, backend: str = "mujoco", quality: str = "fast") -> Renderer:
    """The renderer for ``backend`` (``mujoco`` or ``pyrender``)."""
    if backend == "mujoco":
        return MujocoRenderer(scene, quality)
    if backend == "pyrender":
        from .pyrender_backend import PyrenderRenderer

        return PyrenderRenderer(scene, quality)
    raise ValueError(f"unknown render backend {backend!r} (mujoco or pyrender)")
