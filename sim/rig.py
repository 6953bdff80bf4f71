"""The scenario's stereo rig and how it moves: the cameras at t = 0 (``calib.yaml``) and a robot
head that pans after a still start (``rig.pan_*``), with the MuJoCo cameras that render them.

A pan turns the whole rig about the vertical through the midpoint of its two optical
centres; the angle grows at ``pan_rate_deg_s`` from ``pan_start_s`` up to ``pan_max_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.camera import StereoRig, camera_to_mujoco, look_at, make_stereo_rig, render_camera_for

from .scenario import Scenario, ScenarioError


def rig_from_scenario(scn: Scenario) -> StereoRig:
    """The scenario's stereo rig at t = 0; raises ScenarioError for a rig that cannot be rendered."""
    r = scn["rig"]
    try:
        world_from_rig = look_at(r["position_m"], r["look_at_m"])
        rig = make_stereo_rig(world_from_rig, r["size_px"], r["focal_px"], baseline_m=r["baseline_m"], distortion=r["distortion"],
                              principal_offset_px=r["principal_offset_px"], toe_in_deg=r["toe_in_deg"])
    except ValueError as e:
        raise ScenarioError(scn.source, "rig", str(e)) from None
    for cam in rig.cameras:
        try:
            render_camera_for(cam)
        except ValueError as e:
            raise ScenarioError(scn.source, "rig.distortion", f"{e} (with size_px, focal_px and principal_offset_px "
                                f"as given)") from None
    return rig


@dataclass(frozen=True)
class RigMotion:
    """The rig over time: ``rig`` at t = 0 turned by :meth:`pan_rad` (module docstring)."""

    rig: StereoRig
    pan_rate_deg_s: float = 0.0
    pan_start_s: float = 0.0
    pan_max_deg: float = 0.0

    @classmethod
    def from_scenario(cls, scn: Scenario, rig: StereoRig) -> "RigMotion":
        r = scn["rig"]
        return cls(rig, r["pan_rate_deg_s"], r["pan_start_s"], r["pan_max_deg"])

    def pan_rad(self, t: float) -> float:
        """Pan angle at time ``t``, rad (positive: to the left, about +z)."""
        if not self.pan_rate_deg_s:
            return 0.0
        a = max(0.0, t - self.pan_start_s) * abs(self.pan_rate_deg_s)
        return math.copysign(math.radians(min(a, self.pan_max_deg)), self.pan_rate_deg_s)

    def world_from_panned(self, angle_rad: float) -> np.ndarray:
        """(4, 4) world rotation by ``angle_rad`` about the vertical through the rig's centre."""
        c = (self.rig.left.center_m + self.rig.right.center_m) / 2
        ca, sa = math.cos(angle_rad), math.sin(angle_rad)
        T = np.eye(4)
        T[:3, :3] = [[ca, -sa, 0], [sa, ca, 0], [0, 0, 1]]
        T[:3, 3] = c - T[:3, :3] @ c
        return T

    def cameras_at(self, t: float) -> tuple:
        """The cameras at time ``t``."""
        a = self.pan_rad(t)
        if a == 0.0:
            return self.rig.cameras
        return tuple(c.with_pose(self.world_from_panned(a) @ c.world_from_cam) for c in self.rig.cameras)

    def mujoco_poses_at(self, t: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """(pos, quat) of each camera's MuJoCo render camera at time ``t``."""
        a = self.pan_rad(t)
        out = []
        for cam in self.rig.cameras:
            mj = camera_to_mujoco(render_camera_for(cam).with_pose(self.world_from_panned(a) @ cam.world_from_cam))
            out.append((mj["pos"], mj["quat"]))
        return out


def add_cameras(assembly, rig: StereoRig):
    """Add the rig's cameras to the scene being assembled as fixed MuJoCo cameras; MuJoCo renders
    their distortion-free render cameras (the lens is applied by resampling, :mod:`sim.render`)."""
    for cam in rig.cameras:
        mj = camera_to_mujoco(render_camera_for(cam))
        c = assembly.world.add_camera()
        c.name, c.pos, c.quat = cam.name, list(mj["pos"]), list(mj["quat"])
        c.resolution, c.sensor_size = mj["resolution"], mj["sensor_size"]
        c.focal_pixel, c.principal_pixel = mj["focal_pixel"], mj["principal_pixel"]
