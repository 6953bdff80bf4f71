"""The pyrender backend against the MuJoCo backend and closed-form geometry: part masks,
depth, the half-pixel convention, and closing both renderers in one process."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import cv2  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from sim import scenario, scene  # noqa: E402
from sim.render import pyrender_backend  # noqa: E402
from sim.render import MujocoRenderer, make_renderer  # noqa: E402
from sim.render.pyrender_backend import PyrenderRenderer  # noqa: E402

BALL_R_M = 0.025
BALL_XML = f"""<mujoco><worldbody><body name="ball">
<geom name="ball" type="sphere" size="{BALL_R_M}" rgba="0.9 0.9 0.9 1"/>
</body></worldbody></mujoco>"""
BALL_M = [0.0, 0.07, 0.86]  # near the left camera's optical axis


def make_doc(preset):
    """A small close-up scene: a tilted cylinder (about 8700 px in the right image) and a
    sphere near the left camera's axis, on the table in front of the textured wall."""
    return {
        "schema_version": 1, "name": "pyrender-check", "duration_s": 0.1,
        "rig": {"preset": preset, "size_px": [320, 240], "focal_px": 600.0,
                "position_m": [-0.45, 0.0, 1.1], "look_at_m": [0.0, 0.0, 0.8]},
        "scene": {"background": {"type": "texture"}},
        "objects": [
            {"type": "cylinder", "position_m": [0.02, -0.06, 0.76], "euler_deg": [25, 15, 0]},
            {"type": "mjcf", "name": "ball", "file": "ball.xml", "position_m": BALL_M},
        ],
    }


def build(tmp_path, preset):
    (tmp_path / "ball.xml").write_text(BALL_XML)
    sc = scene.build_scene(scenario.resolve(make_doc(preset), source="test", base_dir=tmp_path))
    data = mujoco.MjData(sc.model)
    mujoco.mj_forward(sc.model, data)
    return sc, data


@pytest.fixture(scope="module", params=["grasp-lab", "robot-head"])
def rendered(request, tmp_path_factory):
    """Both cameras rendered by MuJoCo (closed first) and then by pyrender."""
    sc, data = build(tmp_path_factory.mktemp(request.param), request.param)
    with MujocoRenderer(sc) as r:
        mj = [r.render(data, i) for i in range(2)]
    with PyrenderRenderer(sc) as r:
        pr = [r.render(data, i) for i in range(2)]
    return request.param, sc, data, mj, pr


def interior(parts, margin_px=2):
    """Pixels whose (2 margin_px + 1)^2 neighbourhood holds a single part id."""
    k = np.ones((2 * margin_px + 1, 2 * margin_px + 1), np.uint8)
    return cv2.dilate(parts, k) == cv2.erode(parts, k)


def centroid(mask):
    v, u = np.nonzero(mask)
    return np.array([u.mean(), v.mean()])


def sphere_outline_centre(cam, center_world, r):
    """Centre (px) of the ellipse a sphere projects to in a pinhole camera: the centre of
    the conic K^-T (c c^T - (|c|^2 - r^2) I) K^-1 (c: sphere centre in the camera frame)."""
    c = cam.to_cam(np.asarray(center_world)[None])[0]
    Q = np.outer(c, c) - (c @ c - r * r) * np.eye(3)
    Ki = np.linalg.inv(cam.K)
    A = Ki.T @ Q @ Ki
    return np.linalg.solve(A[:2, :2], -A[:2, 2])


def test_views_have_the_interface_of_mujoco(rendered):
    _, sc, _, mj, pr = rendered
    for cam, a, b in zip(sc.cameras, mj, pr):
        w, h = cam.size_px
        assert b.rgb.shape == (h, w, 3) and b.rgb.dtype == np.uint8
        assert b.depth_m.shape == (h, w) and b.depth_m.dtype == np.float32
        assert b.parts.shape == (h, w) and b.parts.dtype == np.uint8
        assert set(np.unique(b.parts)) <= set(range(len(sc.part_names)))
        assert np.all((b.depth_m > 0) == (b.parts > 0))
        # the colour image is an image of the scene, not black
        assert b.rgb[b.parts > 0].mean() > 40


def test_part_masks_match_mujoco(rendered):
    preset, sc, _, mj, pr = rendered
    cyl = sc.part_names.index("cylinder0")
    a, b = mj[1].parts == cyl, pr[1].parts == cyl
    n = int(a.sum())
    iou = (a & b).sum() / (a | b).sum()
    print(f"{preset}: cylinder {n} px (MuJoCo) / {int(b.sum())} px (pyrender), IoU {iou:.4f}")
    assert n >= 5000
    assert iou >= 0.98
    # every large part in both images
    for i, (va, vb) in enumerate(zip(mj, pr)):
        for p in range(1, len(sc.part_names)):
            ma, mb = va.parts == p, vb.parts == p
            if ma.sum() >= 5000:
                iou = (ma & mb).sum() / (ma | mb).sum()
                assert iou >= 0.98, (i, sc.part_names[p], iou)


def test_depth_matches_mujoco_away_from_edges(rendered):
    preset, _, _, mj, pr = rendered
    for i, (a, b) in enumerate(zip(mj, pr)):
        ok = (a.parts == b.parts) & (a.parts > 0) & interior(a.parts) & interior(b.parts)
        assert ok.sum() > 0.5 * a.parts.size
        diff = np.abs(a.depth_m[ok].astype(np.float64) - b.depth_m[ok])
        print(f"{preset} camera {i}: median |depth diff| {np.median(diff) * 1e3:.4f} mm, "
              f"99th percentile {np.percentile(diff, 99) * 1e3:.4f} mm over {ok.sum()} px")
        assert np.median(diff) < 1e-3


def test_sphere_centroid_is_at_its_projected_centre(rendered):
    """The half-pixel convention: OpenCV pixel centres are integers, OpenGL samples pixel
    centres at i + 0.5 (see sim/render/pyrender_backend.py)."""
    preset, sc, data, mj, pr = rendered
    ball = sc.part_names.index("ball")
    center = data.xpos[sc.object_body_ids[1]]
    cam = sc.cameras[0]
    c_pr, c_mj = centroid(pr[0].parts == ball), centroid(mj[0].parts == ball)
    proj = cam.project(center[None])[0][0]
    print(f"{preset}: sphere centroid - Camera.project: pyrender {c_pr - proj}, MuJoCo {c_mj - proj}")
    assert (pr[0].parts == ball).sum() > 1500
    # the two backends draw the same silhouette
    assert np.all(np.abs(c_pr - c_mj) < 0.1)
    assert np.all(np.abs(c_pr - proj) < 0.5)
    if not cam.has_distortion:
        # pinhole: the outline is an ellipse with a known centre; a half-pixel slip would
        # show here as 0.5 px
        assert np.all(np.abs(c_pr - sphere_outline_centre(cam, center, BALL_R_M)) < 0.1)


def test_without_the_half_pixel_offset_the_image_shifts(tmp_path, monkeypatch):
    """Guards the test above: pyrender given OpenCV's principal point unchanged renders the
    sphere half a pixel up and to the left."""
    sc, data = build(tmp_path, "grasp-lab")
    ball = sc.part_names.index("ball")
    center = data.xpos[sc.object_body_ids[1]]
    expected = sphere_outline_centre(sc.cameras[0], center, BALL_R_M)
    monkeypatch.setattr(pyrender_backend, "HALF_PIXEL", 0.0)
    with PyrenderRenderer(sc) as r:
        shift = centroid(r.render(data, 0).parts == ball) - expected
    assert np.all(np.abs(shift + 0.5) < 0.1), shift


def test_close_in_any_order_and_high_quality(tmp_path):
    sc, data = build(tmp_path, "grasp-lab")
    with pytest.raises(ValueError):
        PyrenderRenderer(sc, quality="best")
    mj = MujocoRenderer(sc)
    pr = make_renderer(sc, backend="pyrender", quality="high")
    assert isinstance(pr, PyrenderRenderer)
    a, b = mj.render(data, 1), pr.render(data, 1)
    # shadows and anti-aliasing change colours only: the same ids away from part edges
    assert ((a.parts == b.parts) | ~interior(a.parts)).all()
    # closing pyrender must not break the MuJoCo context that shares its EGL display
    pr.close()
    pr.close()
    with pytest.raises(RuntimeError):
        pr.render(data, 0)
    assert np.array_equal(mj.render(data, 1).parts, a.parts)
    mj.close()
    # and neither a MuJoCo context created afterwards
    with MujocoRenderer(sc) as m2:
        assert np.array_equal(m2.render(data, 1).parts, a.parts)
