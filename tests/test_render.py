"""MuJoCo's rendered pixels against closed-form geometry: a sphere's silhouette and depth,
and the floor plane's depth, for an ideal camera and a distorted one (through the remap)."""

import mujoco
import numpy as np
import pytest

from sim import scenario, scene
from sim.render import MujocoRenderer

SPHERE_XML = """<mujoco><worldbody><body name="ball"><freejoint/>
<geom name="ball" type="sphere" size="{r}" rgba="0.9 0.2 0.2 1"/>
<site name="center"/></body></worldbody></mujoco>"""
R_M = 0.05


def sphere_scene(tmp_path, preset, offset_m, size=(320, 240), focal=300.0, distortion=None):
    (tmp_path / "ball.xml").write_text(SPHERE_XML.format(r=R_M))
    eye = np.array([-1.0, 0.0, 1.0])
    target = np.array([0.0, 0.0, 1.0])
    doc = {
        "schema_version": 1, "name": "sphere", "duration_s": 0.1,
        "rig": {"preset": preset, "size_px": list(size), "focal_px": focal, "toe_in_deg": 0.0,
                "position_m": eye.tolist(), "look_at_m": target.tolist(),
                **({} if distortion is None else {"distortion": list(distortion)})},
        "scene": {"table": {"enabled": False}, "background": {"distance_m": 3.0}},
        "objects": [{"type": "mjcf", "name": "ball", "file": "ball.xml",
                     "position_m": (target + np.asarray(offset_m)).tolist()}],
    }
    scn = scenario.resolve(doc, "sphere-test", tmp_path)
    sc = scene.build_scene(scn)
    data = mujoco.MjData(sc.model)
    mujoco.mj_forward(sc.model, data)
    return sc, data


def pixel_rays(cam):
    """(H, W, 3) camera-frame ray directions with z = 1 through every (distorted) pixel centre."""
    w, h = cam.size_px
    uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    xy = cam.undistort_normalized(cam.pixels_to_normalized(np.stack([uu.ravel(), vv.ravel()], 1)))
    return np.column_stack([xy, np.ones(len(xy))]).reshape(h, w, 3)


def analytic_sphere(cam, center_world, r):
    """Closed-form mask and depth (along the optical axis) of a sphere, per pixel centre."""
    d = pixel_rays(cam)
    c = cam.to_cam(np.asarray(center_world)[None])[0]
    a = (d * d).sum(-1)
    b = d @ c
    disc = b * b - a * (c @ c - r * r)
    mask = disc >= 0
    t = np.where(mask, (b - np.sqrt(np.maximum(disc, 0))) / a, 0)
    return mask, t  # d has z = 1, so the ray parameter is the depth


def centroid(mask):
    v, u = np.nonzero(mask)
    return np.array([u.mean(), v.mean()])


@pytest.mark.parametrize("preset", ["grasp-lab", "robot-head"])
def test_sphere_silhouette_centroid_and_depth(tmp_path, preset):
    # +-0.07 m across puts the sphere within 2 degrees of one camera's axis for both presets
    offsets = [[0, 0.07, 0], [0, -0.07, 0.01], [0.1, 0.25, 0.15], [0, -0.3, -0.2]]
    with_offsets = []
    for off in offsets:
        sc, data = sphere_scene(tmp_path, preset, off)
        part = sc.part_names.index("ball")
        center = data.xpos[sc.object_body_ids[0]]
        with MujocoRenderer(sc) as r:
            views = [r.render(data, i) for i in range(2)]
        for cam, v in zip(sc.cameras, views):
            mask = v.parts == part
            ref_mask, ref_depth = analytic_sphere(cam, center, R_M)
            assert mask.sum() > 300
            iou = (mask & ref_mask).sum() / (mask | ref_mask).sum()
            # facets of the tessellated sphere and (distorted camera) nearest-neighbour remap
            # move the outline by well under a pixel; a 60 px wide disc keeps IoU above 0.95
            assert iou > (0.97 if preset == "grasp-lab" else 0.95), iou
            c_render = centroid(mask)
            assert np.linalg.norm(c_render - centroid(ref_mask)) < 0.5
            uv, z = cam.project(center[None])
            # perspective moves the silhouette centre off the centre's projection by about
            # f tan(theta) (r/d)^2: < 0.1 px for the near-axis placements checked here
            angle = np.degrees(np.arctan(np.linalg.norm(cam.to_cam(center[None])[0, :2]) / z[0]))
            if angle < 3:
                assert np.linalg.norm(c_render - uv[0]) < 0.5
                with_offsets.append(angle)
            # depth inside 70 % of the radius, where facets are nearly parallel to the image
            c_cam = cam.to_cam(center[None])[0]
            d = pixel_rays(cam)
            cosang = (d @ c_cam) / (np.linalg.norm(d, axis=-1) * np.linalg.norm(c_cam))
            core = mask & ref_mask & (np.arccos(np.clip(cosang, -1, 1)) < 0.7 * np.arcsin(R_M / np.linalg.norm(c_cam)))
            assert core.sum() > 100
            err = np.abs(v.depth_m[core] - ref_depth[core])
            # tessellation: with the scene's 64 x 32 facets a sphere's facets sit inside the
            # surface by <= r (1 - cos(pi/32)) = 0.24 mm; the goal is 1 mm at 1 m
            assert err.max() < 1e-3, err.max()
            # no depth is invented between surfaces: every sphere pixel lies on the sphere's
            # depth range, every other pixel behind it (the wall is 3 m away)
            zc = c_cam[2]
            assert np.all(np.abs(v.depth_m[mask] - zc) <= R_M + 1e-3)
            assert np.all(v.depth_m[~mask & (v.depth_m > 0)] > zc + R_M)
    assert with_offsets, "no near-axis placement was checked against the projection"


def test_plane_depth_is_exact(tmp_path):
    sc, data = sphere_scene(tmp_path, "grasp-lab", [0, 0, 0])
    floor = sc.part_names.index("floor")
    with MujocoRenderer(sc) as r:
        v = r.render(data, 0)
    cam = sc.cameras[0]
    d = pixel_rays(cam)
    dirs = d @ cam.world_from_cam[:3, :3].T
    o = cam.center_m
    t = -o[2] / dirs[..., 2]  # ray parameter at z = 0 equals the depth since d_z = 1
    m = (v.parts == floor) & (t > 0) & (t < 3.0)
    assert m.sum() > 1000
    # a plane renders exactly: what is left is float32 depth precision (< 0.1 mm)
    assert np.abs(v.depth_m[m] - t[m]).max() < 1e-3


def test_quality_presets_render_the_same_geometry(tmp_path):
    sc, data = sphere_scene(tmp_path, "grasp-lab", [0, 0.05, 0])
    with MujocoRenderer(sc, "fast") as r:
        fast = r.render(data, 0)
    with MujocoRenderer(sc, "high") as r:
        high = r.render(data, 0)
    # depth and parts come from the same non-multisampled pass in both presets
    assert np.array_equal(fast.parts, high.parts)
    assert np.array_equal(fast.depth_m, high.depth_m)
    # anti-aliasing blends colours at edges: some pixels differ, most agree
    diff = np.abs(fast.rgb.astype(int) - high.rgb.astype(int)).max(-1)
    assert 0 < (diff > 0).mean() < 0.9
    with pytest.raises(ValueError, match="quality"):
        MujocoRenderer(sc, "ultra")


def test_fast_rgb_is_the_box_filtered_double_size_render(tmp_path):
    """The anti-aliasing is 2x2 supersampling: the fast image equals a draft render of the same
    ideal camera at twice the size and focal length, averaged over 2x2 blocks (here with NumPy).
    Tolerance: 1 grey level for OpenCV's rounding of the mean; 0.5 % of the pixels may differ
    more (the rim, where two GL contexts may rasterise an edge sample differently)."""
    sc, data = sphere_scene(tmp_path, "grasp-lab", [0, 0.02, 0.01], distortion=[0] * 5)
    with MujocoRenderer(sc, "fast") as r:
        fast = r.render(data, 0)
    with MujocoRenderer(sc, "draft") as r:
        draft = r.render(data, 0)
    big_sc, big_data = sphere_scene(tmp_path, "grasp-lab", [0, 0.02, 0.01], size=(640, 480), focal=600.0,
                                    distortion=[0] * 5)
    with MujocoRenderer(big_sc, "draft") as r:
        big = r.render(big_data, 0)
    ref = big.rgb.astype(float).reshape(240, 2, 320, 2, 3).mean((1, 3))
    diff = np.abs(fast.rgb.astype(float) - ref).max(-1)
    assert (diff <= 1.0).mean() > 0.995, (diff > 1).mean()
    # the anti-aliasing changes the sphere's rim (pixels whose 4-neighbours have another part
    # id), not the shading inside it
    p = draft.parts
    rim = np.zeros_like(p, bool)
    rim[1:-1, 1:-1] = ((p[1:-1, 1:-1] != p[:-2, 1:-1]) | (p[1:-1, 1:-1] != p[2:, 1:-1])
                       | (p[1:-1, 1:-1] != p[1:-1, :-2]) | (p[1:-1, 1:-1] != p[1:-1, 2:]))
    change = np.abs(fast.rgb.astype(int) - draft.rgb.astype(int)).max(-1)
    assert rim.sum() > 100
    assert (change[rim] > 10).mean() > 0.3, (change[rim] > 10).mean()
    assert (change[~rim] > 10).mean() < 0.01, (change[~rim] > 10).mean()
    # ids and depth stay those of the exact pass
    assert np.array_equal(fast.parts, draft.parts) and np.array_equal(fast.depth_m, draft.depth_m)
