"""Every shipped scenario is built and stepped, not only validated: its MuJoCo scene compiles
and two camera frames of physics (or kinematic playback) run without a warning, with the
ground truth of the last frame finite; a panning head turns its cameras by the rate times the
time, up to its limit. For a set file: the first and the last sequence of each of its cases."""

import importlib.util

import numpy as np
import pytest
import yaml
from conftest import REPO

from models.camera import camera_to_mujoco, render_camera_for
from sim import groundtruth, scenario
from sim.scene import build_scene
from sim.simulate import Simulation
from sim.studyset import expand


def _shipped():
    for f in sorted((REPO / "scenarios").rglob("*.yaml")):
        name = str(f.relative_to(REPO / "scenarios"))
        if yaml.safe_load(f.read_text()).get("kind") == "set":
            _, jobs = expand(f, trials=1)
            by_case = {}
            for job in jobs:
                by_case.setdefault(job["case"], []).append(job)
            for case, js in by_case.items():
                for job in {j["name"]: j for j in (js[0], js[-1])}.values():
                    yield pytest.param(job["base"], job["overrides"], id=f"{name}:{job['name']}")
        else:
            yield pytest.param(str(f), [], id=name)


@pytest.mark.parametrize("path, overrides", list(_shipped()))
def test_shipped_scenario_builds_and_steps(path, overrides):
    scn = scenario.load(path, overrides=overrides)
    if scn["subject"]["model"] and importlib.util.find_spec("dm_control") is None:
        pytest.skip("the external humanoid's MJCF comes with dm-control (pip install dm-control)")
    scene = build_scene(scn)
    assert scene.model.ngeom > 0 and len(scene.part_names) == len(set(scene.part_names))
    assert (scene.geom_part > 0).all()  # every geom belongs to a named part
    sim = Simulation(scene)
    last = None
    for i in sim.frames(2, scn.steps_per_frame):
        last = i
    assert last == 1 and np.isfinite(sim.data.qpos).all()
    gt = groundtruth.geometric_truth(scene, sim.data, 1)
    assert np.isfinite(gt["keypoints_world_m"]).all()
    r = scn["rig"]
    if r["pan_rate_deg_s"]:  # a panning head: after its still start the cameras turn, and MuJoCo's with them
        t = r["pan_start_s"] + 1.0
        later = scene.cameras_at(t)
        R = later[0].world_from_cam[:3, :3] @ scene.cameras[0].world_from_cam[:3, :3].T  # the head's turn
        assert np.allclose(R[2], [0, 0, 1], atol=1e-12)  # about the vertical
        turned = np.degrees(np.arctan2(R[1, 0], R[0, 0]))
        expected = min(abs(r["pan_rate_deg_s"]), r["pan_max_deg"])
        assert turned == pytest.approx(np.copysign(expected, r["pan_rate_deg_s"]), abs=1e-9)
        scene.place_cameras(t)
        mj = camera_to_mujoco(render_camera_for(later[0]))
        assert np.allclose(scene.model.cam_pos[scene.camera_ids[0]], mj["pos"], atol=1e-12)
