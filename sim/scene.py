"""Scene assembly: a resolved scenario becomes a MuJoCo model (through ``mujoco.MjSpec``).

Three parts, each in its module, added in this order (the order fixes the model's ids):
- the static world (:mod:`sim.world`): floor, back wall, clutter, furniture, table, lights
  and the scenario's objects;
- the subjects (:mod:`sim.subjects`): the participant's hand, or a person, and bystanders;
- the cameras (:mod:`sim.rig`): the stereo rig, fixed MuJoCo cameras, and how the rig moves
  (a robot head's pan), replayed every physics step.

Parts. Every geom belongs to one named *part*; segmentation images store part ids and the
ground truth counts pixels per part. Part 0 is ``none`` (no surface rendered), then the
fixed parts of :data:`sim.assembly.FIXED_PARTS`, then the objects, the hand's segments and
the people's bodies.

Clip planes and the depth buffer: the model's extent is fixed to 1 m so that znear and zfar
are exactly :data:`sim.render.base.ZNEAR_M` / ``ZFAR_M`` (MuJoCo scales its clip planes by
the extent).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from models.camera import render_camera_for

from .assembly import Assembly
from .humanoid.playback import HumanoidState
from .render.base import ZFAR_M, ZNEAR_M
from .rig import RigMotion, add_cameras, rig_from_scenario
from .scenario import Scenario, ScenarioError
from .subjects import HandState, add_hand, add_people, hand_state, people_states
from .world import add_objects, add_static_world

#: Iterations of MuJoCo's no-slip solver (see build_scene).
NOSLIP_ITERATIONS = 5


@dataclass(kw_only=True)
class Scene:
    """A compiled scene. Arrays index the model's geoms/sites/bodies."""

    scenario: Scenario
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    rig_motion: RigMotion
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
    hand: HandState | None = None
    humanoid: HumanoidState | None = None
    bystanders: tuple = ()  # more people (HumanoidState), subject.others
    keypoint_allowed: np.ndarray | None = None  # (K, P) parts that may show keypoint k (sim/visibility.py)
    keypoint_radius_m: np.ndarray | None = None  # (K,) its depth inside its own geoms (sim/visibility.py)
    skin: object = None  # sim.hand.appearance.SkinUpdater of a realistic hand (the renderer calls it per frame)
    _panned: bool = False

    @property
    def rig(self):
        """The stereo rig at t = 0 (as calib.yaml records it)."""
        return self.rig_motion.rig

    @property
    def people(self) -> tuple:
        """Every played person: the subject first (when it is a humanoid), then the bystanders."""
        return ((self.humanoid,) if self.humanoid is not None else ()) + self.bystanders

    @property
    def cameras(self):
        """The cameras at t = 0 (as calib.yaml records them); :meth:`cameras_at` for a panning rig."""
        return self.rig.cameras

    def cameras_at(self, t: float):
        """The cameras at time ``t`` (:meth:`sim.rig.RigMotion.cameras_at`)."""
        return self.rig_motion.cameras_at(t)

    def place_cameras(self, t: float):
        """Move the model's cameras to where :meth:`cameras_at` says (the renderer draws from
        them after the next mj_kinematics)."""
        if self.rig_motion.pan_rad(t) == 0.0 and not self._panned:
            return
        self._panned = True
        for cid, (pos, quat) in zip(self.camera_ids, self.rig_motion.mujoco_poses_at(t)):
            self.model.cam_pos[cid], self.model.cam_quat[cid] = pos, quat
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


def _options(scn: Scenario, rig) -> mujoco.MjSpec:
    """A new spec with the scenario's physics options and the rendering settings."""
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
    return spec


def build_scene(scn: Scenario, *, images: bool = True) -> Scene:
    """Assemble and compile the MuJoCo model of a resolved scenario (module docstring).
    ``images=False``: a scene that is only stepped (``check-grasps``): the realistic hand's
    skin, which only the cameras see, is left out (its geoms have no mass and no contacts, so
    the physics is the same: tests/test_hand_appearance.py)."""
    rig = rig_from_scenario(scn)
    a = Assembly(_options(scn, rig), images=images)
    add_static_world(a, scn)
    object_names = add_objects(a, scn)
    hand = add_hand(a, scn)
    people, external = add_people(a, scn)
    add_cameras(a, rig)
    spec, parts, extras = a.spec, a.parts, a.extras
    kp_names, kp_part_names = a.keypoint_names, a.keypoint_parts

    try:
        model = spec.compile()
    except Exception as e:
        raise ScenarioError(scn.source, "objects", f"MuJoCo cannot compile the scene: {str(e).splitlines()[0]}") from None

    part_names = list(parts)
    obj_body_ids = []
    for i, name in enumerate(object_names):
        root = _root_body_name(model, name)
        if root is None:
            field = f"objects[{i}].file" if scn["objects"][i]["type"] == "mjcf" else f"objects[{i}].type"
            raise ScenarioError(scn.source, field, f"object {name}: its MJCF's top-level body needs a name")
        obj_body_ids.append(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{name}/{root}"))
    geom_part = _geom_parts(model, parts)

    site_ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n) for n in kp_names], np.int64)
    kp_part_names = [p if p is not None else model.body(model.site_bodyid[sid]).name
                     for p, sid in zip(kp_part_names, site_ids)]
    kp_part = np.array([part_names.index(p) for p in kp_part_names], np.int32)
    cam_ids = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, c.name) for c in rig.cameras)
    obj_geoms = [np.flatnonzero(model.body_rootid[model.geom_bodyid] == b) for b in obj_body_ids]
    for i, g in enumerate(obj_geoms):
        if not len(g):
            raise ScenarioError(scn.source, f"objects[{i}].file", f"object {object_names[i]} has no geoms")
    hand_st = hand_state(model, scn, hand, object_names=object_names, object_body_ids=obj_body_ids, extras=extras)
    humanoid_st, bystanders = people_states(model, scn, people, external=external, part_names=part_names, extras=extras)
    scene = Scene(scenario=scn, spec=spec, model=model, rig_motion=RigMotion.from_scenario(scn, rig), camera_ids=cam_ids,
                  part_names=part_names, geom_part=geom_part, keypoint_names=kp_names, keypoint_site_ids=site_ids,
                  keypoint_part=kp_part, object_names=object_names, object_body_ids=np.array(obj_body_ids, np.int64),
                  object_geoms=obj_geoms, extras=extras, hand=hand_st, humanoid=humanoid_st, bystanders=bystanders)
    from .visibility import allowed_parts, keypoint_radii

    scene.keypoint_allowed, scene.keypoint_radius_m = allowed_parts(scene), keypoint_radii(scene)
    if a.skin is not None:
        from .hand.appearance import SkinUpdater

        scene.skin = SkinUpdater(model, a.skin)
    return scene


def _geom_parts(model, parts: dict) -> np.ndarray:
    """(ngeom,) part id of every geom: named in its part, or the part of its body (the hand's
    segments, a person's bodies), or of its top-level body's owner (an object)."""
    part_names = list(parts)
    geom_part = np.zeros(model.ngeom, np.int32)
    name_to_part = {g: part_names.index(p) for p, gs in parts.items() for g in gs}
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
    return geom_part


def _root_body_name(model, object_name: str) -> str | None:
    """The name (without the object's prefix) of the object's top-level body; None when it has
    no named one."""
    for b in range(model.nbody):
        n = model.body(b).name
        if n.startswith(object_name + "/") and model.body_parentid[b] == 0:
            return n.split("/", 1)[1]
    return None
