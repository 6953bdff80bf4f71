"""MuJoCo's OpenGL renderer, the default backend: per camera an RGB image, metric depth along
the optical axis, and part ids (:class:`sim.render.base.View`).

Quality presets (pyrender always anti-aliases colour, see its module):
- ``fast`` (the default): anti-aliased RGB by supersampling: the colour pass is drawn at
  :data:`SUPERSAMPLE` times the width and height and box-filtered down (each output pixel the
  mean of a 2x2 grid of samples); no shadows, no reflections;
- ``high``: the same with shadows;
- ``draft``: no anti-aliasing (jagged edges), no shadows: the fastest (BENCHMARKS.md).

Either way RGB and segmentation are two render passes: the part ids and the depth come from a
separate pass at the output size without anti-aliasing, because averaged id colours at an edge
would be wrong ids and an averaged depth a depth of nothing; depth is read from that pass.
So the part-id and depth images are exact, pixel for pixel, while the RGB image's edges are
smooth. The downsampling runs in :meth:`MujocoRenderer.develop` (the writer threads), not on
the rendering thread.

Why supersampling and not MuJoCo's multisampling (``offsamples``): on llvmpipe, the software
OpenGL of a machine without a GPU, the two cost about the same (per 640x480 view, both passes:
15 ms without anti-aliasing, 25 ms with 4x multisampling, 27 ms with 2x2 supersampling; in
the generation pipeline, where the writer threads share the two cores, the whole job ran at
the same rate with either). Supersampling also smooths what multisampling leaves aliased (the
wall's and the skin's textures, specular highlights), needs no multisample framebuffer, and is
exactly testable: the image equals a render at twice the size averaged over 2x2 blocks
(tests/test_render.py). (Until the realistic-hand release ``fast`` rendered RGB without
anti-aliasing, as ``draft`` does now; then for one release with 4x multisampling.)
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from .base import Lens, View


#: Supersampling factor per axis of the RGB pass (fast and high).
SUPERSAMPLE = 2
QUALITIES = ("draft", "fast", "high")


def gl_backend() -> str:
    """The OpenGL platform MuJoCo renders with (``egl``, ``osmesa`` or ``glfw``)."""
    return mujoco.GLContext.__module__.rsplit(".", 1)[-1] if hasattr(mujoco, "GLContext") else "none"


class MujocoRenderer:
    """Renders the scene's stereo cameras with MuJoCo. Use as a context manager (MuJoCo's GL
    resources must be released explicitly: OSMesa prints errors from destructors at exit otherwise)."""

    def __init__(self, scene, quality: str = "fast"):
        if quality not in QUALITIES:
            raise ValueError(f"unknown render quality {quality!r} ({', '.join(QUALITIES)})")
        self.scene, self.quality = scene, quality
        model = scene.model
        self.lenses = [Lens(c) for c in scene.cameras]
        self._ss = 1 if quality == "draft" else SUPERSAMPLE
        w = max(l.render_cam.width for l in self.lenses) * self._ss
        h = max(l.render_cam.height for l in self.lenses) * self._ss
        if len(scene.part_names) > 256:
            raise ValueError(f"{len(scene.part_names)} parts do not fit the uint8 part images (at most 256)")
        self._closed = True  # until every resource exists
        self._ctx_exact = self._ctx_aa = None
        self._gl = mujoco.GLContext(w, h)
        try:
            self._gl.make_current()
            g = model.vis.global_
            saved = model.vis.quality.offsamples, g.offwidth, g.offheight
            model.vis.quality.offsamples = 0
            g.offwidth, g.offheight = w // self._ss, h // self._ss
            self._ctx_exact = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
            if self._ss > 1:
                g.offwidth, g.offheight = w, h
                self._ctx_aa = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
            model.vis.quality.offsamples, g.offwidth, g.offheight = saved
        except Exception:
            self._closed = False
            self.close()
            raise
        for ctx in (self._ctx_exact, self._ctx_aa):
            if ctx is not None:
                mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, ctx)
                ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        # one abstract scene per camera: prepare() fills it from the state, draw() only reads it
        self._scns = [mujoco.MjvScene(model, maxgeom=max(1000, 4 * model.ngeom)) for _ in scene.camera_ids]
        self._opt = mujoco.MjvOption()
        self._opt.sitegroup[:] = 0  # keypoint sites are ground truth, not scenery
        self._cams = []
        for cid in scene.camera_ids:
            c = mujoco.MjvCamera()
            c.type, c.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, cid
            self._cams.append(c)
        self._geom_part = np.asarray(scene.geom_part, np.uint8)
        zn = np.float32(model.vis.map.znear * model.stat.extent)
        zf = np.float32(model.vis.map.zfar * model.stat.extent)
        # reversed-Z depth buffer -> metric depth (as mujoco.Renderer does it)
        c_coef = -(zf + zn) / (zf - zn)
        d_coef = -(np.float32(2) * zf * zn) / (zf - zn)
        self._c = float(np.float32(-0.5) * c_coef - np.float32(0.5))
        self._d = float(np.float32(-0.5) * d_coef)
        self._zfar = float(zf)
        self._skin_time = None  # the simulated time this renderer's copies of the skin meshes show
        self._closed = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        if self._closed:
            return
        self._closed = True
        self._gl.make_current()
        for ctx in (self._ctx_exact, self._ctx_aa):
            if ctx is not None:
                ctx.free()
        self._gl.free()

    def _set_flags(self, scn, segment: bool):
        f = scn.flags
        f[mujoco.mjtRndFlag.mjRND_SEGMENT] = segment
        f[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segment
        f[mujoco.mjtRndFlag.mjRND_SHADOW] = self.quality == "high" and not segment
        f[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        f[mujoco.mjtRndFlag.mjRND_SKYBOX] = False

    def pose_changed(self):
        """Pose the realistic hand's skin again at the next render even if ``data.time`` has
        not changed (the skin follows the simulated time otherwise; the inspector moves the
        joints without stepping)."""
        self._skin_time = None

    def render(self, data, index: int) -> View:
        """Render camera ``index`` (0 left, 1 right) for the current ``data`` state."""
        return self.develop(self.capture(data, index))

    def capture(self, data, index: int) -> "_Capture":
        """The GL part of :meth:`render`: draw and read back the raw buffers. Must run on the
        thread that owns the renderer; :meth:`develop` may then run on any thread, which
        lets generation overlap rendering with decoding and encoding."""
        return self.draw(self.prepare(data, index))

    def prepare(self, data, index: int) -> int:
        """The half of :meth:`capture` that reads ``data``: the skin meshes posed and uploaded
        and camera ``index``'s abstract scene filled. After it, ``data`` may change (the next
        physics steps may run) while :meth:`draw` draws what was prepared. Returns the token
        for :meth:`draw`."""
        if self._closed:
            raise RuntimeError("renderer is closed")
        self._gl.make_current()
        if self.scene.skin is not None and self._skin_time != data.time:  # a realistic hand follows the joints
            for mid in self.scene.skin.update(data):
                for c in (self._ctx_exact, self._ctx_aa):
                    if c is not None:
                        mujoco.mjr_uploadMesh(self.scene.model, c, mid)
            self._skin_time = data.time
        mujoco.mjv_updateScene(self.scene.model, data, self._opt, None, self._cams[index],
                               mujoco.mjtCatBit.mjCAT_ALL, self._scns[index])
        return index

    def draw(self, index: int) -> "_Capture":
        """Draw and read back what :meth:`prepare` left for camera ``index`` (no access to the
        simulation state)."""
        if self._closed:
            raise RuntimeError("renderer is closed")
        lens = self.lenses[index]
        scn = self._scns[index]
        w, h = lens.render_cam.size_px
        rect = mujoco.MjrRect(0, 0, w, h)
        self._gl.make_current()
        # pass 1: colour, supersampled unless draft
        ctx = self._ctx_aa or self._ctx_exact
        self._set_flags(scn, segment=False)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, ctx)
        k = self._ss
        big = mujoco.MjrRect(0, 0, w * k, h * k)
        mujoco.mjr_render(big, scn, ctx)
        rgb = np.empty((h * k, w * k, 3), np.uint8)
        mujoco.mjr_readPixels(rgb, None, big, ctx)
        # pass 2: ids and depth at the output size, never anti-aliased
        self._set_flags(scn, segment=True)
        ctx = self._ctx_exact
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, ctx)
        mujoco.mjr_render(rect, scn, ctx)
        ids = np.empty((h, w, 3), np.uint8)
        zbuf = np.empty((h, w), np.float32)
        mujoco.mjr_readPixels(ids, zbuf, rect, ctx)
        return _Capture(index, rgb, ids, zbuf, self._id_table(scn))

    def develop(self, cap: "_Capture") -> View:
        """Raw buffers -> :class:`View`: decode part ids, metric depth, flip to row 0 at the
        top, and apply the lens. Pure NumPy/OpenCV; thread-safe."""
        ids, lut = cap.ids, cap.lut
        if len(lut) <= 256:
            parts = lut[ids[..., 0]]
        else:
            seg = ids[..., 0].astype(np.int32) | (ids[..., 1].astype(np.int32) << 8)
            parts = lut[np.minimum(seg, len(lut) - 1)]
        with np.errstate(divide="ignore"):
            depth = (self._d / (cap.zbuf.astype(np.float64) + self._c)).astype(np.float32)
        depth[(depth >= self._zfar * 0.999) | (parts == 0)] = 0
        rgb = cap.rgb
        if rgb.shape[:2] != ids.shape[:2]:  # supersampled: box filter, 2x2 samples per pixel
            rgb = cv2.resize(rgb, (ids.shape[1], ids.shape[0]), interpolation=cv2.INTER_AREA)
        rgb, depth, parts = np.flipud(rgb), np.flipud(depth), np.flipud(parts)
        return self.lenses[cap.index].apply(np.ascontiguousarray(rgb), np.ascontiguousarray(depth),
                                            np.ascontiguousarray(parts))

    def _id_table(self, scn) -> np.ndarray:
        """Segmentation colour -> part id for the scene just drawn. MuJoCo writes segid+1 of
        each scene geom as a colour (red = low byte); scene geoms map to model geoms through
        objid."""
        n = scn.ngeom
        lut = np.zeros(256 * 256 if n >= 255 else 256, np.uint8)
        for g in scn.geoms[:n]:
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.objid >= 0:
                lut[g.segid + 1] = self._geom_part[g.objid]
        return lut


@dataclass
class _Capture:
    """Raw MuJoCo buffers of one view (bottom row first), before :meth:`MujocoRenderer.develop`."""

    index: int
    rgb: np.ndarray
    ids: np.ndarray
    zbuf: np.ndarray
    lut: np.ndarray


