"""The static world of a scene: floor, back wall (plain, textured, or with clutter in front of
it; office furniture against it, :mod:`sim.furniture`), a table, overhead lights, and the
scenario's objects from ``models/objects/`` (or a user's MJCF).

Parts: ``floor``, ``wall``, ``clutter`` (all clutter items together), ``table``,
``furniture`` (all of it together) and one part per object, named after the object.
Keypoints: every site of an object file becomes a keypoint ``OBJECT/SITE``; the table
contributes its four top corners.

Clutter items stand on the floor between the look-at point and the wall; they are small (up
to about 0.5 m) unless ``scene.background.clutter_height_m`` gives a height range, which makes
them boxes and cylinders of that height (columns that rise behind a hand held at table height,
the clutter a hand tracker's edge search meets).

Randomness: the wall texture, the clutter layout and the furniture are drawn from the
scenario's named streams (``wall_texture``, ``clutter``, ``furniture``:
:meth:`sim.scenario.Scenario.rng`); the drawn clutter and furniture layouts go into the
assembly's extras, which are stored with the sequence.
"""

from __future__ import annotations

import math

import cv2
import mujoco
import numpy as np

from models.objects import object_path
from models.transforms import quat_from_euler_xyz

from .assembly import Assembly
from .furniture import office_layout
from .scenario import Scenario, ScenarioError


def _texture(rng, size, c1, c2) -> np.ndarray:
    """Procedural wall texture: two colours mixed by multi-octave value noise plus a faint
    tile grid, uint8 (size, size, 3)."""
    acc = np.zeros((size, size))
    amp, total = 1.0, 0.0
    for cells in (4, 8, 16, 32):
        coarse = rng.random((cells + 1, cells + 1))
        acc += amp * cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC)
        total += amp
        amp *= 0.55
    t = np.clip(acc / total, 0, 1)[..., None]
    img = (1 - t) * np.asarray(c1) + t * np.asarray(c2)
    grid = np.zeros((size, size), bool)
    grid[:: size // 4, :] = True
    grid[:, :: size // 4] = True
    img[grid] *= 0.8
    return np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8)


def _add_box(parent, name, half, pos, rgba, quat=None, material=None, **kw):
    g = parent.add_geom()
    g.name, g.type = name, mujoco.mjtGeom.mjGEOM_BOX
    g.size, g.pos, g.rgba = list(half), list(pos), list(rgba)
    if quat is not None:
        g.quat = list(quat)
    if material:
        g.material = material
    for k, v in kw.items():
        setattr(g, k, v)
    return g


def add_static_world(a: Assembly, scn: Scenario):
    """Add floor, wall, table, clutter, furniture and lights to ``a`` (in that order: the
    order fixes the model's geom ids)."""
    spec, world, parts, extras = a.spec, a.world, a.parts, a.extras
    sc = scn["scene"]
    # floor
    floor = world.add_geom()
    floor.name, floor.type = "floor", mujoco.mjtGeom.mjGEOM_PLANE
    # size[2] is MuJoCo's grid spacing for drawing the plane: 0.5 m cells light the floor the
    # same to within a few grey levels of 0.1 m ones and draw 25 times fewer quads (7 ms less
    # per stereo frame on llvmpipe, BENCHMARKS.md)
    floor.size = [30, 30, 0.5]
    floor.rgba = list(sc["floor_color_rgb"]) + [1]
    parts["floor"].append("floor")

    # back wall, perpendicular to the horizontal viewing direction, behind the look-at point
    rigcfg = scn["rig"]
    view = np.subtract(rigcfg["look_at_m"], rigcfg["position_m"])[:2]
    view /= np.linalg.norm(view)
    bg = sc["background"]
    wall_center = np.array(rigcfg["look_at_m"][:2]) + view * bg["distance_m"]
    yaw = math.atan2(view[1], view[0])
    wall_quat = quat_from_euler_xyz([0, 0, math.degrees(yaw)])
    material = None
    if bg["type"] in ("texture", "clutter"):
        tex = spec.add_texture()
        tex.name, tex.type = "wall_tex", mujoco.mjtTexture.mjTEXTURE_2D
        img = _texture(scn.rng("wall_texture"), 256, bg["color_rgb"], bg["color2_rgb"])
        tex.width, tex.height, tex.nchannel = 256, 256, 3
        tex.data = img.tobytes()
        mat = spec.add_material()
        mat.name = "wall_mat"
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "wall_tex"
        mat.texrepeat = [4, 2]
        mat.texuniform = False
        material = "wall_mat"
    _add_box(world, "wall", (0.02, 4.0, 1.6), (*wall_center, 1.6), list(bg["color_rgb"]) + [1] if material is None else [1, 1, 1, 1],
             quat=wall_quat, material=material)
    parts["wall"].append("wall")

    # table
    tab = sc["table"]
    table_kps = []
    if tab["enabled"]:
        body = world.add_body()
        body.name = "table"
        h, (lx, ly) = tab["height_m"], tab["top_size_m"]
        body.pos = list(rigcfg["look_at_m"][:2]) + [0]
        body.quat = list(wall_quat)
        rgba = list(tab["color_rgb"]) + [1]
        top = 0.03
        parts["table"].append(_add_box(body, "table_top", (lx / 2, ly / 2, top / 2), (0, 0, h - top / 2), rgba).name)
        for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
            g = _add_box(body, f"table_leg{i}", (0.025, 0.025, (h - top) / 2),
                         (sx * (lx / 2 - 0.06), sy * (ly / 2 - 0.06), (h - top) / 2), [c * 0.7 for c in rgba[:3]] + [1])
            parts["table"].append(g.name)
        for sx, sy, tag in ((1, 1, "far_left"), (1, -1, "far_right"), (-1, 1, "near_left"), (-1, -1, "near_right")):
            s = body.add_site()
            s.name, s.pos = f"table/corner_{tag}", [sx * lx / 2, sy * ly / 2, h]
            table_kps.append(s.name)

    # clutter: static boxes, cylinders and spheres between the table and the wall
    if bg["type"] == "clutter":
        rng = scn.rng("clutter")
        items = []
        side = np.array([-view[1], view[0]])
        for i in range(bg["clutter_count"]):
            kind = ["box", "cylinder", "sphere"][int(rng.integers(3))]
            along = rng.uniform(0.45, max(0.5, bg["distance_m"] - 0.15))
            across = rng.uniform(-1.6, 1.6)
            size = rng.uniform(0.05, 0.25, 3)
            rgba = list(rng.uniform(0.1, 0.95, 3)) + [1.0]
            if bg["clutter_height_m"] is not None:  # columns of a drawn height (drawn after the rest:
                # without the option the stream, and so the layout, is what it always was)
                height = rng.uniform(*bg["clutter_height_m"])
                kind = "box" if kind == "sphere" else kind  # a sphere has no height of its own
                size[2] = height / 2 if kind == "box" else height / 4
            xy = np.array(rigcfg["look_at_m"][:2]) + view * along + side * across
            g = world.add_geom()
            g.name = f"clutter{i}"
            g.rgba = rgba
            yaw_c = rng.uniform(0, 360)
            if kind == "box":
                g.type, g.size = mujoco.mjtGeom.mjGEOM_BOX, list(size)
                g.pos = [*xy, size[2]]
            elif kind == "cylinder":
                g.type, g.size = mujoco.mjtGeom.mjGEOM_CYLINDER, [size[0] / 1.5, size[2] * 2, 0]
                g.pos = [*xy, size[2] * 2]
            else:
                g.type, g.size = mujoco.mjtGeom.mjGEOM_SPHERE, [size[0], 0, 0]
                g.pos = [*xy, size[0]]
            g.quat = list(quat_from_euler_xyz([0, 0, yaw_c]))
            parts["clutter"].append(g.name)
            items.append({"name": g.name, "kind": kind, "pos_m": [float(v) for v in g.pos],
                          "size_m": [float(v) for v in g.size], "yaw_deg": float(yaw_c), "rgba": [float(v) for v in rgba]})
        extras["clutter"] = items

    # office furniture against the wall (sim/furniture.py), in the wall frame: x into the room
    if bg["furniture"]:
        face = wall_center - view * 0.02  # the wall's face towards the rig
        left = np.array([-view[1], view[0]])
        furn_quat = list(quat_from_euler_xyz([0, 0, math.degrees(yaw) + 180.0]))
        items = []
        for fg in office_layout(scn.rng("furniture")):
            g = world.add_geom()
            g.name = f"furniture/{fg.name}"
            g.type = mujoco.mjtGeom.mjGEOM_BOX if fg.kind == "box" else mujoco.mjtGeom.mjGEOM_CYLINDER
            g.size = list(fg.size) + [0.0] * (3 - len(fg.size))
            g.pos = [*(face - view * fg.pos[0] + left * fg.pos[1]), fg.pos[2]]
            g.quat, g.rgba = furn_quat, list(fg.rgba)
            parts["furniture"].append(g.name)
            items.append({"name": g.name, "kind": fg.kind, "pos_m": [float(v) for v in g.pos],
                          "size_m": list(fg.size), "rgba": list(fg.rgba)})
        extras["furniture"] = items

    # lights: `count` lights on a line above the table, pointing down
    light_cfg = sc["lighting"]
    spec.visual.headlight.ambient = [light_cfg["ambient"]] * 3
    spec.visual.headlight.diffuse = [0, 0, 0]
    spec.visual.headlight.specular = [0, 0, 0]
    spec.visual.headlight.active = 1  # carries only the ambient term
    n = light_cfg["count"]
    for i in range(n):
        off = (i - (n - 1) / 2) * 1.2
        lt = world.add_light()
        lt.name = f"light{i}"
        pos = np.array(rigcfg["look_at_m"][:2]) + np.array([-view[1], view[0]]) * off - view * 0.4
        lt.pos = [*pos, 3.0]
        lt.dir = list(np.array([rigcfg["look_at_m"][0], rigcfg["look_at_m"][1], 0.7]) - lt.pos)
        lt.diffuse = [light_cfg["diffuse"]] * 3  # changing over time: sim.world.light_at
        lt.specular = [0.15] * 3
        lt.castshadow = True
        lt.type = mujoco.mjtLightType.mjLIGHT_SPOT
        lt.cutoff = 50
    for name in table_kps:
        a.keypoint(name, "table")


def add_objects(a: Assembly, scn: Scenario) -> list[str]:
    """Attach the scenario's objects (each under its name as a prefix); returns their names."""
    spec, world, parts = a.spec, a.world, a.parts
    object_names = []
    for i, obj in enumerate(scn["objects"]):
        path = scn.object_file(i) if obj["type"] == "mjcf" else object_path(obj["type"])
        field_name = f"objects[{i}].file" if obj["type"] == "mjcf" else f"objects[{i}].type"
        try:
            child = mujoco.MjSpec.from_file(str(path))
        except Exception as e:
            raise ScenarioError(scn.source, field_name, f"cannot load MJCF {path}: {str(e).splitlines()[0]}") from None
        bodies = [b for b in child.worldbody.bodies]
        if len(bodies) != 1:
            raise ScenarioError(scn.source, field_name, f"{path} must have exactly one top-level body, has {len(bodies)}")
        frame = world.add_frame()
        frame.pos = list(obj["position_m"])
        frame.quat = list(quat_from_euler_xyz(obj["euler_deg"]))
        prefix = obj["name"] + "/"
        site_names = [s.name for s in child.sites]  # before attach renames them
        if obj["color_rgb"] is not None:
            for g in child.geoms:
                g.rgba = list(obj["color_rgb"]) + [1]
        spec.attach(child, prefix=prefix, frame=frame)
        object_names.append(obj["name"])
        parts[obj["name"]] = []
        for s in site_names:
            a.keypoint(prefix + s, obj["name"])
    return object_names


def light_diffuse_at(lighting: dict, t_s: float, duration_s: float) -> np.ndarray:
    """(3,) the overhead lights' diffuse colour at time ``t_s`` of a sequence of ``duration_s``
    (scenario ``scene.lighting``): white at ``diffuse`` at t = 0, changing linearly to
    ``end_diffuse`` times ``end_tint_rgb`` at the end; constant when ``end_diffuse`` is not
    given and the tint is white."""
    start = np.full(3, lighting["diffuse"])
    end_level = lighting["diffuse"] if lighting.get("end_diffuse") is None else lighting["end_diffuse"]
    end = end_level * np.asarray(lighting.get("end_tint_rgb") or (1.0, 1.0, 1.0), float)
    a = min(max(t_s / duration_s, 0.0), 1.0) if duration_s > 0 else 0.0
    return (1 - a) * start + a * end


def lighting_changes(lighting: dict) -> bool:
    return lighting.get("end_diffuse") is not None or list(lighting.get("end_tint_rgb") or (1, 1, 1)) != [1, 1, 1]
