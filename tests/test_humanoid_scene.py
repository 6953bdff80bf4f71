"""A humanoid in a robot-head scene: playback, grounding and image truth."""

import math

import mujoco
import numpy as np
import pytest
from conftest import REPO

from sim import scenario
from sim.dataset import Sequence
from models.humanoid.spec import JOINT_NAMES
from sim.humanoid.external import geom_bottom_z
from sim.scene import build_scene
from sim.simulate import Simulation, generate

SMALL = ["rig.size_px=[160,120]", "rig.focal_px=135", "rig.distortion=[0,0,0,0,0]", "noise.pixel_sigma=0"]


def _scn(extra=()):
    return scenario.load(REPO / "scenarios/body/wave.yaml", overrides=[*SMALL, "duration_s=3.0", *extra])


def test_playback_follows_the_motion_and_keeps_the_feet_on_the_floor():
    """At every physics step the joints are the motion's angles at that time (exactly: they
    are set, not integrated) and the lower sole is on the floor (1e-9 m: one mj_kinematics)."""
    scn = _scn(["subject.motions=[{type: knee_bend, duration_s: 3.0, depth_deg: 70}]", "subject.appear_s=0"])
    scene = build_scene(scn)
    h = scene.humanoid
    sim = Simulation(scene)
    m, d = scene.model, sim.data
    lowest = []
    for _ in range(3 * 240):
        sim.step()
        assert d.qpos[h.qpos_adr] == pytest.approx(h.motion.angles_rad(d.time), abs=1e-12)
        mujoco.mj_kinematics(m, d)  # poses of the state the step left
        sole = min(geom_bottom_z(m, d, int(g)) for g in h.foot_geoms)
        assert sole == pytest.approx(0.0, abs=1e-9)
        lowest.append(d.qpos[h.root_qpos_adr + 2])
    # the pelvis goes down as the knees bend: by more than 10 cm at 70 degrees
    assert max(lowest) - min(lowest) > 0.10


def test_sequence_truth_and_segmentation(tmp_path):
    scn = _scn()
    out = generate(scn, tmp_path / "seq", log=lambda s: None)
    seq = Sequence(out)
    gt = seq.groundtruth
    assert list(gt["humanoid_joint_names"]) == list(JOINT_NAMES)
    assert gt["cylinders_world_m"].shape[1:] == (11, 2, 3)
    names = list(gt["keypoint_names"])
    parts = list(gt["part_names"])
    face, head = names.index("person/face_center"), parts.index("person/head")
    # frame 0 is the background alone (subject.appear_s = 0.02 s); the person is there from frame 1
    person = [k for k, n in enumerate(parts) if n.startswith("person/")]
    assert gt["part_pixel_count"][0][:, person].sum() == 0 and not gt["keypoints_in_image"][0][:, face].any()
    assert (gt["part_pixel_count"][1][:, person].sum(axis=1) > 500).all()
    seen = 0
    for i in range(1, len(seq), 10):
        for c in range(2):
            if gt["keypoints_unoccluded"][i, c, face]:
                u, v = np.round(gt["keypoints_uv_px"][i, c, face]).astype(int)
                ids = seq.frame(i, "parts").images[seq.camera_names[c]]
                # the face's keypoint lies on the head's pixels (within the 3x3 around it: the
                # point is on the head's outline-free front, less than a pixel from its centre)
                assert head in ids[v - 1:v + 2, u - 1:u + 2], (i, c)
                seen += 1
    assert seen >= 10  # the person faces the camera throughout
    # skin identities: the head and both hands (person 1 wears long sleeves), each centre
    # inside its part's box, hands distinct from each other
    skin = [parts[q] for q in gt["skin_part_ids"]]
    assert skin == ["person/head", "person/hand_left", "person/hand_right"]
    ctr, box = gt["skin_center_px"], gt["part_bbox_px"][:, :, gt["skin_part_ids"]]
    ok = np.isfinite(ctr[..., 0])
    assert ok[1:, :, 0].all() and not ok[0].any()  # the face is in view from frame 1 on
    assert ((ctr[..., 0] >= box[..., 0]) & (ctr[..., 0] <= box[..., 2]) & (ctr[..., 1] >= box[..., 1])
            & (ctr[..., 1] <= box[..., 3]))[ok].all()
    both = ok[:, :, 1] & ok[:, :, 2]
    assert both.any() and (np.linalg.norm(ctr[:, :, 1] - ctr[:, :, 2], axis=-1)[both] > 3).all()
    # joint angles in the truth are the motion's at the frame times
    for i in (0, 45, 89):
        assert gt["humanoid_joints_rad"][i] == pytest.approx(build_scene(scn).humanoid.motion.angles_rad(gt["time_s"][i]), abs=1e-12)
    seq.close()


STUDIES = {"turn_sideways": "subject.motions.1.yaw_deg", "arm_speed": "subject.motions.1.speed",
           "legs_crossing": "subject.yaw_deg", "fold_open": "subject.motions.1.speed",
           "clutter_level": "scene.background.clutter_count", "clothing_colour": "subject.top_rgb",
           "camera_motion": "rig.pan_rate_deg_s"}


@pytest.mark.parametrize("study", sorted(STUDIES))
def test_failure_families_expand_into_valid_sequences(study):
    """Each study's sweep becomes one valid scenario per value, and the swept value reaches
    the resolved scenario (and, for the turn, what the person does: its final yaw)."""
    from sim.studyset import expand

    _, jobs = expand(REPO / f"scenarios/studies/{study}.yaml")
    assert len(jobs) >= 4
    seen = set()
    for j in jobs:
        scn = scenario.load(j["base"], overrides=j["overrides"])
        node = scn.resolved
        for key in STUDIES[study].split("."):
            node = node[int(key)] if key.isdigit() else node[key]
        seen.add(str(node))
        value = j["values"].get(STUDIES[study])
        if value is not None:
            assert node == pytest.approx(value)
        if study == "clothing_colour":  # the person wears it
            model = build_scene(scenario.load(j["base"], overrides=[*j["overrides"], *SMALL])).model
            assert model.mat_rgba[model.material("person/top").id][:3] == pytest.approx(node, abs=1e-6)
        if study == "turn_sideways":
            motion = build_scene(scenario.load(j["base"], overrides=[*j["overrides"], *SMALL])).humanoid.motion
            assert math.degrees(motion.yaw_rad(scn["duration_s"])) == pytest.approx(value)
    assert len(seen) == len(jobs)  # every sequence differs in the swept field


def _outline_points(cam_center, a, b, r, ts):
    """Closed form: where the side outline of the cylinder with axis a-b and radius r lies,
    seen from ``cam_center``, at fractions ``ts`` along the axis: the two tangent points per
    axis point (where the surface normal is perpendicular to the viewing ray)."""
    axis = (b - a) / np.linalg.norm(b - a)
    out = []
    for t in ts:
        p = a + t * (b - a)
        d = cam_center - p
        d_perp = d - axis * (d @ axis)
        D = np.linalg.norm(d_perp)
        e = d_perp / D
        f = np.cross(axis, e)
        for sgn in (1, -1):
            out.append((p, p + r * (r / D * e + sgn * np.sqrt(1 - (r / D) ** 2) * f)))
    return out


def judge_cylinder_outlines(seq, frame, cylinders: dict) -> tuple[int, int]:
    """Each listed cylinder's (name -> part) projected side outline (closed form above,
    through the rig's own lens model) against the renderer's part image, in both cameras:
    one pixel inside the outline shows the part, one pixel outside does not. Only outline
    points where the part is unoccluded are judged (the inner pixel shows the part, or a
    nearer surface hides it: then it is skipped). Returns (judged, total)."""
    from models.humanoid.spec import CYLINDERS

    gt = seq.groundtruth
    parts = list(gt["part_names"])
    judged = total = 0
    for c, cam in enumerate(seq.rig.cameras):
        ids = seq.frame(frame, "parts").images[seq.camera_names[c]]
        depth = seq.frame(frame, "depth").images[seq.camera_names[c]]
        for name, part in cylinders.items():
            k = list(CYLINDERS).index(name)
            a, b = gt["cylinders_world_m"][frame, k]
            q = parts.index(part)
            for p_axis, p_edge in _outline_points(cam.center_m, a, b, gt["cylinder_radius_m"][k], np.linspace(0.2, 0.8, 7)):
                (ua, ea), _ = cam.project(np.array([p_axis, p_edge]))
                total += 1
                n = (ea - ua) / np.linalg.norm(ea - ua)  # outward, in the image
                (ui, vi), (uo, vo) = np.rint(ea - n), np.rint(ea + n)
                if not (0 <= ui < cam.width and 0 <= vi < cam.height and 0 <= uo < cam.width and 0 <= vo < cam.height):
                    continue
                ui, vi, uo, vo = int(ui), int(vi), int(uo), int(vo)
                if ids[vi, ui] != q:
                    _, z_edge = cam.project(p_edge[None])
                    assert depth[vi, ui] < z_edge[0] - 0.005, f"{name}, camera {c}: the part's pixel is missing inside its outline"
                    continue  # hidden by a nearer surface
                judged += 1
                assert ids[vo, uo] != q, f"{name}, camera {c}: the part extends beyond its outline by more than 1 px"
    return judged, total


def test_cylinder_model_outlines_lie_on_the_rendered_silhouettes(tmp_path):
    """All 11 cylinders against their parts' silhouettes (:func:`judge_cylinder_outlines`);
    at least 80 % of the outline points must be judgeable in the stance. 1 px: the
    tolerance the issue sets; the capsules are tessellated finely enough (64 slices) to
    depart from the circle by well under 0.1 px here."""
    from models.humanoid.spec import CYLINDERS

    scn = scenario.load(REPO / "scenarios/body/wave.yaml",
                        overrides=["rig.size_px=[320,240]", "rig.focal_px=270", "noise.pixel_sigma=0", "duration_s=0.1",
                                   "subject.motions=[{type: stance, duration_s: 1.0}]", "subject.appear_s=0"])
    seq = Sequence(generate(scn, tmp_path / "seq", log=lambda s: None))
    judged, total = judge_cylinder_outlines(seq, 0, {n: f"person/{b}" for n, b in CYLINDERS.items()})
    assert judged >= 0.8 * total
    seq.close()


def test_skin_blob_scene_identities_agree_with_the_rendered_colours(tmp_path):
    """scenarios/blobs/face_hands.yaml at 160x120 without noise. The skin identities are the
    parts whose surface is skin (person 2 has short sleeves: head, hands and forearms); every
    skin pixel has one identity by construction (one part id per pixel), so the independent
    check is the renderer's colour: under any shading a surface keeps its green/red ratio,
    and skin (0.45/0.62 = 0.73) and this person's red top (0.2/0.75 = 0.27) are far apart.
    The scene does what it is for: a hand covers part of the face, and the right hand leaves
    the view and comes back."""
    scn = scenario.load(REPO / "scenarios/blobs/face_hands.yaml", overrides=SMALL)
    seq = Sequence(generate(scn, tmp_path / "blobs", log=lambda s: None))
    gt = seq.groundtruth
    parts = list(gt["part_names"])
    skin = list(gt["skin_part_ids"])
    assert [parts[q] for q in skin] == ["person/head", "person/hand_left", "person/hand_right",
                                        "person/forearm_left", "person/forearm_right"]
    top = [parts.index(f"person/{b}") for b in ("upper_torso", "upper_arm_left", "upper_arm_right")]
    for i in (20, 45, 170, 270):
        for cam in seq.camera_names:
            ids = seq.frame(i, "parts").images[cam]
            rgb = seq.frame(i).images[cam].astype(float) + 0.5
            ratio = rgb[..., 1] / rgb[..., 0]
            on_skin, on_top = np.isin(ids, skin), np.isin(ids, top)
            assert np.median(ratio[on_skin]) == pytest.approx(0.73, abs=0.08)
            assert np.median(ratio[on_top]) < 0.45
    count = gt["part_pixel_count"][:, 0][:, skin]
    face, right_hand = count[:, 0], count[:, 2]
    assert face.min() < 0.85 * face.max()  # a hand passes in front of the face
    gone = right_hand == 0
    assert gone.any() and (~gone[gone.argmax():]).any() and (~gone[:gone.argmax()]).any()  # out and back
    assert len({int((c > 0).sum()) for c in count}) >= 2  # the number of visible skin regions varies
    seq.close()


def test_a_panning_rig_keeps_truth_and_pixels_together(tmp_path):
    """The rig pans 20 degrees from t = 0.5 s: the per-frame camera poses in the truth turn by
    exactly that about the vertical, and the face keypoint, projected through each frame's
    own cameras, stays on the head's pixels (a truth computed with the still cameras would
    miss by ~90 px at the end)."""
    scn = _scn(["duration_s=2.0", "rig.pan_start_s=0.5", "rig.pan_rate_deg_s=20", "rig.pan_max_deg=20"])
    seq = Sequence(generate(scn, tmp_path / "pan", log=lambda s: None))
    gt = seq.groundtruth
    W = gt["camera_world_from_cam"]
    assert np.allclose(W[5], W[1])  # still before 0.5 s
    R = W[-1, 0, :3, :3] @ W[0, 0, :3, :3].T
    assert math.degrees(math.atan2(R[1, 0], R[0, 0])) == pytest.approx(20.0, abs=1e-9)
    assert R[2] == pytest.approx([0, 0, 1], abs=1e-12)
    names, parts = list(gt["keypoint_names"]), list(gt["part_names"])
    face, head = names.index("person/face_center"), parts.index("person/head")
    for i in (10, len(seq) - 1):
        for c, cam in enumerate(seq.camera_names):
            assert gt["keypoints_unoccluded"][i, c, face]
            u, v = np.round(gt["keypoints_uv_px"][i, c, face]).astype(int)
            assert head in seq.frame(i, "parts").images[cam][v - 1:v + 2, u - 1:u + 2]
    seq.close()
    with pytest.raises(scenario.ScenarioError, match="rig.pan_rate_deg_s: camera motion needs render.backend: mujoco"):
        _scn(["rig.pan_rate_deg_s=10", "render.backend=pyrender"])


def test_a_second_person_has_its_own_parts_skin_and_truth(tmp_path):
    scn = scenario.load(REPO / "scenarios/blobs/two_people.yaml", overrides=[*SMALL, "duration_s=2.0"])
    scene = build_scene(scn)
    assert len(scene.people) == 2 and scene.bystanders[0].prefix == "person2/"
    seq = Sequence(generate(scn, tmp_path / "two", log=lambda s: None))
    gt = seq.groundtruth
    parts = list(gt["part_names"])
    skin = [parts[q] for q in gt["skin_part_ids"]]
    assert "person2/head" in skin and "person/head" in skin
    assert list(gt["skin_person"]) == [0 if n.startswith("person/") else 1 for n in skin]
    assert gt["bystander_joints_rad"].shape == (len(seq), 1, 30)
    for i in (0, len(seq) - 1):
        assert gt["bystander_joints_rad"][i, 0] == pytest.approx(
            scene.bystanders[0].motion.angles_rad(gt["time_s"][i]), abs=1e-12)
    # both people are in the image: each one's head is seen by both cameras
    for name in ("person/head", "person2/head"):
        assert (gt["part_pixel_count"][-1, :, parts.index(name)] > 20).all()
    seq.close()
    with pytest.raises(scenario.ScenarioError, match=r"subject\.others\[0\]\.person"):
        scenario.load(REPO / "scenarios/blobs/two_people.yaml", overrides=["subject.others.0.person=9"])


def _torso_row_stripes(tmp_path, person):
    """Dark stripes across the middle row of the upper torso's pixels in the left image of a
    still person at 320x240: local luminance minima with a prominence of at least 10 grey
    levels. Shading across a plain cylinder rises to one maximum and falls, no minimum."""
    from scipy.signal import find_peaks

    scn = scenario.load(REPO / "scenarios/body/wave.yaml", overrides=[
        "rig.size_px=[320,240]", "rig.focal_px=270", "rig.distortion=[0,0,0,0,0]", "noise.pixel_sigma=0",
        "duration_s=0.1", "subject.appear_s=0", f"subject.person={person}",
        "subject.motions=[{type: stance, duration_s: 1}]"])
    seq = Sequence(generate(scn, tmp_path / f"p{person}", log=lambda s: None))
    cam = seq.camera_names[0]
    ids = seq.frame(0, "parts").images[cam]
    lum = seq.frame(0).images[cam].astype(float).mean(axis=2)
    torso = list(seq.groundtruth["part_names"]).index("person/upper_torso")
    rows = np.flatnonzero((ids == torso).any(axis=1))
    row = rows[len(rows) // 2]
    x = lum[row, ids[row] == torso]
    seq.close()
    return len(find_peaks(-x, prominence=10)[0])


def test_a_striped_top_renders_stripes_and_a_plain_one_does_not(tmp_path):
    """Person 2 wears a striped top (12 stripes around, sim.humanoid.mjcf.stripe_cube_texels):
    the half facing the camera shows about 3 dark stripes, at least 2 of them whole; person
    1's plain top shows none."""
    assert _torso_row_stripes(tmp_path, 2) >= 2
    assert _torso_row_stripes(tmp_path, 1) == 0


def test_office_furniture_stands_clear_of_the_person_and_shows_in_both_views(tmp_path):
    """scene.background.furniture: every piece stands on the floor or hangs on the wall
    without entering it, no two of its geoms interpenetrate (MuJoCo's own signed distance,
    touching allowed: 1e-6 m), all of it stays outside the band of +-0.45 m about the person
    standing at the look-at point, it is drawn from the seed (same seed, same layout; another
    seed, another), and the renderer shows it in both cameras."""
    from sim.furniture import FREE_HALF_WIDTH_M

    scn = _scn(["scene.background.furniture=true", "duration_s=0.1", "subject.appear_s=0"])
    scene = build_scene(scn)
    m = scene.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    furn = np.flatnonzero(scene.geom_part == scene.part_names.index("furniture"))
    assert len(furn) > 30  # desk, monitor, chair, shelf, books, picture
    wall, floor = m.geom("wall").id, m.geom("floor").id
    ft = np.zeros(6)
    for k, g in enumerate(furn):
        for other in [wall, floor, *furn[k + 1:]]:
            dist = mujoco.mj_geomDistance(m, d, int(g), int(other), 0.05, ft)
            assert dist >= -1e-6, (m.geom(g).name, m.geom(other).name, dist)
    # the view runs along -x here (rig at x = 2.5 looking at the origin): "across" is |y|
    for g in furn:
        R = d.geom_xmat[g].reshape(3, 3)
        half = m.geom_size[g] if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX else m.geom_size[g][[0, 0, 1]]
        assert abs(d.geom_xpos[g][1]) - np.abs(R[1]) @ half >= FREE_HALF_WIDTH_M - 1e-9, m.geom(g).name
    again = build_scene(scn).extras["furniture"]
    other = build_scene(scenario.load(REPO / "scenarios/body/wave.yaml", seed=1, overrides=[
        *SMALL, "scene.background.furniture=true"])).extras["furniture"]
    assert again == scene.extras["furniture"] and other != again
    seq = Sequence(generate(scn, tmp_path / "office", log=lambda s: None))
    count = seq.groundtruth["part_pixel_count"][0]
    assert (count[:, list(seq.groundtruth["part_names"]).index("furniture")] > 200).all()
    seq.close()
