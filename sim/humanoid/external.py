"""An external MuJoCo humanoid as the subject, described by a small keypoint-mapping file.

The mapping file (YAML; ``models/humanoid/external/humanoid_CMU.yaml`` is the one for
dm_control's ``humanoid_CMU.xml``) says:

``model``
    the MJCF file, relative to the mapping file, or ``{package: NAME, file: PATH}`` for a file
    inside an installed Python package.
``root``
    the body that carries the model's free joint.
``keypoints``
    ``NAME: [BODY, [x, y, z]]``: a point in a body's frame, m. Every point of the mass-spring
    model (:data:`models.humanoid.spec.MASS_SPRING_POINTS`) and ``face_center``,
    ``hand_center_left`` and ``hand_center_right`` are required; more are allowed.
``parts``
    ``PART: [BODY, ...]``: bodies drawn as one part (``head``, ``hand_left``, ...); a body not
    named here is a part of its own.
``skin``
    the parts whose surface is skin (each is one skin identity in the ground truth).
``cylinders``
    each of the 11 cylinders of :data:`models.humanoid.spec.CYLINDERS`, either ``{geom: NAME}``
    (a capsule or cylinder geom: its axis ends and radius) or ``{from: KEYPOINT, to:
    KEYPOINT, radius_m: R}``.
``feet``
    the parts that stand on the floor.

How it is played. The external model keeps its own shape, joints and materials; in the
scene it is static apart from the pose (no contacts, gravity compensated, its actuators,
sensors, floor, lights, cameras and skybox dropped). The subject's motions are the library's
(:mod:`sim.humanoid.motions`), retargeted by the keypoints: at every physics step the
person of our own model named by ``subject.person`` plays the motion, and the external
model's hinge joints are solved (bounded least squares, warm-started from the step before)
so that the *directions* of the segments between keypoints (:data:`RETARGET_PAIRS`) match
our model's; proportions may differ. A small pull towards the model's own rest angles
(weight :data:`REST_WEIGHT`) fixes what the directions leave open (finger and toe joints,
forearm twist). The root turns with our model's yaw: the frame made by the rest pose's hip
line and the vertical is turned onto our pelvis frame. The root is then placed so that the
lowest point of the ``feet`` parts touches the floor, with the pelvis keypoint over the
subject position. Velocities are not part of this playback: ``qvel`` of the subject stays
zero. The solve costs about 5 ms per physics step for the CMU model (56 hinges; measured
on the 2-core development machine), so such a scene generates at about 4 frames a second
at 640x480 and 8 physics steps per frame.

Ground truth. ``humanoid_joint_names`` and ``humanoid_joints_rad`` are the external model's
own hinge joints; keypoints, cylinders, parts and skin identities are as for our humanoid
(FORMAT.md).
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from scipy.optimize import least_squares

from models.specfile import numbers, read_mapping

from models.humanoid.spec import CYLINDERS, MASS_SPRING_POINTS

from .playback import HIDDEN_DEPTH_M, geom_bottom_z

REQUIRED_KEYPOINTS = MASS_SPRING_POINTS + ("face_center", "hand_center_left", "hand_center_right")
#: Segments whose directions the retargeting matches (keypoint pairs).
RETARGET_PAIRS = (("pelvis", "waist"), ("waist", "neck"), ("neck", "head"), ("head", "face_center"),
                  ("shoulder_right", "shoulder_left")) + tuple(
    pair for s in ("left", "right") for pair in (
        (f"shoulder_{s}", f"elbow_{s}"), (f"elbow_{s}", f"wrist_{s}"), (f"wrist_{s}", f"hand_center_{s}"),
        (f"hip_{s}", f"knee_{s}"), (f"knee_{s}", f"ankle_{s}")))
#: Weight of the pull towards the rest angles, per radian, against unit-direction residuals.
REST_WEIGHT = 0.05


class ExternalModelError(ValueError):
    """A bad mapping file or model: the message is one line naming the file and the field."""


@dataclass(frozen=True)
class ExternalModel:
    """A validated keypoint-mapping file."""

    source: str  # the mapping file
    mjcf: str  # the model file, absolute
    root: str
    keypoints: dict  # name -> (body, (x, y, z))
    parts: dict  # part -> tuple of bodies (every body of the root's subtree, in one part each)
    skin: tuple
    cylinders: dict  # cylinder -> ("geom", name) or ("points", from, to, radius)
    feet: tuple


def _model_path(raw, src, base: Path) -> Path:
    if isinstance(raw, str):
        p = (base / raw).resolve()
    elif isinstance(raw, dict) and set(raw) == {"package", "file"}:
        spec = importlib.util.find_spec(str(raw["package"]))
        if spec is None or not spec.submodule_search_locations:
            raise ExternalModelError(f"{src}: model.package: Python package {raw['package']!r} is not installed")
        p = Path(list(spec.submodule_search_locations)[0]) / str(raw["file"])
    else:
        raise ExternalModelError(f"{src}: model: expected a file name or {{package: NAME, file: PATH}}, got {raw!r}")
    if not p.is_file():
        raise ExternalModelError(f"{src}: model: file not found: {p}")
    return p


def load_mapping(path) -> ExternalModel:
    """Read and check a keypoint-mapping file against its model (bodies, geoms and parts exist)."""
    path = Path(path)
    src = str(path)
    raw = read_mapping(path, "keypoint-mapping file", ExternalModelError)
    for key in ("model", "root", "keypoints", "parts", "skin", "cylinders", "feet"):
        if key not in raw:
            raise ExternalModelError(f"{src}: {key}: required field is missing")
    unknown = set(raw) - {"model", "root", "keypoints", "parts", "skin", "cylinders", "feet", "description"}
    if unknown:
        raise ExternalModelError(f"{src}: {sorted(unknown)[0]}: unknown key")
    mjcf = _model_path(raw["model"], src, path.parent)
    try:
        model = mujoco.MjModel.from_xml_path(str(mjcf))
    except Exception as e:
        raise ExternalModelError(f"{src}: model: MuJoCo cannot load {mjcf}: {str(e).splitlines()[0]}") from None
    bodies = {model.body(b).name for b in range(model.nbody)}
    root = str(raw["root"])
    if root not in bodies:
        raise ExternalModelError(f"{src}: root: no body {root!r} in {mjcf.name}")
    rid = model.body(root).id
    if model.body_jntnum[rid] != 1 or model.jnt_type[model.body_jntadr[rid]] != mujoco.mjtJoint.mjJNT_FREE:
        raise ExternalModelError(f"{src}: root: body {root!r} has no free joint")
    subtree = [model.body(b).name for b in range(model.nbody) if model.body_rootid[b] == rid]
    kps = {}
    if not isinstance(raw["keypoints"], dict):
        raise ExternalModelError(f"{src}: keypoints: expected a mapping of names to [BODY, [x, y, z]]")
    for name, v in raw["keypoints"].items():
        where = f"{src}: keypoints.{name}"
        if not isinstance(v, list) or len(v) != 2 or not isinstance(v[0], str):
            raise ExternalModelError(f"{where}: expected [BODY, [x, y, z]], got {v!r}")
        if v[0] not in subtree:
            raise ExternalModelError(f"{where}: no body {v[0]!r} under {root!r} in {mjcf.name}")
        kps[str(name)] = (v[0], numbers(v[1], 3, f"{where}[1]", lo=-5, hi=5, err=ExternalModelError))
    for name in REQUIRED_KEYPOINTS:
        if name not in kps:
            raise ExternalModelError(f"{src}: keypoints.{name}: required keypoint is missing")
    parts, owner = {}, {}
    if not isinstance(raw["parts"], dict):
        raise ExternalModelError(f"{src}: parts: expected a mapping of part names to lists of bodies")
    for part, bl in raw["parts"].items():
        if not isinstance(bl, list) or not bl:
            raise ExternalModelError(f"{src}: parts.{part}: expected a non-empty list of bodies")
        for b in bl:
            if b not in subtree:
                raise ExternalModelError(f"{src}: parts.{part}: no body {b!r} under {root!r} in {mjcf.name}")
            if b in owner:
                raise ExternalModelError(f"{src}: parts.{part}: body {b!r} is already in part {owner[b]!r}")
            owner[b] = str(part)
        parts[str(part)] = tuple(bl)
    for b in subtree:
        if b not in owner:
            if b in parts:
                raise ExternalModelError(f"{src}: parts.{b}: a part may not take the name of a body outside it")
            parts[b] = (b,)
    for key in ("skin", "feet"):
        if not isinstance(raw[key], list) or not raw[key]:
            raise ExternalModelError(f"{src}: {key}: expected a non-empty list of parts")
        for p in raw[key]:
            if not isinstance(p, str) or p not in parts:
                raise ExternalModelError(f"{src}: {key}: no part {p!r} (parts: {', '.join(parts)})")
    cyl = {}
    craw = raw["cylinders"] if isinstance(raw["cylinders"], dict) else {}
    for name in CYLINDERS:
        where = f"{src}: cylinders.{name}"
        v = craw.get(name)
        if isinstance(v, dict) and set(v) == {"geom"}:
            try:
                g = model.geom(str(v["geom"]))
            except KeyError:
                raise ExternalModelError(f"{where}.geom: no geom {v['geom']!r} in {mjcf.name}") from None
            if int(g.type[0]) not in (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)):
                raise ExternalModelError(f"{where}.geom: {v['geom']!r} is not a capsule or cylinder")
            cyl[name] = ("geom", str(v["geom"]))
        elif isinstance(v, dict) and set(v) == {"from", "to", "radius_m"}:
            for k in ("from", "to"):
                if not isinstance(v[k], str) or v[k] not in kps:
                    raise ExternalModelError(f"{where}.{k}: no keypoint {v[k]!r}")
            r = v["radius_m"]
            if isinstance(r, bool) or not isinstance(r, (int, float)) or not 0 < r < 1:
                raise ExternalModelError(f"{where}.radius_m: expected a radius in (0, 1) m, got {r!r}")
            cyl[name] = ("points", v["from"], v["to"], float(r))
        else:
            raise ExternalModelError(f"{where}: expected {{geom: NAME}} or {{from: KP, to: KP, radius_m: R}}, got {v!r}")
    return ExternalModel(src, str(mjcf), root, kps, parts, tuple(raw["skin"]), cyl, tuple(raw["feet"]))


def external_mjspec(ext: ExternalModel) -> mujoco.MjSpec:
    """The model as a spec ready to attach: only the root's subtree, static apart from its
    pose, with a site per keypoint and per cylinder end (``cyl_NAME_0``/``_1``)."""
    spec = mujoco.MjSpec.from_file(ext.mjcf)
    compiled = spec.compile()  # geom frames as compiled (fromto, euler, unnormalised quats resolved)
    for coll in (spec.actuators, spec.sensors, spec.keys, spec.tendons, spec.cameras, spec.lights,
                 spec.worldbody.geoms, spec.worldbody.sites, spec.pairs, spec.excludes):
        for el in list(coll):
            spec.delete(el)
    for b in list(spec.worldbody.bodies):
        if b.name != ext.root:
            spec.delete(b)
    for t in list(spec.textures):
        if t.type == mujoco.mjtTexture.mjTEXTURE_SKYBOX:
            spec.delete(t)
    for k, g in enumerate(spec.geoms):
        g.contype = g.conaffinity = 0
        if not g.name:
            g.name = f"geom{k}"
    for b in spec.bodies:
        b.gravcomp = 1
    for name, (body, pos) in ext.keypoints.items():
        s = spec.body(body).add_site()
        s.name, s.pos = name, list(pos)
    for name, c in ext.cylinders.items():
        if c[0] == "geom":
            g = compiled.geom(c[1])
            axis = np.zeros(9)
            mujoco.mju_quat2Mat(axis, g.quat)
            half = g.size[1] * axis.reshape(3, 3)[:, 2]
            ends = (g.pos - half, g.pos + half)
            body = compiled.body(g.bodyid[0]).name
        else:
            ends, body = None, None
        for k in (0, 1):
            if ends is not None:
                s = spec.body(body).add_site()
                s.pos = list(ends[k])
            else:
                kb, kpos = ext.keypoints[c[1 + k]]
                s = spec.body(kb).add_site()
                s.pos = list(kpos)
            s.name = f"cyl_{name}_{k}"
    return spec


def cylinder_radii(ext: ExternalModel) -> np.ndarray:
    """(11,) radii in :data:`CYLINDERS` order."""
    model = mujoco.MjModel.from_xml_path(ext.mjcf)
    return np.array([model.geom(c[1]).size[0] if c[0] == "geom" else c[3] for c in
                     (ext.cylinders[n] for n in CYLINDERS)])


class Retargeter:
    """Solves the external model's hinge angles for our model's pose (module docstring).

    It holds two private models: the external one alone (root fixed, for the solve) and the
    source person of our own humanoid (for the target directions)."""

    def __init__(self, ext: ExternalModel, source_spec: mujoco.MjSpec, motion, *, yaw0_rad: float):
        from models.humanoid.spec import JOINT_NAMES

        self.ext, self.motion, self.yaw0 = ext, motion, yaw0_rad
        self.m = external_mjspec(ext).compile()
        self.d = mujoco.MjData(self.m)
        self.src_m = source_spec.compile()
        self.src_d = mujoco.MjData(self.src_m)
        self.src_q = self.src_m.jnt_qposadr[[self.src_m.joint(n).id for n in JOINT_NAMES]]
        self.src_root = self.src_m.jnt_qposadr[self.src_m.joint("root").id]
        m = self.m
        self.root_q = m.jnt_qposadr[m.body_jntadr[m.body(ext.root).id]]
        self.hinges = np.array([j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE])
        self.hinge_names = tuple(m.joint(j).name for j in self.hinges)
        self.hq, self.hd = m.jnt_qposadr[self.hinges], m.jnt_dofadr[self.hinges]
        lo = np.where(m.jnt_limited[self.hinges], m.jnt_range[self.hinges, 0], -np.pi)
        hi = np.where(m.jnt_limited[self.hinges], m.jnt_range[self.hinges, 1], np.pi)
        self.bounds = (lo, hi)
        self.rest = np.clip(m.qpos0[self.hq], lo, hi)
        names = {n for pair in RETARGET_PAIRS for n in pair}
        self.site = {n: m.site(n).id for n in names}
        self.src_site = {n: self.src_m.site(n).id for n in names}
        # the rest frame: hip line and vertical, turned onto our pelvis frame at the given yaw
        mujoco.mj_kinematics(m, self.d)
        hip = self.d.site_xpos[m.site("hip_left").id] - self.d.site_xpos[m.site("hip_right").id]
        y = np.array([hip[0], hip[1], 0.0]) / np.hypot(hip[0], hip[1])
        self.rest_frame = np.column_stack([np.cross(y, [0, 0, 1]), y, [0, 0, 1]])
        R0 = np.zeros(9)
        mujoco.mju_quat2Mat(R0, m.qpos0[self.root_q + 3:self.root_q + 7])
        self.root_rest = R0.reshape(3, 3)
        self.q = self.rest.copy()
        self.jacp = np.zeros((3, m.nv))

    def root_quat(self, yaw: float) -> np.ndarray:
        c, s = math.cos(yaw), math.sin(yaw)
        Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, (Rz @ self.rest_frame.T @ self.root_rest).ravel())
        return q

    def _targets(self, t: float, yaw: float) -> np.ndarray:
        d, m = self.src_d, self.src_m
        d.qpos[self.src_q] = self.motion.angles_rad(t)
        d.qpos[self.src_root + 3:self.src_root + 7] = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
        mujoco.mj_kinematics(m, d)
        out = []
        for a, b in RETARGET_PAIRS:
            v = d.site_xpos[self.src_site[b]] - d.site_xpos[self.src_site[a]]
            out.append(v / np.linalg.norm(v))
        return np.concatenate(out)

    def solve(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        """(hinge angles, root quaternion, yaw) at time ``t``; warm-starts from the last call."""
        yaw = self.yaw0 + self.motion.yaw_rad(t)
        target = self._targets(t, yaw)
        m, d = self.m, self.d
        d.qpos[self.root_q + 3:self.root_q + 7] = self.root_quat(yaw)
        nr = 3 * len(RETARGET_PAIRS)

        def residual(q):
            d.qpos[self.hq] = q
            mujoco.mj_kinematics(m, d)
            dirs = []
            for a, b in RETARGET_PAIRS:
                v = d.site_xpos[self.site[b]] - d.site_xpos[self.site[a]]
                dirs.append(v / np.linalg.norm(v))
            return np.concatenate([np.concatenate(dirs) - target, REST_WEIGHT * (q - self.rest)])

        def jacobian(q):
            d.qpos[self.hq] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            J = np.zeros((nr + len(q), len(q)))
            for k, (a, b) in enumerate(RETARGET_PAIRS):
                pa, pb = d.site_xpos[self.site[a]], d.site_xpos[self.site[b]]
                v = pb - pa
                # derivative of v / |v|: (I - u u^T) / |v| dv
                L = np.linalg.norm(v)
                u = v / L
                dv = np.zeros((3, len(q)))
                for sgn, n, p in ((1, b, pb), (-1, a, pa)):
                    mujoco.mj_jac(m, d, self.jacp, None, p, m.site_bodyid[self.site[n]])
                    dv += sgn * self.jacp[:, self.hd]
                J[3 * k:3 * k + 3] = (np.eye(3) - np.outer(u, u)) @ dv / L
            J[nr:] = REST_WEIGHT * np.eye(len(q))
            return J

        x0 = np.clip(self.q, *self.bounds)
        sol = least_squares(residual, x0, jac=jacobian, bounds=self.bounds, method="trf", xtol=1e-6, ftol=1e-6,
                            max_nfev=50)
        self.q = sol.x
        return sol.x.copy(), self.root_quat(yaw), yaw


@dataclass(kw_only=True)
class ExternalHumanoidState:
    """Where an external humanoid lives in a compiled scene, and its retargeted playback
    (module docstring). Offers the attributes of :class:`sim.humanoid.playback.HumanoidState` that the
    ground truth reads."""

    ext: ExternalModel
    retargeter: Retargeter
    joint_names: tuple
    qpos_adr: np.ndarray  # hinge joints in the scene, retargeter.hinge_names order
    dof_adr: np.ndarray
    root_qpos_adr: int
    root_dof_adr: int
    origin_m: np.ndarray
    pelvis_site: int
    foot_geoms: np.ndarray
    cylinder_sites: np.ndarray
    cylinder_radius_m: np.ndarray
    skin_part_ids: tuple
    appear_s: float
    prefix: str
    config: dict = field(default_factory=dict)
    person: int = 0  # not one of models/humanoid/'s persons
    floor_z_m: float = 0.0

    @property
    def motion(self):
        return self.retargeter.motion

    def pose(self, model, data):
        q, quat, _ = self.retargeter.solve(data.time)
        a = self.root_qpos_adr
        data.qpos[self.qpos_adr] = q
        data.qpos[a:a + 3] = self.origin_m
        data.qpos[a + 3:a + 7] = quat
        mujoco.mj_kinematics(model, data)
        shift = self.origin_m[:2] - data.site_xpos[self.pelvis_site][:2]
        low = min(geom_bottom_z(model, data, int(g)) for g in self.foot_geoms)
        data.qpos[a:a + 2] += shift
        data.qpos[a + 2] += self.floor_z_m - low
        if data.time < self.appear_s - 1e-9:
            data.qpos[a + 2] -= HIDDEN_DEPTH_M
        data.qvel[self.dof_adr] = 0.0
        data.qvel[self.root_dof_adr:self.root_dof_adr + 6] = 0.0
