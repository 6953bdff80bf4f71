"""The COCO visibility flag (sim/visibility.py) against an independent test: MuJoCo's own ray
cast (mj_ray, the geometry, no image) from the camera's centre through each keypoint."""

import mujoco
import numpy as np
import pytest
from conftest import REPO

from sim import scenario
from sim.dataset import Sequence
from sim.scene import build_scene
from sim.simulate import generate
from sim.visibility import OCCLUDED, OUTSIDE, SELF_DEPTH_TOL_M, VISIBLE

TOL_M = 0.005  # sim/groundtruth.py VISIBILITY_TOL_M

CASES = {  # an open hand, a grasp (the object and the fingers occlude), a person turning, two people
    # the hands as the model draws them: the ray cast meets the physics geometry, which the
    # realistic hand only approximates (the flag itself reads whatever is rendered)
    "open_hand": ("scenarios/grasp/hand_still.yaml", ["duration_s=0.3", "subject.hand_appearance=model"]),
    "grasp": ("scenarios/grasp/cylinder_cylindrical.yaml", ["duration_s=3.0", "camera_fps=5",
                                                           "subject.hand_appearance=model"]),
    "turn": ("scenarios/body/wave.yaml", ["duration_s=3.0", "camera_fps=5", "subject.motions=[{type: stance, duration_s: 0.5}, "
             "{type: turn, duration_s: 1.0, yaw_deg: 90}, {type: wave, arm: right, duration_s: 1.5}]"]),
    "two_people": ("scenarios/blobs/two_people.yaml", ["duration_s=3.0", "camera_fps=5"]),
}


def ray_flags(scene, data, cam_pos, kp_world, kp_depth, in_image):
    """Flags by ray casting: the first geom the ray from the camera centre to the keypoint meets
    (rendered geom groups only), and the same rule as sim/visibility.py on its depth (the
    rule's depths along the optical axis become distances along the ray by dist / z)."""
    m = scene.model
    groups = np.array([1, 1, 1, 0, 0, 0], np.uint8)
    out = np.where(in_image, OCCLUDED, OUTSIDE).astype(np.uint8)
    gid = np.zeros(1, np.int32)
    for k in np.flatnonzero(in_image):
        vec = kp_world[k] - cam_pos
        dist = float(np.linalg.norm(vec))
        scale = dist / kp_depth[k]
        t = mujoco.mj_ray(m, data, cam_pos, vec / dist, groups, 1, -1, gid)
        if t < 0 or t >= dist - TOL_M * scale:
            out[k] = VISIBLE
            continue
        part = scene.geom_part[gid[0]]
        if scene.keypoint_allowed[k, part] and t >= dist - (scene.keypoint_radius_m[k] + SELF_DEPTH_TOL_M + TOL_M) * scale:
            out[k] = VISIBLE
    return out


@pytest.mark.parametrize("case", sorted(CASES))
def test_visibility_flags_agree_with_a_ray_cast(case, tmp_path):
    path, overrides = CASES[case]
    scn = scenario.load(REPO / path, overrides=overrides)
    seq_dir = generate(scn, tmp_path / case, log=lambda s: None)
    seq = Sequence(seq_dir)
    gt = seq.groundtruth
    scene = build_scene(scn)
    data = mujoco.MjData(scene.model)
    names = [str(n) for n in gt["keypoint_names"]]
    sel = np.array([k for k, n in enumerate(names) if n.startswith(("hand/", "person"))])
    agree = total = occluded = 0
    for i in range(len(seq)):
        data.qpos[:] = gt["qpos"][i]
        mujoco.mj_forward(scene.model, data)
        for c in range(len(seq.camera_names)):
            cam_pos = gt["camera_world_from_cam"][i, c, :3, 3]
            flags = gt["keypoints_visibility"][i, c]
            ref = ray_flags(scene, data, cam_pos, gt["keypoints_world_m"][i], gt["keypoints_depth_m"][i, c],
                            gt["keypoints_in_image"][i, c])
            agree += int((flags[sel] == ref[sel]).sum())
            total += len(sel)
            occluded += int((ref[sel] == OCCLUDED).sum())
    # Pixel rounding (the flag reads the keypoint's rounded pixel; the ray passes through the
    # point itself) and facets (the renderer's tessellation against mj_ray's exact shapes)
    # decide a few keypoints at silhouette edges either way: 97 % must agree.
    assert agree / total >= 0.97, f"{case}: {agree}/{total} flags agree with the ray cast"
    if case != "open_hand":
        assert occluded > 0, f"{case}: no keypoint occluded"  # the case does exercise occlusion
