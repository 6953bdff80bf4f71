"""The realistic rendered hand (sim/hand/appearance.py): close to the model hand, its joints
inside it, the same physics, a silhouette that follows the joints, and clear errors."""

import json

import mujoco
import numpy as np
import pytest
from conftest import REPO

from models.hand.kinematics import forward_kinematics
from models.hand.spec import load_spec
from sim import scenario
from sim.dataset import Sequence
from sim.hand.appearance import build_realistic_hand, mesh_pose_angles, surface_departure
from sim.hand.postures import posture_rad
from sim.scenario import ScenarioError
from sim.simulate import generate

#: Stated bounds (FORMAT.md): the realistic surface adds palm flesh, eminences and webbing
#: outside the model (up to 12 mm, the thenar over the thumb's metacarpal) and is slimmer than
#: the model's digits (radii x 0.95) and palm corners (up to 7 mm inside).
MAX_OUTSIDE_M, MAX_INSIDE_M = 0.012, 0.007


@pytest.fixture(scope="module")
def hand():
    return build_realistic_hand(load_spec())


def winding_number(verts, faces, points):
    """Generalised winding number of a closed triangle mesh at each point (1 inside, 0 outside)."""
    a = verts[faces[:, 0]][None] - points[:, None]
    b = verts[faces[:, 1]][None] - points[:, None]
    c = verts[faces[:, 2]][None] - points[:, None]
    la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
    det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("pfi,pfi->pf", a, b) * lc + np.einsum("pfi,pfi->pf", b, c) * la \
        + np.einsum("pfi,pfi->pf", c, a) * lb
    return np.arctan2(det, den).sum(axis=1) / (2 * np.pi)


def test_the_realistic_surface_stays_near_the_model(hand):
    d = surface_departure(load_spec(), hand)
    assert d["max_outside_m"] <= MAX_OUTSIDE_M and d["max_inside_m"] <= MAX_INSIDE_M, d


@pytest.mark.parametrize("posture", ["open", "relaxed", "fist", "point"])
def test_every_joint_centre_lies_inside_the_skinned_hand(hand, posture):
    """At the grasp programs' postures the deformed surface still holds every joint centre and
    tip centre of the truth (winding number ~1), so the keypoints sit inside the hand seen."""
    spec = load_spec()
    q = posture_rad(posture, spec.limits_rad)
    bodies = forward_kinematics(spec, q)["bodies"]
    verts = hand.deform(bodies)
    w = winding_number(verts, hand.faces, forward_kinematics(spec, q)["points"])
    assert np.all(w > 0.9), dict(zip(range(20), np.round(w, 2)))
    # and the meshing pose gives back the template itself
    assert np.allclose(hand.deform(forward_kinematics(spec, mesh_pose_angles(spec))["bodies"]), hand.vertices, atol=1e-12)


@pytest.mark.parametrize("posture", ["open", "relaxed"])
def test_the_first_web_space_joins_the_thumb_at_its_mcp(hand, posture):
    """The thumb leaves the hand's mass at its metacarpophalangeal joint: with the thumb
    beside the palm (open, relaxed) the straight line from that joint to the index's knuckle
    runs inside the skinned surface all along (without the first web it leaves the surface
    between 20 and 60 % of the way, the metacarpal standing free of the palm). The thumb's
    poses over the palm (point, fist) put that line across the palm's back, so they are not
    checked."""
    spec = load_spec()
    q = posture_rad(posture, spec.limits_rad)
    fk = forward_kinematics(spec, q)
    names = [f"{d.name}" for d in spec.digits]
    thumb_mcp, index_base = fk["points"][4 * names.index("thumb") + 1], fk["points"][4 * names.index("index")]
    pts = thumb_mcp + np.outer(np.linspace(0.1, 0.9, 9), index_base - thumb_mcp)
    w = winding_number(hand.deform(fk["bodies"]), hand.faces, pts)
    assert np.all(w > 0.9), np.round(w, 2)


def _grasp(tmp_path, appearance, extra=()):
    scn = scenario.load(REPO / "scenarios/grasp/cylinder_cylindrical.yaml",
                        overrides=["duration_s=2.5", "camera_fps=10", "rig.position_m=[0.45, -0.25, 1.05]",
                                   f"subject.hand_appearance={appearance}", *extra])
    return Sequence(generate(scn, tmp_path / appearance, log=lambda s: None))


@pytest.fixture(scope="module")
def grasps(tmp_path_factory):
    """The short cylinder grasp in both looks: {"realistic": Sequence, "model": Sequence}."""
    tmp = tmp_path_factory.mktemp("looks")
    return {look: _grasp(tmp, look) for look in ("realistic", "model")}


def test_same_physics_and_a_silhouette_that_follows_the_joints(grasps):
    """Only the look changes: the state of every frame is identical; and the realistic hand's
    pixels cover the model hand's (IoU of the two hand masks, the forearm left out) as the
    grasp closes."""
    real, model = grasps["realistic"], grasps["model"]
    assert np.array_equal(real.groundtruth["qpos"], model.groundtruth["qpos"])
    parts = [str(p) for p in real.groundtruth["part_names"]]
    hand_ids = [k for k, p in enumerate(parts) if p.startswith("hand/") and p not in ("hand/forearm", "hand/sleeve")]
    ious = []
    for i in range(0, len(real), 5):
        a = np.isin(real.image("left", "parts", i), hand_ids)
        b = np.isin(model.image("left", "parts", i), hand_ids)
        ious.append((a & b).sum() / max((a | b).sum(), 1))
    assert min(ious) > 0.7, np.round(ious, 2)
    assert "hand/forearm" in parts and (real.image("left", "parts", 0) == parts.index("hand/forearm")).any()


def test_the_trackers_forearm_covers_the_rendered_one(grasps):
    """The tracker's optional forearm (trackers.hand.model, ``forearm_m``) at the true pose
    against the renderer's own pixels, both cameras, every fourth frame of the grasp where the
    rendered forearm spans 1,500 pixels or more (end-on from the front, or cut by the image's
    border, a few hundred pixels make a ratio of nothing), the cylinder's pixels left out (the
    tracker has no object to hide the fingers behind). The whole quadric silhouette overlaps
    the whole rendered hand with IoU above 0.85 in every view and better by 0.1 or more than
    without the forearm; the pixels the forearm adds overlap the rendered ``hand/forearm`` part
    with a median IoU above 0.85 (measured: 0.90-0.96 with, 0.34-0.79 without; the forearm's
    own 0.70-0.95, its lowest where the border cuts it and where the render's palm part, which
    reaches 17 mm behind the wrist, meets it)."""
    from sim.groundtruth import palm_pose
    from trackers.hand.model import QuadricHand
    from trackers.hand.outline import silhouette_mask

    def iou(x, y):
        return (x & y).sum() / max((x | y).sum(), 1)

    real = grasps["realistic"]
    gt = real.groundtruth
    parts = [str(p) for p in gt["part_names"]]
    fore, cylinder = parts.index("hand/forearm"), parts.index("cylinder")
    hand_ids = [k for k, p in enumerate(parts) if p.startswith("hand/") and p != "hand/sleeve"]
    with_arm, bare = QuadricHand(forearm_m=0.15), QuadricHand()
    got = []
    for i in range(0, len(real), 4):
        W, q = palm_pose(gt, i), gt["hand_joints_rad"][i]
        for cam, name in zip(real.rig.cameras, real.camera_names):
            seen = real.image(name, "parts", i)
            if (seen == fore).sum() < 1500:
                continue
            keep = seen != cylinder
            a = silhouette_mask(with_arm, cam, q, world_from_hand=W) & keep
            b = silhouette_mask(bare, cam, q, world_from_hand=W) & keep
            rendered = np.isin(seen, hand_ids)
            got.append((iou(a & ~b, seen == fore), iou(a, rendered), iou(b, rendered)))
    got = np.array(got)
    assert len(got) >= 6, got
    assert got[:, 1].min() > 0.85 and (got[:, 1] - got[:, 2]).min() > 0.1, np.round(got, 3)
    assert np.median(got[:, 0]) > 0.85, np.round(got, 3)


def test_appearance_errors_are_one_line(tmp_path):
    src = REPO / "scenarios/grasp/hand_still.yaml"
    with pytest.raises(ScenarioError, match="realistic needs render.backend mujoco"):
        scenario.load(src, overrides=["render.backend=pyrender"])
    with pytest.raises(ScenarioError, match="a sleeve needs"):
        scenario.load(src, overrides=["subject.hand_appearance=model", "subject.sleeve_rgb=[0.2, 0.3, 0.6]"])
    scn = scenario.load(src, overrides=["subject.sleeve_rgb=[0.2, 0.3, 0.6]", "duration_s=0.1"])
    from sim.scene import build_scene

    scene = build_scene(scn)
    assert "hand/sleeve" in scene.part_names
    assert mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_GEOM, "hand/sleeve") >= 0


def test_skin_texture_maps_each_side_and_draws_creases_over_the_joints(tmp_path):
    """The texture's mapping puts every vertex's texel at the vertex's own hand-frame x-y, on
    the side its faces face; and in a render of the open palm the flexion crease over the
    middle finger's middle joint is darker than the skin half-way along the segment before it,
    both read at the palm's surface under the joint (the joint centre moved by the digit's
    radius along the palm's normal, projected by the camera model: at an oblique view that is
    several pixels from the joint centre's own projection)."""
    from sim.hand.appearance import digit_chains, realistic_hand_for
    from sim.hand.skin_texture import TEXELS_ACROSS, TEXELS_ALONG, SkinTexture, face_sides
    from sim.render.mujoco_backend import MujocoRenderer
    from sim.scene import build_scene

    spec = load_spec()
    h = realistic_hand_for(spec, False)
    skin = SkinTexture(h, digit_chains(spec, mesh_pose_angles(spec)))
    tc = skin.texcoords(h.vertices)
    ftc = skin.face_texcoords(h.vertices, h.faces)
    side = face_sides(h.vertices, h.faces)
    # back faces use the left half, palm faces the right half
    u = tc[ftc.ravel(), 0].reshape(-1, 3)
    assert np.all(u[side == 0] <= 0.5) and np.all(u[side == 1] >= 0.5)
    # inverse mapping: texel -> hand-frame x-y, within half a texel of the vertex
    back = tc[: len(h.vertices)]
    x = skin.lo[0] + back[:, 1] * (skin.hi[0] - skin.lo[0])
    y = skin.lo[1] + back[:, 0] * 2 * (skin.hi[1] - skin.lo[1])
    texel_m = (skin.hi[0] - skin.lo[0]) / TEXELS_ALONG
    assert np.abs(np.c_[x, y] - h.vertices[:, :2]).max() < 0.5 * texel_m + 1e-9
    assert skin.image.shape == (TEXELS_ALONG, 2 * TEXELS_ACROSS, 3)
    # the tone is the participant's: the back's mean within 5 % of skin_rgb
    mean_back = skin.image[:, :TEXELS_ACROSS].reshape(-1, 3).mean(0) / 255
    assert np.allclose(mean_back, spec.skin_rgb, rtol=0.05), (mean_back, spec.skin_rgb)

    scn = scenario.load(REPO / "scenarios/grasp/hand_still.yaml",
                        overrides=["subject.position_m=[-0.12, 0.06, 1.05]", "rig.position_m=[-0.12, 0.06, 1.45]",
                                   "rig.look_at_m=[-0.05, 0.06, 1.05]", "rig.size_px=[640, 480]",
                                   "objects.0.position_m=[0.5, 0.5, 0.75]", "noise.pixel_sigma=0"])
    sc = build_scene(scn)
    data = mujoco.MjData(sc.model)
    mujoco.mj_forward(sc.model, data)
    with MujocoRenderer(sc, "fast") as r:
        view = r.render(data, 0)
    cam = sc.cameras[0]
    bid = lambda n: mujoco.mj_name2id(sc.model, mujoco.mjtObj.mjOBJ_BODY, n)
    base, pip = data.xpos[bid("hand/middle_0")], data.xpos[bid("hand/middle_1")]
    radius = spec.digit("middle").radii_m[1] * 0.95
    palmar = -data.xmat[bid("hand/palm")].reshape(3, 3)[:, 2]  # the hand frame's z points out of the back
    assert palmar @ (cam.center_m - pip) > 0, "the camera must see the palm"
    surface = np.array([pip, 0.5 * (base + pip)]) + radius * palmar
    uv, _ = cam.project(surface)
    lum = view.rgb.astype(float).mean(-1)

    def around(p, k=1):
        c, rr = int(round(p[0])), int(round(p[1]))
        return lum[rr - k:rr + k + 1, c - k:c + k + 1]

    parts = [str(p) for p in sc.part_names]
    for p in uv:  # both points are on the middle finger in the image
        assert parts[view.parts[int(round(p[1])), int(round(p[0]))]].startswith("hand/middle"), parts[view.parts[int(round(p[1])), int(round(p[0]))]]
    # the darkest pixel near the joint (the crease is ~1 px wide here) against the segment's skin
    assert around(uv[0], 2).min() < 0.9 * np.median(around(uv[1], 2)), (around(uv[0], 2).min(), np.median(around(uv[1], 2)))


def test_thumb_postures_against_the_anthropometric_sources():
    """The thumb's posture in closed form (forward kinematics of the nominal spec): in the open
    posture its metacarpal is abducted from the index within [A65]'s 70 degrees of CMC
    abduction and points palmar of the palm's plane; adducted (relaxed, point) it lies within
    35 degrees of the index and its tip reaches past the index's knuckle, beside the proximal
    phalanx, as a real thumb does ([B92] proportions; sim/hand/postures.py)."""
    spec = load_spec()

    def thumb(name):
        P = forward_kinematics(spec, posture_rad(name, spec.limits_rad))["points"]
        th, ix = P[1] - P[0], P[5] - P[4]
        ang = np.degrees(np.arccos(th @ ix / np.linalg.norm(th) / np.linalg.norm(ix)))
        return ang, np.degrees(np.arcsin(th[2] / np.linalg.norm(th))), P[3][0] - P[4][0]

    ang, elev, _ = thumb("open")
    assert 45 < ang <= 70 and elev < 0, (ang, elev)
    for name in ("relaxed", "point"):
        ang, elev, reach = thumb(name)
        assert ang <= 35 and 0 < reach < spec.digit("index").lengths_m[0], (name, ang, reach)
    th, mid = spec.digit("thumb").lengths_m, spec.digit("middle").lengths_m
    # [B92]'s fractions run to the fingertip's end: the tip sphere's far side
    assert np.isclose((sum(th) + spec.digit("thumb").radii_m[3]) / spec.hand_length_m, 0.605, atol=0.005)
    assert np.isclose((sum(mid) + spec.digit("middle").radii_m[3]) / spec.hand_length_m, 0.544, atol=0.005)


def test_the_skin_does_not_depend_on_where_the_spec_file_lies():
    """The texture's seed and the mesh cache's key come from the participant's numbers: a spec
    loaded from a copy of the file elsewhere gives the same skin (reproducible across clones)."""
    import dataclasses

    from sim.hand.appearance import _cache_key
    from sim.hand.skin_texture import _seed

    spec = load_spec()
    moved = dataclasses.replace(spec, source="/elsewhere/hand_spec.yaml")
    assert _seed(spec) == _seed(moved) and _cache_key(spec, False) == _cache_key(moved, False)
    other = dataclasses.replace(spec, participant=spec.participant + 1)
    assert _seed(other) != _seed(spec)


def test_pf_hand_decides_its_forearm_from_the_first_frame(grasps, tmp_path):
    """``forearm_in_view`` (pf-hand's ``forearm_auto_m``) on the renderer's own images at the
    true pose of the first frame where the rendered forearm spans 1,500 px or more in both
    cameras: the realistic hand's bare forearm is found (skin on nearly all of the pixels the
    tracker's forearm adds), the model's look, which renders none, is not (the background there),
    and neither is a forearm in a sleeve from 5 cm behind the wrist (most of the forearm's
    pixels are the sleeve's colour; the sleeve's own pixels outnumber the bare forearm's). The threshold is three quarters of the pixels
    (FOREARM_SKIN_SHARE); asked here: the bare forearm above 0.9, the model's look below 0.1, the
    sleeve under the threshold (measured 0.99, 0.001 and 0.58)."""
    from sim.groundtruth import palm_pose
    from trackers.hand.likelihood import forearm_in_view
    from trackers.hand.model import QuadricHand

    looks = dict(grasps, sleeve=_grasp(tmp_path, "realistic", ["subject.sleeve_rgb=[0.2, 0.3, 0.6]"]))
    real = grasps["realistic"]
    parts = [str(p) for p in real.groundtruth["part_names"]]
    fore = parts.index("hand/forearm")
    first = next(i for i in range(len(real))
                 if all((real.image(n, "parts", i) == fore).sum() >= 1500 for n in real.camera_names))
    got = {}
    for look, seq in looks.items():
        gt = seq.groundtruth
        got[look] = forearm_in_view(QuadricHand(), QuadricHand(forearm_m=0.15), seq.rig.cameras,
                                    [seq.image(n, "rgb", first) for n in seq.camera_names],
                                    joints_rad=gt["hand_joints_rad"][first], world_from_hand=palm_pose(gt, first))
    assert got["realistic"][0] and got["realistic"][1] > 0.9, got
    assert not got["model"][0] and got["model"][1] < 0.1, got
    assert not got["sleeve"][0], got
    # the sleeve is seen from outside: it covers more of the arm than the bare 5 cm before it (its
    # faces wound inwards, the renderer showed only the far wall's inside, behind the forearm:
    # 477 sleeve pixels against 3,508 of forearm in the first frame)
    sl = looks["sleeve"]
    sp = [str(p) for p in sl.groundtruth["part_names"]]
    img = sl.image(sl.camera_names[0], "parts", first)
    assert (img == sp.index("hand/sleeve")).sum() > (img == sp.index("hand/forearm")).sum()


def test_pf_hand_with_forearm_auto_tracks_with_the_forearm_it_found(grasps, tmp_path):
    """pf-hand with ``forearm_auto_m=0.15`` through the harness (started from the true first
    pose, a few particles): the first estimate's ``info.forearm`` says what it decided, a forearm
    on the realistic hand and none on the model's look; its estimates are those of
    ``forearm_m=0.15`` and of the default there (the decision is all it adds); giving both
    parameters is refused."""
    from sim.harness.tracking import track
    from trackers.catalog import get_tracker

    small = {"particles": 8, "layers": 1, "refine": 0, "seed": 1}
    for look, fixed in (("realistic", {"forearm_m": 0.15}), ("model", {})):
        seq = grasps[look].path
        auto = json.loads(track("pf-hand", seq, tmp_path / f"{look}_auto.json",
                                params=small | {"forearm_auto_m": 0.15}).read_text())["frames"]
        same = json.loads(track("pf-hand", seq, tmp_path / f"{look}_fixed.json", params=small | fixed).read_text())["frames"]
        assert auto[0]["info"]["forearm"]["found"] is (look == "realistic")
        assert all("forearm" not in (f.get("info") or {}) for f in auto[1:])
        assert [("lost" in f) for f in auto] == [("lost" in f) for f in same]
        pose = lambda fs: [f["world_from_hand"] for f in fs if "world_from_hand" in f]  # noqa: E731
        assert len(pose(auto)) > 0 and np.allclose(pose(auto), pose(same))
    with pytest.raises(ValueError, match="forearm_auto_m"):
        get_tracker("pf-hand", forearm_m=0.1, forearm_auto_m=0.15)
