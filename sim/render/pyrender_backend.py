"""A second, independent rendering backend: pyrender (OpenGL 4.1 core, PBR shading).

:class:`PyrenderRenderer` has exactly the interface of :class:`sim.render.mujoco_backend.MujocoRenderer`
(context manager, ``close()``, ``render(data, index) -> View``) and is used to cross-check
MuJoCo's images: the geometry (part masks and depth) must agree with MuJoCo's to within
rasterisation; colours only roughly (different shading model).

Geometry. Meshes are built once from the compiled model's geoms, in each geom's own frame,
and posed per frame from ``data.geom_xpos`` / ``data.geom_xmat``. Curved primitives use
exactly MuJoCo's tessellation (``model.vis.quality.numslices`` azimuth steps starting at
azimuth 0, ``numstacks // 2`` elevation steps per hemisphere, vertices on the surface), so
silhouettes match MuJoCo's polygons rather than the true curves (whatever ``sim.scene`` sets
there; MuJoCo's defaults are 28 and 16). Planes of size 0 (infinite) get a finite quad of half-size 1.05 * zfar. Mesh
geoms use ``mesh_vert`` / ``mesh_face`` and MuJoCo's normals, replaced by the face normal
where they are more than 37 degrees off it, as MuJoCo's renderer does. Height fields, SDF, flex and skin geoms are not drawn. As in
``mjv_updateScene`` with MuJoCo's default ``MjvOption``, only geom groups 0-2 are drawn,
geoms whose final alpha is 0 are skipped, and sites are never drawn.

Camera and the half-pixel convention. Each camera's distortion-free render camera
(``Lens(cam).render_cam``: any fx, fy, cx, cy, no skew) is drawn with
``pyrender.IntrinsicsCamera`` posed at ``world_from_cam @ diag(1, -1, -1, 1)`` (pyrender looks
down -z with y up), clip planes ``sim.render.base.ZNEAR_M`` / ``ZFAR_M``. pyrender's projection
matrix maps normalised camera coordinates (x, y) to OpenGL window coordinates
``fx * x + cx`` and (after its row flip, from the top) ``fy * y + cy``, and OpenGL samples
pixel *centres* at window coordinates i + 0.5, whereas OpenCV pixel centres are the integers.
Given OpenCV's ``cx, cy`` unchanged, pyrender therefore renders every pixel i with what
OpenCV puts at i + 0.5: the image content moves half a pixel up and to the left. This module
passes ``cx + 0.5`` and ``cy + 0.5`` (:data:`HALF_PIXEL`; for a centred principal point that
is ``W/2, H/2``, a symmetric frustum like MuJoCo's). Measured (320x240, f = 600 px, a
2700 px sphere near the axis, tests/test_render_pyrender.py): the mask centroid lies within
0.03 px of the closed-form centre of the sphere's outline ellipse and within 0.13 px of
``Camera.project`` of its centre (the outline of an off-axis sphere is not centred on the
projected centre), identical to MuJoCo's centroid; without the offset it lies
(-0.49, -0.48) px from the ellipse centre. Cameras with lens distortion are then
resampled with the same :class:`sim.render.base.Lens` as the MuJoCo backend.

Segmentation and depth come from one ``RenderFlags.SEG`` pass: every geom node is drawn in
the flat colour (part id, 0, 0) (``scene.geom_part``), which decodes exactly to uint8 part
ids because pyrender draws segmentation with multisampling disabled; 0 is no surface. Depth
is pyrender's linearised depth buffer (metres along the optical axis, 0 where nothing was
drawn), zeroed where the part id is 0 or at 0.999 * zfar and beyond, as in the MuJoCo
backend. Measured against MuJoCo (same scenes): part-mask IoU 0.998-1.000 per part, median
depth difference 0.002-0.05 mm away from part edges.

Colour comes from a second pass and matches MuJoCo only roughly. Lights follow the model:
spot lights become ``pyrender.SpotLight`` (outer cone = MuJoCo's cutoff; pyrender's light
falls off as 1/d^2 and MuJoCo's default one does not, so the intensity is matched at the
first surface on the light's axis, found with ``mj_ray``), directional lights
``DirectionalLight``, point lights ``PointLight`` (pyrender uses at most 4 of each);
``vis.headlight.ambient`` plus each light's ambient becomes the ambient term, and a headlight
diffuse term a directional light along the view. pyrender shades in linear space and
gamma-encodes its output, so base colours are converted with x**2.2 and light strengths are
chosen so that an unshadowed surface lit at normal incidence comes out about as bright as in
MuJoCo. 2D textures on boxes and finite planes are mapped as MuJoCo 4.0 maps them (measured:
the whole texture once per face, times ``texrepeat``, times ``size[0]``/``size[1]`` when
``texuniform``; faces normal to x use (y, z), to y (x, z), to z (x, y)); meshes with texture
coordinates use them; other textured geoms get the texture's mean colour.

Quality. ``fast``: no shadows. ``high``: shadows from directional and spot lights
(``RenderFlags.SHADOWS_DIRECTIONAL | SHADOWS_SPOT``; shadow cameras sized from the non-plane
geoms, not from the 60 m floor). pyrender's offscreen framebuffer is always 4x multisampled
and multisampling is enabled for every colour pass, so colour images are anti-aliased in
both presets (pyrender has no switch for it); segmentation and depth never are. Speed
(640x480, demo scene, Mesa llvmpipe on 2 cores, medians of 20 views): about 80-90 ms per
view ``fast`` and 200 ms ``high``, against MuJoCo's 19 ms and 80 ms; most of pyrender's time
is the rasterisation it waits for when resolving its multisampled framebuffer.

Closing and EGL. pyrender's own ``OffscreenRenderer.delete()`` calls ``eglTerminate`` on the
device's EGL display, and on EGL that is the display MuJoCo's ``GLContext`` initialises once
per process and caches (docs/ARCHITECTURE.md, platform notes). Terminating it breaks every open MuJoCo
context and, measured, every MuJoCo context created later in the process too, so "close
MuJoCo renderers first" alone is not enough. :class:`PyrenderRenderer` therefore makes its
pyrender renderer destroy only its own EGL context (``_keep_display_alive``); with that,
MuJoCo and pyrender renderers may be created and closed in any order (tested). The safe
order for code that uses pyrender directly remains: close MuJoCo renderers first, and
render nothing with MuJoCo afterwards. ``close()`` is idempotent; use the renderer as a
context manager rather than leaving it to garbage collection.
"""

from __future__ import annotations

import math

import numpy as np

import mujoco
import pyrender
from pyrender.constants import GLTF, RenderFlags

from .base import ZFAR_M, ZNEAR_M, Lens, View
from .tessellation import geom_shape

#: Added to OpenCV's cx and cy for pyrender: OpenGL pixel centres are at i + 0.5 (module doc).
HALF_PIXEL = 0.5

_GAMMA = 2.2
_G = mujoco.mjtGeom
_DEFAULT_RGBA = np.array([0.5, 0.5, 0.5, 1.0], np.float32)


class _Scene(pyrender.Scene):
    """A pyrender scene whose bounds (used only to size shadow cameras) can be fixed, so
    that a 60 m floor plane does not spread the shadow maps over the whole floor."""

    fixed_bounds = None

    @property
    def bounds(self):
        if self.fixed_bounds is not None:
            return self.fixed_bounds
        return pyrender.Scene.bounds.fget(self)


# -- materials ---------------------------------------------------------------------------------
def _linear(rgb):
    return np.power(np.clip(np.asarray(rgb, float), 0, 1), _GAMMA)


class _Textures:
    """pyrender textures and mean colours of the model's textures, made on first use."""

    def __init__(self, model):
        self.model = model
        self._tex, self._mean = {}, {}

    def image(self, texid: int) -> np.ndarray:
        m = self.model
        w, h, c = int(m.tex_width[texid]), int(m.tex_height[texid]), int(m.tex_nchannel[texid])
        a = int(m.tex_adr[texid])
        img = np.asarray(m.tex_data[a:a + w * h * c], np.uint8).reshape(h, w, c)
        if c == 1:
            img = np.repeat(img, 3, axis=2)
        return np.ascontiguousarray(img[..., :3])

    def mean(self, texid: int) -> np.ndarray:
        if texid not in self._mean:
            self._mean[texid] = self.image(texid).reshape(-1, 3).mean(0) / 255.0
        return self._mean[texid]

    def texture(self, texid: int):
        if texid not in self._tex:
            sampler = pyrender.Sampler(magFilter=GLTF.LINEAR, minFilter=GLTF.LINEAR_MIPMAP_LINEAR,
                                       wrapS=GLTF.REPEAT, wrapT=GLTF.REPEAT)
            self._tex[texid] = pyrender.Texture(source=self.image(texid), source_channels="RGB",
                                                sampler=sampler)
        return self._tex[texid]


def _geom_rgba_matid(model, gid):
    """Colour of a geom as ``mjv_updateScene`` sets it (material colour unless the geom's
    rgba differs from the default) and its material id."""
    matid = int(model.geom_matid[gid])
    rgba = np.asarray(model.geom_rgba[gid], np.float32)
    if matid >= 0 and np.array_equal(rgba, _DEFAULT_RGBA):
        rgba = np.asarray(model.mat_rgba[matid], np.float32)
    return rgba.astype(float), matid


def _rgb_texid(model, matid: int) -> int:
    if matid < 0:
        return -1
    roles = mujoco.mjtTextureRole
    for role in (roles.mjTEXROLE_RGB, roles.mjTEXROLE_RGBA):
        tid = int(model.mat_texid[matid, int(role)])
        if tid >= 0:
            return tid
    return -1


def visible_geoms(model) -> list[int]:
    """Geoms ``mjv_updateScene`` draws with the default ``MjvOption`` (groups 0-2, alpha > 0)."""
    opt = mujoco.MjvOption()
    out = []
    for gid in range(model.ngeom):
        group = min(max(int(model.geom_group[gid]), 0), mujoco.mjNGROUP - 1)
        if not opt.geomgroup[group]:
            continue
        if _geom_rgba_matid(model, gid)[0][3] == 0:
            continue
        out.append(gid)
    return out


def _pose(R, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.asarray(R).reshape(3, 3)
    T[:3, 3] = p
    return T


def _frame_looking_along(direction) -> np.ndarray:
    """A rotation whose -z axis is ``direction`` (pyrender lights shine along -z)."""
    z = -np.asarray(direction, float)
    z /= max(np.linalg.norm(z), 1e-12)
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _keep_display_alive(renderer) -> None:
    """Make this pyrender renderer destroy only its own EGL context when deleted.

    pyrender's ``EGLPlatform.delete_context`` calls ``eglTerminate`` on the device display.
    EGL hands out one display per device, and MuJoCo's EGL backend initialises that display
    once per process and caches it (``mujoco.egl.EGL_DISPLAY``), so terminating it breaks
    every MuJoCo context that is open *and* every one created later in the process
    (measured: ``eglChooseConfig`` fails). Patched on this instance only; the display is
    left to MuJoCo's own ``atexit`` handler (or process exit)."""
    platform = getattr(renderer, "_platform", None)
    if type(platform).__name__ != "EGLPlatform":
        return

    def delete_context():
        from OpenGL import EGL

        if platform._egl_display is not None and platform._egl_context is not None:
            # pyrender made its context current before freeing its GL objects; release it
            # (MuJoCo makes its own context current before every use)
            EGL.eglMakeCurrent(platform._egl_display, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE,
                               EGL.EGL_NO_CONTEXT)
            EGL.eglDestroyContext(platform._egl_display, platform._egl_context)
        platform._egl_context = None
        platform._egl_display = None

    platform.delete_context = delete_context


class PyrenderRenderer:
    """Renders the scene's stereo cameras with pyrender; same interface as
    :class:`sim.render.mujoco_backend.MujocoRenderer`. Close MuJoCo renderers of the same process *before*
    closing this one (see the module docstring)."""

    def __init__(self, scene, quality: str = "fast"):
        if quality not in ("draft", "fast", "high"):
            raise ValueError(f"unknown render quality {quality!r} (draft, fast or high)")
        self.scene, self.quality = scene, quality
        self._closed = True
        model = scene.model
        self.lenses = [Lens(c) for c in scene.cameras]
        self._textures = _Textures(model)
        self._geom_part = np.asarray(scene.geom_part)
        if np.any(self._geom_part > 255) or np.any(self._geom_part < 0):
            raise ValueError("part ids must fit in uint8")

        # lighting levels: MuJoCo's (ambient + diffuse) mapped through pyrender's gamma
        vis = model.vis
        amb = float(np.mean(vis.headlight.ambient)) * bool(vis.headlight.active)
        active = [i for i in range(model.nlight) if model.light_active[i]]
        amb += sum(float(np.mean(model.light_ambient[i])) for i in active)
        head_diff = float(np.mean(vis.headlight.diffuse)) if vis.headlight.active else 0.0
        diffs = [float(np.mean(model.light_diffuse[i])) for i in active] + [head_diff]
        total = sum(diffs)
        amb_lin = min(amb, 1.0) ** _GAMMA
        gain = ((min(amb + total, 1.5) ** _GAMMA - amb_lin) / total) if total > 0 else 0.0
        # diffuse BRDF of a rough dielectric in pyrender: (1 - 0.04) * albedo / pi
        brdf = math.pi / 0.96
        self._scene = _Scene(bg_color=[0.0, 0.0, 0.0, 1.0], ambient_light=[amb_lin] * 3)

        # geoms
        self._geom_nodes: list[tuple[int, pyrender.Node]] = []
        self._seg_map = {}
        cache = {}
        for gid in visible_geoms(model):
            mesh = self._mesh(model, gid, cache)
            if mesh is None:
                continue
            node = self._scene.add(mesh, pose=np.eye(4))
            self._geom_nodes.append((gid, node))
            self._seg_map[node] = (int(self._geom_part[gid]), 0, 0)
        self._geom_ids = np.array([g for g, _ in self._geom_nodes], np.int64)
        self._solid = np.array([model.geom_type[g] != _G.mjGEOM_PLANE for g in self._geom_ids], bool)

        # lights
        self._lights = []
        center = np.asarray(model.stat.center, float)
        for i, d in zip(active, diffs):
            color = np.asarray(model.light_diffuse[i], float)
            color = color / max(float(color.max()), 1e-9)
            strength = d * gain * brdf
            ltype = int(model.light_type[i])
            if ltype == int(mujoco.mjtLightType.mjLIGHT_DIRECTIONAL):
                light = pyrender.DirectionalLight(color=color, intensity=strength)
            elif ltype == int(mujoco.mjtLightType.mjLIGHT_SPOT):
                cutoff = math.radians(min(max(float(model.light_cutoff[i]), 1.0), 89.0))
                light = pyrender.SpotLight(color=color, intensity=strength, innerConeAngle=0.0,
                                           outerConeAngle=cutoff)
            else:
                light = pyrender.PointLight(color=color, intensity=strength)
            node = self._scene.add(light, pose=np.eye(4))
            self._lights.append((i, node, light, strength, center))
        self._groups = np.array(mujoco.MjvOption().geomgroup, np.uint8)
        self._ray_geom = np.zeros(1, np.int32)
        self._headlight = None
        if head_diff > 0:
            self._headlight = self._scene.add(
                pyrender.DirectionalLight(color=np.ones(3), intensity=head_diff * gain * brdf), pose=np.eye(4))

        # cameras (fixed in the world, as sim.scene builds them)
        self._cam_nodes = []
        for lens in self.lenses:
            rc = lens.render_cam
            K = rc.K
            cam = pyrender.IntrinsicsCamera(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2] + HALF_PIXEL,
                                            cy=K[1, 2] + HALF_PIXEL, znear=ZNEAR_M, zfar=ZFAR_M)
            pose = rc.world_from_cam @ np.diag([1.0, -1.0, -1.0, 1.0])
            self._cam_nodes.append(self._scene.add(cam, pose=pose))
        self._scene.main_camera_node = self._cam_nodes[0]

        w = max(l.render_cam.width for l in self.lenses)
        h = max(l.render_cam.height for l in self.lenses)
        self._r = pyrender.OffscreenRenderer(w, h)
        _keep_display_alive(self._r)
        self._closed = False
        self._flags_rgb = RenderFlags.NONE
        if quality == "high":
            self._flags_rgb |= RenderFlags.SHADOWS_DIRECTIONAL | RenderFlags.SHADOWS_SPOT

    # -- construction helpers --------------------------------------------------------------
    def _mesh(self, model, gid, cache):
        rgba, matid = _geom_rgba_matid(model, gid)
        t = int(model.geom_type[gid])
        size = tuple(float(v) for v in model.geom_size[gid])
        key = (t, size, int(model.geom_dataid[gid]), matid, tuple(rgba))
        if key in cache:
            return cache[key]
        shape = geom_shape(model, gid, size)
        if shape is None:
            cache[key] = None
            return None
        pos, nrm, uv, tri = shape
        texid = _rgb_texid(model, matid)
        tex = None
        base = rgba[:3].copy()
        if texid >= 0:
            textured_2d = (int(model.tex_type[texid]) == int(mujoco.mjtTexture.mjTEXTURE_2D)
                           and uv is not None
                           and (t != _G.mjGEOM_PLANE or (size[0] > 0 and size[1] > 0)))
            if textured_2d:
                if t != _G.mjGEOM_MESH:
                    rep = np.asarray(model.mat_texrepeat[matid], float).copy()
                    if model.mat_texuniform[matid]:
                        rep *= np.array([size[0] if size[0] > 0 else 1.0, size[1] if size[1] > 0 else 1.0])
                    col, row = uv[:, 0] * rep[0], uv[:, 1] * rep[1]
                    uv = np.column_stack([col, 1.0 - row])
                tex = self._textures.texture(texid)
            else:
                base = base * self._textures.mean(texid)
        if tex is None:
            uv = None
        shininess = float(model.mat_shininess[matid]) if matid >= 0 else 0.5
        emission = float(model.mat_emission[matid]) if matid >= 0 else 0.0
        material = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=list(_linear(base)) + [float(rgba[3])],
            baseColorTexture=tex,
            metallicFactor=0.0,
            roughnessFactor=float(np.clip(1.0 - 0.6 * shininess, 0.3, 1.0)),
            emissiveFactor=list(_linear(emission * rgba[:3])),
            alphaMode="BLEND" if rgba[3] < 1 else "OPAQUE",
            doubleSided=t == _G.mjGEOM_PLANE,  # MuJoCo shows planes from behind too
        )
        prim = pyrender.Primitive(
            positions=np.asarray(pos, np.float32),
            normals=np.asarray(nrm, np.float32),
            texcoord_0=None if uv is None else np.asarray(uv, np.float32),
            indices=None if tri is None else np.asarray(tri, np.uint32),
            material=material,
            mode=GLTF.TRIANGLES,
        )
        mesh = pyrender.Mesh([prim])
        cache[key] = mesh
        return mesh

    # -- context manager ---------------------------------------------------------------------
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """Free pyrender's GL resources. Idempotent. This terminates the EGL display that
        MuJoCo's contexts share: close MuJoCo renderers first."""
        if self._closed:
            return
        self._closed = True
        r, self._r = self._r, None
        if r is not None:
            r.delete()

    # -- rendering ---------------------------------------------------------------------------
    def _update(self, data, index: int):
        sc = self._scene
        xpos, xmat = data.geom_xpos, data.geom_xmat
        for gid, node in self._geom_nodes:
            sc.set_pose(node, _pose(xmat[gid], xpos[gid]))
        for i, node, light, strength, center in self._lights:
            p, d = np.asarray(data.light_xpos[i]), np.asarray(data.light_xdir[i])
            sc.set_pose(node, _pose(_frame_looking_along(d), p))
            if isinstance(light, (pyrender.SpotLight, pyrender.PointLight)):
                # MuJoCo's default lights do not fall off with distance, pyrender's do (1/d^2):
                # match the strength where the light's axis meets the first surface
                dn = d / max(np.linalg.norm(d), 1e-12)
                dist = mujoco.mj_ray(self.scene.model, data, p.astype(float), dn.astype(float),
                                     self._groups, True, -1, self._ray_geom)
                if dist <= 0:
                    dist = float(np.linalg.norm(center - p))
                light.intensity = strength * max(dist, 0.1) ** 2
        cam_node = self._cam_nodes[index]
        sc.main_camera_node = cam_node
        if self._headlight is not None:
            sc.set_pose(self._headlight, sc.get_pose(cam_node))
        if self.quality == "high":
            ids = self._geom_ids[self._solid]
            if len(ids):
                r = self.scene.model.geom_rbound[ids][:, None]
                c = xpos[ids]
                sc.fixed_bounds = np.array([np.min(c - r, 0), np.max(c + r, 0)])

    def capture(self, data, index: int) -> View:
        """Same interface as ``MujocoRenderer.capture``: pyrender does its work here."""
        return self.render(data, index)

    @staticmethod
    def develop(view: View) -> View:
        return view

    def render(self, data, index: int) -> View:
        """Render camera ``index`` (0 left, 1 right) for the current ``data`` state."""
        if self._closed:
            raise RuntimeError("renderer is closed")
        lens = self.lenses[index]
        w, h = lens.render_cam.size_px
        self._update(data, index)
        self._r.viewport_width, self._r.viewport_height = w, h
        rgb, _ = self._r.render(self._scene, flags=self._flags_rgb)
        seg, depth = self._r.render(self._scene, flags=RenderFlags.SEG, seg_node_map=self._seg_map)
        parts = np.ascontiguousarray(seg[..., 0], dtype=np.uint8)
        depth = np.array(depth, np.float32, copy=True)
        depth[(parts == 0) | (depth >= ZFAR_M * 0.999)] = 0
        return lens.apply(np.ascontiguousarray(rgb, dtype=np.uint8), depth, parts)
