"""Kinematic playback of a person in a compiled scene: where the humanoid lives in the model
and how it is posed at every physics step (:class:`HumanoidState`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from models.humanoid import spec as humanoid_spec


#: How far under the floor a person waits before ``subject.appear_s`` (out of every view).
HIDDEN_DEPTH_M = 50.0


def geom_bottom_z(model, data, g: int) -> float:
    """Lowest z of geom ``g`` in the world (sphere, capsule, cylinder, ellipsoid or box)."""
    R = data.geom_xmat[g].reshape(3, 3)
    s, z, t = model.geom_size[g], data.geom_xpos[g][2], model.geom_type[g]
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(z - s[0])
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return float(z - abs(R[2, 2]) * s[1] - s[0])
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return float(z - abs(R[2, 2]) * s[1] - s[0] * math.sqrt(max(0.0, 1 - R[2, 2] ** 2)))
    if t == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return float(z - np.linalg.norm(R[2] * s))
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return float(z - np.abs(R[2]) @ s)
    raise ValueError(f"geom {model.geom(g).name!r}: no lowest point for geom type {t}")


@dataclass(frozen=True, kw_only=True)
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


