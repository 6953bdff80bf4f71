"""Scene assembly: a resolved scenario becomes a MuJoCo model (through ``mujoco.MjSpec``).

What is built: a floor, a back wall behind the look-at point facing the rig (plain colour,
a procedural texture, or texture plus static clutter; office furniture against it,
:mod:`sim.furniture`), a table, the scenario's objects from
``models/objects/``, overhead lights, and the two stereo cameras as fixed MuJoCo cameras.

Parts. Every geom belongs to one named *part*; segmentation images store part ids and
the ground truth counts pixels per part. Part 0 is ``none`` (no surface rendered). Then
come ``floor``, ``wall``, ``clutter`` (all clutter items together), ``table``, ``furniture``
(all of it together) and one part per object, named after the object.

Keypoints. Every site of an object file becomes a keypoint named ``OBJECT/SITE``; the
table contributes its four top corners. A keypoint belongs to its object's part.

Clip planes and the depth buffer: the model's extent is fixed to 1 m so that znear = 1 cm
and zfar = 50 m are exactly the values set here (see ../shared/NOTES.md).

Randomness: the clutter layout, the procedural wall texture and the furniture are drawn
from generators derived from the scenario seed (streams 2, 3 and 6 of :func:`rng_stream`),
and the drawn clutter and furniture layouts are returned in :attr:`Scene.extras` so they are
stored with the sequence.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import cv2
import mujoco
import numpy as np

from models.hand.kinematics import BODY_NAMES
from models.hand.spec import DIGITS, JOINT_NAMES, load_spec

from models.camera import StereoRig, camera_to_mujoco, look_at, make_stereo_rig, render_camera_for
from .furniture import office_layout
from .render.base import ZFAR_M, ZNEAR_M
from .hand.mjcf import hand_xml
from .hand.postures import posture_rad
from .hand.sensors import SENSOR_NAMES
from .hand.spec import participant_spec
from models.humanoid import spec as humanoid_spec
from .humanoid.external import (ExternalHumanoidState, Retargeter, cylinder_radii, external_mjspec, geom_bottom_z,
                                load_mapping)
from .humanoid.mjcf import capsule_segments, humanoid_mjspec
from .humanoid.motions import MotionSequence, Segment
from models.objects import object_path
from models.humanoid.spec import CYLINDERS, SKIN_PARTS, person_body
from .motion.grasp import plan
from .motion.rigid import RigidMotion
from .scenario import Scenario, ScenarioError

FIXED_PARTS = ("none", "floor", "wall", "clutter", "table", "furniture")


#: Iterations of MuJoCo's no-slip solver (see build_scene).
NOSLIP_ITERATIONS = 5


def rng_stream(seed: int, stream: int, *more: int) -> np.random.Generator:
    """A generator for one named use of the scenario seed (stream 1: pixel noise, 2: clutter,
    3: wall texture, 4: sensor noise, 5: grasp trials, 6: furniture). Derived with ``SeedSequence([seed, stream, ...])`` so each frame's
    draws can be reproduced on resume without replaying earlier frames."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(stream), *map(int, more)]))


def euler_xyz_to_quat(euler_deg) -> np.ndarray:
    """Intrinsic x-y-z Euler angles (degrees) -> unit quaternion (w, x, y, z)."""
    q = np.array([1.0, 0, 0, 0])
    for axis, ang in zip(np.eye(3), np.radians(euler_deg)):
        qa = np.concatenate([[math.cos(ang / 2)], math.sin(ang / 2) * axis])
        out = np.zeros(4)
        mujoco.mju_mulQuat(out, q, qa)
        q = out
    return q


@dataclass
class Scene:
    """A compiled scene. Arrays index the model's geoms/sites/bodies."""

    scenario: Scenario
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    rig: StereoRig
    camera_ids: tuple[int, int]
    part_names: list[str]
    geom_part: np.ndarray  # (ngeom,) part id of every geom
    keypoint_names: list[str]
    keypoint_site_ids: np.ndarray  # (K,)
    keypoint_part: np.ndarray  # (K,)
    object_names: list[str]
    object_body_ids: np.ndarray  # (O,)
    object_geoms: list  # per object, the ids of all its geoms (any body of the object)
    extras: dict = field(default_factory=dict)
    hand: "HandState | None" = None
    humanoid: "HumanoidState | None" = None
    bystanders: tuple = ()  # more people (HumanoidState), subject.others
    _panned: bool = False

    @property
    def people(self) -> tuple:
        """Every played person: the subject first (when it is a humanoid), then the bystanders."""
        return ((self.humanoid,) if self.humanoid is not None else ()) + self.bystanders

    @property
    def cameras(self):
        """The cameras at t = 0 (as calib.yaml records them); :meth:`cameras_at` for a panning rig."""
        return self.rig.cameras

    def pan_rad(self, t: float) -> float:
        r = self.scenario["rig"]
        if not r["pan_rate_deg_s"]:
            return 0.0
        a = max(0.0, t - r["pan_start_s"]) * abs(r["pan_rate_deg_s"])
        return math.copysign(math.radians(min(a, r["pan_max_deg"])), r["pan_rate_deg_s"])

    def cameras_at(self, t: float):
        """The cameras at time ``t``: the rig turned by :meth:`pan_rad` about the vertical
        through the midpoint of the two optical centres (a robot head panning)."""
        a = self.pan_rad(t)
        if a == 0.0:
            return self.rig.cameras
        return tuple(c.with_pose(_pan_about(self.rig, a) @ c.world_from_cam) for c in self.rig.cameras)

    def place_cameras(self, t: float):
        """Move the model's cameras to where :meth:`cameras_at` says (the renderer draws from
        them after the next mj_kinematics)."""
        a = self.pan_rad(t)
        if a == 0.0 and not self._panned:
            return
        self._panned = True
        for cid, cam in zip(self.camera_ids, self.rig.cameras):
            mj = camera_to_mujoco(render_camera_for(cam).with_pose(_pan_about(self.rig, a) @ cam.world_from_cam))
            self.model.cam_pos[cid], self.model.cam_quat[cid] = mj["pos"], mj["quat"]

    def initialize(self, data):
        """Put the model's initial state into ``data``: the hand's posture (joints and their
        position actuators' targets) and its mocap target on the palm. Call before mj_forward."""
        if self.hand is not None:
            h = self.hand
            data.qpos[h.qpos_adr] = h.initial_joints_rad
            data.ctrl[h.actuator_ids] = h.initial_joints_rad
            data.mocap_pos[h.mocap_id] = self.model.body_pos[h.palm_body]
            data.mocap_quat[h.mocap_id] = self.model.body_quat[h.palm_body]
            if h.program is not None:  # start where the program starts, palm and digits
                h.program.apply(self, data)
                adr = self.model.jnt_qposadr[self.model.body_jntadr[h.palm_body]]
                data.qpos[adr:adr + 3] = data.mocap_pos[h.mocap_id]
                data.qpos[adr + 3:adr + 7] = data.mocap_quat[h.mocap_id]
                data.qpos[h.qpos_adr] = data.ctrl[h.actuator_ids]

        for p in self.people:
            p.pose(self.model, data)
        self.place_cameras(data.time)

    def control(self, data):
        """Set the drives for ``data.time`` (called before every physics step)."""
        if self.hand is not None and self.hand.program is not None:
            self.hand.program.apply(self, data)

    def after_step(self, data):
        """Put kinematically played subjects, and a panning rig, where they are at the new
        ``data.time``."""
        for p in self.people:
            p.pose(self.model, data)
        self.place_cameras(data.time)


def _pan_about(rig, angle: float) -> np.ndarray:
    """4x4 world rotation by ``angle`` about the vertical through the rig's centre."""
    c = (rig.left.center_m + rig.right.center_m) / 2
    ca, sa = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[:3, :3] = [[ca, -sa, 0], [sa, ca, 0], [0, 0, 1]]
    T[:3, 3] = c - T[:3, :3] @ c
    return T


@dataclass(frozen=True)
class HandState:
    """Where the hand lives in a compiled scene."""

    spec: object  # the participant's sim.hand.spec.HandSpec
    initial_joints_rad: np.ndarray  # (20,) JOINT_NAMES order
    qpos_adr: np.ndarray  # (20,) qpos index of each joint
    actuator_ids: np.ndarray  # (20,) position actuator of each joint
    mocap_id: int  # the palm's drive target
    palm_body: int
    sensor_site_ids: np.ndarray  # (8,) sites of the tracker sensors, SENSOR_NAMES order
    program: object = None  # what drives the hand: sim.motion.grasp.GraspProgram or sim.motion.rigid.RigidMotion
    grasp_object_body: int = -1
    digit_bodies: dict = field(default_factory=dict)  # digit (and "palm") -> body ids


@dataclass(frozen=True)
class HumanoidState:
    """Where the humanoid lives in a compiled scene, and its kinematic playback: at every
    step its joints and root are set from the motion sequence (velocities from a central
    difference over one physics step), then the root is raised or lowered so that the lower
    foot's sole touches the floor (feet grounded: a knee bend lowers the pelvis)."""

    body: object  # models.humanoid.spec.Body
    motion: object  # sim.humanoid.motions.MotionSequence
    qpos_adr: np.ndarray  # (30,) humanoid.spec.JOINT_NAMES order
    dof_adr: np.ndarray  # (30,)
    root_qpos_adr: int
    root_dof_adr: int
    origin_m: np.ndarray  # floor point between the feet at the start
    yaw0_rad: float
    floor_z_m: float
    foot_geoms: np.ndarray  # (2,) the foot boxes
    pelvis_body: int
    cylinder_sites: np.ndarray  # (11, 2) site ids of the cylinders' ends, CYLINDERS order
    cylinder_radius_m: np.ndarray  # (11,)
    skin_part_ids: tuple = ()  # parts whose surface is bare skin (head, hands; forearms with short sleeves)
    appear_s: float = 0.0  # before this time the person is away (HIDDEN_DEPTH_M under the floor): background only
    prefix: str = "person/"  # of its names in the scene
    config: dict = field(default_factory=dict)  # the scenario section it comes from

    @property
    def joint_names(self) -> tuple:
        return humanoid_spec.JOINT_NAMES

    @property
    def person(self) -> int:
        return self.body.person

    def _set(self, model, data, t):
        q = self.motion.angles_rad(t)
        data.qpos[self.qpos_adr] = q
        yaw = self.yaw0_rad + self.motion.yaw_rad(t)
        a = self.root_qpos_adr
        data.qpos[a:a + 3] = self.origin_m + [0.0, 0.0, self.body.heights_m["pelvis"]]
        data.qpos[a + 3:a + 7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        mujoco.mj_kinematics(model, data)
        sole = min(geom_bottom_z(model, data, int(g)) for g in self.foot_geoms)
        data.qpos[a + 2] += self.floor_z_m - sole
        return q, yaw

    def pose(self, model, data):
        t, h = data.time, 1e-3
        if t < self.appear_s - 1e-9:  # not in the scene yet: parked under the floor, at rest
            self._set(model, data, t)
            data.qpos[self.root_qpos_adr + 2] -= HIDDEN_DEPTH_M
            data.qvel[self.dof_adr] = 0.0
            data.qvel[self.root_dof_adr:self.root_dof_adr + 6] = 0.0
            return
        q1, y1 = self._set(model, data, t + h)
        z1 = data.qpos[self.root_qpos_adr + 2]
        q0, y0 = self._set(model, data, t - h)
        z0 = data.qpos[self.root_qpos_adr + 2]
        self._set(model, data, t)
        data.qvel[self.dof_adr] = (q1 - q0) / (2 * h)
        d = self.root_dof_adr
        data.qvel[d:d + 6] = [0.0, 0.0, (z1 - z0) / (2 * h), 0.0, 0.0, (y1 - y0) / (2 * h)]


#: How far under the floor a person waits before ``subject.appear_s`` (out of every view).
HIDDEN_DEPTH_M = 50.0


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


def hand_spec_for(scn: Scenario):
    """The simulated hand of a scenario: its participant's (the tracker keeps the nominal)."""
    return participant_spec(scn["subject"]["participant"])


def rig_from_scenario(scn: Scenario) -> StereoRig:
    """The scenario's stereo rig; raises ScenarioError for a rig that cannot be rendered."""
    r = scn["rig"]
    try:
        world_from_rig = look_at(r["position_m"], r["look_at_m"])
        rig = make_stereo_rig(world_from_rig, r["size_px"], r["focal_px"], r["baseline_m"], r["distortion"],
                              r["principal_offset_px"], r["toe_in_deg"])
    except ValueError as e:
        raise ScenarioError(scn.source, "rig", str(e)) from None
    for cam in rig.cameras:
        try:
            render_camera_for(cam)
        except ValueError as e:
            raise ScenarioError(scn.source, "rig.distortion", f"{e} (with size_px, focal_px and principal_offset_px "
                                f"as given)") from None
    return rig


def build_scene(scn: Scenario) -> Scene:
    """Assemble and compile the MuJoCo model of a resolved scenario."""
    rig = rig_from_scenario(scn)
    spec = mujoco.MjSpec()
    spec.modelname = scn.name
    spec.option.timestep = scn["physics_dt_s"]
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST  # stiff hand actuators
    # MuJoCo's soft friction lets a held object creep under a steady load (measured: a 0.32 kg
    # cup crept 6-10 mm in 0.5 s in a closed hand); the no-slip post-solver removes the creep.
    # It costs 8-11 ms of physics per frame (measured), so only scenes that grasp get it.
    subj = scn["subject"]
    if subj["type"] == "hand" and subj["grasp"]["type"] != "none":
        spec.option.noslip_iterations = NOSLIP_ITERATIONS
    spec.stat.extent = 1.0
    spec.stat.center = [0, 0, 0]
    spec.visual.map.znear, spec.visual.map.zfar = ZNEAR_M, ZFAR_M
    rcams = [render_camera_for(c) for c in rig.cameras]
    spec.visual.global_.offwidth = max(c.width for c in rcams)
    spec.visual.global_.offheight = max(c.height for c in rcams)
    spec.visual.quality.shadowsize = 2048
    # MuJoCo's default sphere/cylinder tessellation (28 slices, 16 stacks) puts a 5 cm sphere's
    # facets up to 4 mm inside its true surface near the outline (measured); 64 x 32 gives a
    # sagitta of r (1 - cos(pi/32)) = 0.24 mm and costs about 2 ms more per 640x480 view
    spec.visual.quality.numslices, spec.visual.quality.numstacks = 64, 32
    spec.visual.headlight.active = 0
    sc = scn["scene"]
    world = spec.worldbody
    extras: dict = {}
    parts = {name: [] for name in FIXED_PARTS}  # part name -> list of geom names

    # floor
    floor = world.add_geom()
    floor.name, floor.type = "floor", mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [30, 30, 0.1]
    floor.rgba = list(sc["floor_color_rgb"]) + [1]
    parts["floor"].append("floor")

    # back wall, perpendicular to the horizontal viewing direction, behind the look-at point
    rigcfg = scn["rig"]
    view = np.subtract(rigcfg["look_at_m"], rigcfg["position_m"])[:2]
    view /= np.linalg.norm(view)
    bg = sc["background"]
    wall_center = np.array(rigcfg["look_at_m"][:2]) + view * bg["distance_m"]
    yaw = math.atan2(view[1], view[0])
    wall_quat = euler_xyz_to_quat([0, 0, math.degrees(yaw)])
    material = None
    if bg["type"] in ("texture", "clutter"):
        tex = spec.add_texture()
        tex.name, tex.type = "wall_tex", mujoco.mjtTexture.mjTEXTURE_2D
        img = _texture(rng_stream(scn.seed, 3), 256, bg["color_rgb"], bg["color2_rgb"])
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
        rng = rng_stream(scn.seed, 2)
        items = []
        side = np.array([-view[1], view[0]])
        for i in range(bg["clutter_count"]):
            kind = ["box", "cylinder", "sphere"][int(rng.integers(3))]
            along = rng.uniform(0.45, max(0.5, bg["distance_m"] - 0.15))
            across = rng.uniform(-1.6, 1.6)
            size = rng.uniform(0.05, 0.25, 3)
            rgba = list(rng.uniform(0.1, 0.95, 3)) + [1.0]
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
            g.quat = list(euler_xyz_to_quat([0, 0, yaw_c]))
            parts["clutter"].append(g.name)
            items.append({"name": g.name, "kind": kind, "pos_m": [float(v) for v in g.pos],
                          "size_m": [float(v) for v in g.size], "yaw_deg": float(yaw_c), "rgba": [float(v) for v in rgba]})
        extras["clutter"] = items

    # office furniture against the wall (sim/furniture.py), in the wall frame: x into the room
    if bg["furniture"]:
        face = wall_center - view * 0.02  # the wall's face towards the rig
        left = np.array([-view[1], view[0]])
        furn_quat = list(euler_xyz_to_quat([0, 0, math.degrees(yaw) + 180.0]))
        items = []
        for fg in office_layout(rng_stream(scn.seed, 6)):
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
        lt.diffuse = [light_cfg["diffuse"]] * 3
        lt.specular = [0.15] * 3
        lt.castshadow = True
        lt.type = mujoco.mjtLightType.mjLIGHT_SPOT
        lt.cutoff = 50

    # objects
    object_names, kp_names, kp_part_names = [], list(table_kps), ["table"] * len(table_kps)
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
        frame.quat = list(euler_xyz_to_quat(obj["euler_deg"]))
        prefix = obj["name"] + "/"
        site_names = [s.name for s in child.sites]  # before attach renames them
        if obj["color_rgb"] is not None:
            for g in child.geoms:
                g.rgba = list(obj["color_rgb"]) + [1]
        spec.attach(child, prefix=prefix, frame=frame)
        object_names.append(obj["name"])
        parts[obj["name"]] = []
        for s in site_names:
            kp_names.append(prefix + s)
            kp_part_names.append(obj["name"])

    # the subject: the participant's hand, its palm welded to a mocap target at the given pose
    hand = None
    subj = scn["subject"]
    if subj["type"] == "hand":
        hand = hand_spec_for(scn)
        child = mujoco.MjSpec.from_string(hand_xml(hand))
        frame = world.add_frame()
        frame.pos = list(subj["position_m"])
        frame.quat = list(euler_xyz_to_quat(subj["euler_deg"]))
        site_names = [s.name for s in child.sites]
        spec.attach(child, prefix="hand/", frame=frame)
        for body in BODY_NAMES:
            parts[f"hand/{body}"] = []
        for s_name in site_names:
            kp_names.append("hand/" + s_name)
            kp_part_names.append(None)  # the part of the site's body, filled in after compiling

    # the humanoid (a person of models/humanoid/, played kinematically) and any bystanders
    people = []  # (prefix, body, config)
    if subj["type"] == "humanoid":
        people.append(("person/", subj))
    for i, other in enumerate(subj["others"]):
        people.append((f"person{i + 2}/", other))
    people = [(prefix, _person_body(cfg), cfg) for prefix, cfg in people]
    external = load_mapping(subj["model"]) if subj["type"] == "humanoid" and subj["model"] else None
    for k, (prefix, body, _) in enumerate(people):
        if k == 0 and external is not None:
            _attach_external(spec, world, prefix, external, parts, kp_names, kp_part_names)
        else:
            _attach_person(spec, world, prefix, body, parts, kp_names, kp_part_names)

    # stereo cameras (fixed, in the world); MuJoCo renders their distortion-free render cameras
    for cam, rcam in zip(rig.cameras, rcams):
        mj = camera_to_mujoco(rcam)
        c = world.add_camera()
        c.name, c.pos, c.quat = cam.name, list(mj["pos"]), list(mj["quat"])
        c.resolution, c.sensor_size = mj["resolution"], mj["sensor_size"]
        c.focal_pixel, c.principal_pixel = mj["focal_pixel"], mj["principal_pixel"]

    try:
        model = spec.compile()
    except Exception as e:
        raise ScenarioError(scn.source, "objects", f"MuJoCo cannot compile the scene: {str(e).splitlines()[0]}") from None

    part_names = list(parts)
    geom_part = np.zeros(model.ngeom, np.int32)
    name_to_part = {g: part_names.index(p) for p, gs in parts.items() for g in gs}
    obj_body_ids = []
    for name in object_names:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{name}/{_root_body_name(model, name)}")
        obj_body_ids.append(bid)
    for gid in range(model.ngeom):
        gname = model.geom(gid).name
        if gname in name_to_part:
            geom_part[gid] = name_to_part[gname]
            continue
        body_name = model.body(model.geom_bodyid[gid]).name
        if body_name in parts:  # bodies that are parts of their own (the hand's segments)
            geom_part[gid] = part_names.index(body_name)
            continue
        root = model.body_rootid[model.geom_bodyid[gid]]
        rname = model.body(root).name
        owner = rname.split("/", 1)[0]
        if owner not in part_names:
            raise RuntimeError(f"geom {gname!r} belongs to no part")
        geom_part[gid] = part_names.index(owner)

    site_ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n) for n in kp_names], np.int64)
    kp_part_names = [p if p is not None else model.body(model.site_bodyid[sid]).name
                     for p, sid in zip(kp_part_names, site_ids)]
    kp_part = np.array([part_names.index(p) for p in kp_part_names], np.int32)
    cam_ids = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, c.name) for c in rig.cameras)
    obj_geoms = [np.flatnonzero(model.body_rootid[model.geom_bodyid] == b) for b in obj_body_ids]
    for i, g in enumerate(obj_geoms):
        if not len(g):
            raise ScenarioError(scn.source, f"objects[{i}].file", f"object {object_names[i]} has no geoms")
    hand_state = None
    if hand is not None:
        q0 = posture_rad(subj["posture"], hand.limits_rad, subj["joints_deg"])
        qadr = np.array([model.jnt_qposadr[model.joint(f"hand/{n}").id] for n in JOINT_NAMES])
        act = np.array([model.actuator(f"hand/act_{n}").id for n in JOINT_NAMES])
        sensor_ids = np.array([model.site(f"hand/sensor_{n}").id for n in SENSOR_NAMES])
        hand_state = HandState(hand, q0, qadr, act, model.body("hand/hand_target").mocapid[0],
                               model.body("hand/palm").id, sensor_ids)
        extras["hand"] = hand.summary() | {"nominal": load_spec().summary(), "initial_joints_rad": q0.tolist()}
        mo = subj["motion"]
        if mo["type"] == "rigid":
            program = RigidMotion(np.array(subj["position_m"], float), euler_xyz_to_quat(subj["euler_deg"]),
                                  np.array(mo["translation_m"]), np.radians(mo["rotation_deg"]), mo["period_s"], q0)
            hand_state = dataclasses.replace(hand_state, program=program)
            extras["hand_motion"] = program.summary()
        g = subj["grasp"]
        if g["type"] != "none":
            o = next(o for o in scn["objects"] if o["name"] == g["object"])
            program = plan(g["type"], o["type"], o["name"], o["position_m"], math.radians(o["euler_deg"][2]), hand,
                           rng_stream(scn.seed, 5, g["trial"]), g["go_time_s"], g["lift_m"], g["approach_deg"])
            oid = object_names.index(o["name"])
            hand_state = dataclasses.replace(hand_state, program=program, grasp_object_body=int(obj_body_ids[oid]),
                                             digit_bodies={d: {model.body(f"hand/{d}_{k}").id for k in range(3)}
                                                           for d in DIGITS} | {"palm": {model.body("hand/palm").id}})
            extras["grasp"] = program.summary() | {"trial": g["trial"], "participant": subj["participant"]}
    states = [_external_state(model, prefix, external, body, cfg, part_names) if k == 0 and external is not None
              else _humanoid_state(model, prefix, body, cfg, part_names) for k, (prefix, body, cfg) in enumerate(people)]
    humanoid_state = states[0] if subj["type"] == "humanoid" else None
    bystanders = tuple(states[1:] if humanoid_state is not None else states)
    for key, st in ([("humanoid", humanoid_state)] if humanoid_state is not None else []) + [
            (f"bystander{i + 1}", b) for i, b in enumerate(bystanders)]:
        common = {"joint_names": list(st.joint_names), "cylinder_names": list(CYLINDERS),
                  "cylinder_radius_m": st.cylinder_radius_m.tolist(), "motions": [dict(m) for m in st.config["motions"]]}
        if isinstance(st, ExternalHumanoidState):
            extras[key] = {"person": 0, "model": st.ext.source, "mjcf": st.ext.mjcf,
                           "motion_source_person": st.config["person"]} | common
        else:
            b = st.body
            extras[key] = {"person": b.person, "height_m": b.height_m, "mass_kg": b.mass_kg,
                           "look": dataclasses.asdict(b.look)} | common
    return Scene(scn, spec, model, rig, cam_ids, part_names, geom_part, kp_names, site_ids, kp_part,
                 object_names, np.array(obj_body_ids, np.int64), obj_geoms, extras, hand_state, humanoid_state,
                 bystanders)


def _person_body(cfg):
    body = person_body(cfg["person"])
    look = {k: tuple(cfg[k]) for k in ("top_rgb", "bottom_rgb") if cfg.get(k) is not None}
    return dataclasses.replace(body, look=dataclasses.replace(body.look, **look)) if look else body


def _attach_person(spec, world, prefix, body, parts, kp_names, kp_part_names):
    """Attach ``body``'s humanoid under ``prefix``: its bodies become parts, its sites
    keypoints (except the cylinder ends, which are ground truth of their own)."""
    child = humanoid_mjspec(body)
    site_names = [s.name for s in child.sites]
    body_names = [b.name for b in child.bodies if b.name and b.name != "world"]
    spec.attach(child, prefix=prefix, frame=world.add_frame())
    for b in body_names:
        parts[prefix + b] = []
    for s_name in site_names:
        if not s_name.startswith("cyl_"):
            kp_names.append(prefix + s_name)
            kp_part_names.append(None)


def _attach_external(spec, world, prefix, ext, parts, kp_names, kp_part_names):
    """Attach an external humanoid (sim/humanoid/external.py) under ``prefix``: its mapped
    parts, and its keypoints (each in the part of its body)."""
    child = external_mjspec(ext)
    body_part = {b: part for part, bodies in ext.parts.items() for b in bodies}
    geoms = [(g.name, body_part[g.parent.name]) for g in child.geoms]
    spec.attach(child, prefix=prefix, frame=world.add_frame())
    for part in ext.parts:
        parts[prefix + part] = []
    for gname, part in geoms:
        parts[prefix + part].append(prefix + gname)
    for name, (b, _) in ext.keypoints.items():
        kp_names.append(prefix + name)
        kp_part_names.append(prefix + body_part[b])


def _segments(cfg) -> list:
    return [Segment(m["type"], m["duration_s"], {k: v for k, v in m.items() if k not in ("type", "duration_s")})
            for m in cfg["motions"]]


def _external_state(model, prefix, ext, body, cfg, part_names) -> ExternalHumanoidState:
    """Playback of an external subject: the motions of our person ``body`` retargeted."""
    rt = Retargeter(ext, humanoid_mjspec(body), MotionSequence(_segments(cfg), body.spec, cfg["blend_s"]),
                    math.radians(cfg["yaw_deg"]))
    jid = [model.joint(prefix + n).id for n in rt.hinge_names]
    root = int(model.body_jntadr[model.body(prefix + ext.root).id])
    foot_bodies = [model.body(prefix + b).id for p in ext.feet for b in ext.parts[p]]
    feet = np.flatnonzero(np.isin(model.geom_bodyid, foot_bodies))
    return ExternalHumanoidState(
        ext, rt, rt.hinge_names, model.jnt_qposadr[jid].copy(), model.jnt_dofadr[jid].copy(),
        int(model.jnt_qposadr[root]), int(model.jnt_dofadr[root]), np.array([*cfg["position_m"][:2], 0.0]),
        model.site(prefix + "pelvis").id, feet,
        np.array([[model.site(f"{prefix}cyl_{c}_{k}").id for k in (0, 1)] for c in CYLINDERS]),
        cylinder_radii(ext), tuple(part_names.index(prefix + p) for p in ext.skin), cfg["appear_s"], prefix, cfg)


def _humanoid_state(model, prefix, body, cfg, part_names) -> "HumanoidState":
    names = humanoid_spec.JOINT_NAMES
    jid = [model.joint(f"{prefix}{n}").id for n in names]
    root = model.joint(f"{prefix}root").id
    segments = _segments(cfg)
    cyl = capsule_segments(body)
    skin = SKIN_PARTS + (("forearm_left", "forearm_right") if body.look.sleeves == "short" else ())
    return HumanoidState(
        body, MotionSequence(segments, body.spec, cfg["blend_s"]), model.jnt_qposadr[jid].copy(),
        model.jnt_dofadr[jid].copy(), int(model.jnt_qposadr[root]), int(model.jnt_dofadr[root]),
        np.array([*cfg["position_m"][:2], 0.0]), math.radians(cfg["yaw_deg"]), 0.0,  # on the floor (z = 0)
        np.array([model.geom(f"{prefix}foot_{s}").id for s in ("left", "right")]), model.body(f"{prefix}pelvis").id,
        np.array([[model.site(f"{prefix}cyl_{c}_{k}").id for k in (0, 1)] for c in CYLINDERS]),
        np.array([cyl[c][2] for c in CYLINDERS]),
        tuple(part_names.index(f"{prefix}{p}") for p in skin), cfg["appear_s"], prefix, cfg)


def _root_body_name(model, object_name: str) -> str:
    for b in range(model.nbody):
        n = model.body(b).name
        if n.startswith(object_name + "/") and model.body_parentid[b] == 0:
            return n.split("/", 1)[1]
    raise RuntimeError(f"object {object_name} has no body")
