"""Ground truth per camera tick, computed from the simulator state and the camera model.

Geometric truth (poses, 3D keypoints, their 2D projections, depths) comes from MuJoCo's
state and :meth:`models.camera.Camera.project`, never from OpenGL. Image-space truth comes from
the rendered buffers:

- ``keypoints_visible``: a depth test. The keypoint is in the image, in front of the camera,
  and at its (distorted, rounded) pixel the rendered surface is not nearer than the keypoint
  by more than :data:`VISIBILITY_TOL_M` (or nothing is rendered there). A point inside a
  solid (an object's centre) is therefore never visible, and a box corner on the far side
  of its own box is occluded by that box.
- ``keypoints_unoccluded``: the same test, except that the keypoint's own part does not
  occlude it: true when the pixel shows the keypoint's own part or passes the depth test.
  This is the flag to use for interior points such as centres and joints.
- ``keypoints_visibility``: COCO's flag per camera and keypoint, 0 outside the image, 1
  occluded, 2 visible, where a joint centre counts as visible when the camera sees the front
  of that joint (:mod:`sim.visibility` has the rule). The flag to score detectors with.
- ``keypoints_rendered_depth_m``: the rendered depth at the keypoint's pixel (0 where the
  keypoint is outside the image), so users can apply their own rule.
- ``part_pixel_count`` / ``part_bbox_px``: from the part-id image, boxes as
  ``[u_min, v_min, u_max, v_max]`` in inclusive pixel indices, -1 where a part is absent.
- ``object_box_px``: the 2D box around the projected corners of the bounding boxes of all
  the object's geoms (a geometric truth, not clipped: it may extend beyond the image; with
  lens distortion it bounds the corners, not the curved edges between them).

Contacts are stored flat (variable count per frame) with ``contact_frame`` giving the frame.
Array names, shapes and units are listed in FORMAT.md.
"""

from __future__ import annotations

import cv2
import mujoco
import numpy as np

from models.transforms import transform_from_pos_quat

from .visibility import visibility_flags

#: Depth-test tolerance. Rendered depth is float32 from a reversed-Z buffer (error < 0.01 mm
#: at 3 m, measured on a plane) but triangles approximate curved surfaces: with the scene's
#: 64 x 32 tessellation a 4 cm radius cylinder's facets lie up to 0.2 mm inside it, and a
#: point on a surface seen at a grazing angle sits up to half a pixel's footprint from the
#: pixel centre (~2 mm at 1.5 m, f = 800 px). 5 mm covers both without letting a 1 cm thick
#: occluder pass.
VISIBILITY_TOL_M = 0.005


def palm_pose(gt, i: int) -> np.ndarray:
    """``world_from_hand`` (4, 4) of frame ``i`` of a hand sequence's ground truth (``gt``: the
    arrays of ``groundtruth.npz``)."""
    return transform_from_pos_quat(gt["hand_palm_pos_m"][i], gt["hand_palm_quat_wxyz"][i])


def static_truth(scene) -> dict:
    """Arrays that do not change over time (names and ids)."""
    m = scene.model
    bodies = [m.body(i).name for i in range(1, m.nbody)]
    joints = [m.joint(i).name for i in range(m.njnt)]
    return {
        "camera_names": np.array([c.name for c in scene.cameras]),
        "body_names": np.array(bodies),
        "joint_names": np.array(joints),
        "joint_qpos_adr": m.jnt_qposadr.astype(np.int32),  # first qpos index of each joint
        "joint_type": m.jnt_type.astype(np.int32),  # MuJoCo mjtJoint: 0 free, 1 ball, 2 slide, 3 hinge
        "object_names": np.array(scene.object_names, dtype="<U64") if scene.object_names else np.zeros(0, "<U1"),
        "keypoint_names": np.array(scene.keypoint_names),
        "keypoint_part": scene.keypoint_part.astype(np.int32),
        "keypoint_radius_m": np.asarray(scene.keypoint_radius_m, np.float64),  # sim/visibility.py
        "keypoint_allowed_parts": np.asarray(scene.keypoint_allowed, bool),  # (K, P)
        "part_names": np.array(scene.part_names),
        **_hand_static(scene),
        **_humanoid_static(scene),
    }


def _humanoid_static(scene) -> dict:
    if not scene.people:
        return {}
    from models.humanoid.spec import CYLINDERS, MASS_SPRING_POINTS

    # the subject's joints: our 30 (models.humanoid.spec.JOINT_NAMES), or an external model's hinges
    out = {"humanoid_joint_names": np.array(scene.people[0].joint_names), "cylinder_names": np.array(list(CYLINDERS)),
           "skin_part_ids": np.array([q for p in scene.people for q in p.skin_part_ids], np.int32),
           "skin_person": np.array([k for k, p in enumerate(scene.people) for _ in p.skin_part_ids], np.int32),
           "people_prefixes": np.array([p.prefix for p in scene.people])}
    if scene.humanoid is not None:
        h = scene.humanoid
        out.update({"humanoid_person": np.int64(h.person), "cylinder_radius_m": h.cylinder_radius_m.copy(),
                    "mass_spring_points": np.array([h.prefix + p for p in MASS_SPRING_POINTS])})
    if scene.bystanders:
        out.update({"bystander_person": np.array([b.person for b in scene.bystanders], np.int64),
                    "bystander_cylinder_radius_m": np.stack([b.cylinder_radius_m for b in scene.bystanders])})
    return out


def _hand_static(scene) -> dict:
    if scene.hand is None:
        return {}
    from models.hand.spec import JOINT_NAMES

    from .hand.sensors import SENSOR_NAMES

    return {"hand_joint_names": np.array(JOINT_NAMES), "hand_participant": np.int64(scene.hand.spec.participant),
            "sensor_names": np.array(SENSOR_NAMES)}


def geometric_truth(scene, data, frame_index: int) -> dict:
    """The part of a tick's truth that comes from the simulator state and the cameras alone
    (call it while ``data`` holds the tick's state). Image-space arrays are filled with
    their 'absent' values until :func:`image_truth` runs (on a writer thread, from the
    rendered views of the same tick)."""
    m = scene.model
    out = {
        "frame_index": np.int64(frame_index),
        "time_s": np.float64(data.time),
        "qpos": data.qpos.copy(),
        "qvel": data.qvel.copy(),
        "body_pos_m": data.xpos[1:].copy(),
        "body_quat_wxyz": data.xquat[1:].copy(),
    }
    ob = scene.object_body_ids
    out["object_pos_m"] = data.xpos[ob].copy()
    out["object_quat_wxyz"] = data.xquat[ob].copy()
    if scene.hand is not None:
        h = scene.hand
        out["hand_joints_rad"] = data.qpos[h.qpos_adr].copy()
        out["hand_palm_pos_m"] = data.xpos[h.palm_body].copy()
        out["hand_palm_quat_wxyz"] = data.xquat[h.palm_body].copy()
    if scene.humanoid is not None:
        hs = scene.humanoid
        out["humanoid_joints_rad"] = data.qpos[hs.qpos_adr].copy()
        a = hs.root_qpos_adr
        out["humanoid_root_pos_m"] = data.qpos[a:a + 3].copy()
        out["humanoid_root_quat_wxyz"] = data.qpos[a + 3:a + 7].copy()
        out["cylinders_world_m"] = data.site_xpos[hs.cylinder_sites].copy()  # (11, 2, 3): the axis ends
    if scene.bystanders:
        bs = scene.bystanders
        out["bystander_joints_rad"] = np.stack([data.qpos[b.qpos_adr] for b in bs])
        out["bystander_root_pos_m"] = np.stack([data.qpos[b.root_qpos_adr:b.root_qpos_adr + 3] for b in bs])
        out["bystander_cylinders_world_m"] = np.stack([data.site_xpos[b.cylinder_sites] for b in bs])
    if scene.people:
        n_skin = sum(len(p.skin_part_ids) for p in scene.people)
        out["skin_center_px"] = np.full((len(scene.cameras), n_skin, 2), np.nan)  # by image_truth
    kp = data.site_xpos[scene.keypoint_site_ids].copy()
    out["keypoints_world_m"] = kp
    C, K, P = len(scene.cameras), len(kp), len(scene.part_names)
    uv = np.zeros((C, K, 2))
    uv_ideal = np.zeros((C, K, 2))
    z = np.zeros((C, K))
    inside = np.zeros((C, K), bool)
    obox = np.full((C, len(ob), 4), np.nan)
    corners_w = _object_corners_world(scene, data)
    cams = scene.cameras_at(data.time)
    out["camera_world_from_cam"] = np.stack([c.world_from_cam for c in cams])  # (C, 4, 4): moves when the rig pans
    for c, cam in enumerate(cams):
        uv[c], z[c] = cam.project(kp)
        uv_ideal[c], _ = cam.project(kp, distorted=False)
        inside[c] = cam.in_image(uv[c]) & (z[c] > 0)
        for o, corners in enumerate(corners_w):
            cuv, cz = cam.project(corners)
            if len(corners) and (cz > 0).all() and np.isfinite(cuv).all():
                obox[c, o] = (*cuv.min(axis=0), *cuv.max(axis=0))
    out.update({
        "keypoints_uv_px": uv,
        "keypoints_uv_undistorted_px": uv_ideal,
        "keypoints_depth_m": z,
        "keypoints_in_image": inside,
        "keypoints_visible": np.zeros((C, K), bool),
        "keypoints_unoccluded": np.zeros((C, K), bool),
        "keypoints_visibility": np.zeros((C, K), np.uint8),
        "keypoints_rendered_depth_m": np.zeros((C, K), np.float32),
        "part_pixel_count": np.zeros((C, P), np.int64),
        "part_bbox_px": np.full((C, P, 4), -1, np.int32),
        "object_box_px": obox,
    })
    out.update(contacts(m, data, frame_index))
    return out


def image_truth(scene, out: dict, views) -> dict:
    """Fill the image-space arrays of ``out`` (from :func:`geometric_truth`) from the rendered
    views of its tick. Needs no simulator state, so it may run on another thread."""
    P, K = len(scene.part_names), len(scene.keypoint_names)
    for c, cam in enumerate(scene.cameras):
        v = views[c]
        out["part_pixel_count"][c], out["part_bbox_px"][c] = part_stats(v.parts, P)
        idx = np.flatnonzero(out["keypoints_in_image"][c])
        if not len(idx):
            continue
        uv, z = out["keypoints_uv_px"][c, idx], out["keypoints_depth_m"][c, idx]
        col = np.clip(np.rint(uv[:, 0]).astype(int), 0, cam.width - 1)
        row = np.clip(np.rint(uv[:, 1]).astype(int), 0, cam.height - 1)
        d = v.depth_m[row, col]
        out["keypoints_rendered_depth_m"][c, idx] = d
        passes = (d == 0) | (z <= d + VISIBILITY_TOL_M)
        out["keypoints_visible"][c, idx] = passes
        out["keypoints_unoccluded"][c, idx] = passes | (v.parts[row, col] == scene.keypoint_part[idx])
        seen, depth = np.zeros(K, np.int64), np.zeros(K, np.float32)
        seen[idx], depth[idx] = v.parts[row, col], d
        out["keypoints_visibility"][c] = visibility_flags(out["keypoints_in_image"][c], out["keypoints_depth_m"][c], depth,
                                                          seen, scene.keypoint_allowed, scene.keypoint_radius_m,
                                                          VISIBILITY_TOL_M)
    if scene.people:  # skin regions: each skin part is one identity
        skin = [q for p in scene.people for q in p.skin_part_ids]
        for c in range(len(scene.cameras)):
            for k, q in enumerate(skin):
                mom = cv2.moments((views[c].parts == q).view(np.uint8), binaryImage=True)
                if mom["m00"]:
                    out["skin_center_px"][c, k] = (mom["m10"] / mom["m00"], mom["m01"] / mom["m00"])
    return out


def part_stats(parts: np.ndarray, n_parts: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel count (P,) and inclusive box (P, 4) ``[u0, v0, u1, v1]`` of every part id."""
    # OpenCV's histogram is ~10x faster than np.bincount on uint8 (float32 counts are exact
    # below 2**24 pixels)
    hist = cv2.calcHist([parts], [0], None, [256], [0, 256]).ravel()
    counts = hist[:n_parts].astype(np.int64)
    boxes = np.full((n_parts, 4), -1, np.int32)
    for q in np.flatnonzero(counts):
        x, y, w, h = cv2.boundingRect((parts == q).view(np.uint8))
        boxes[q] = (x, y, x + w - 1, y + h - 1)
    return counts, boxes


_UNIT_CORNERS = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3).astype(float)


def _object_corners_world(scene, data) -> list[np.ndarray]:
    """Per object, the (8 G, 3) world corners of the boxes around its G geoms."""
    m = scene.model
    out = []
    for geoms in scene.object_geoms:
        c = m.geom_aabb[geoms, :3][:, None, :] + _UNIT_CORNERS[None] * m.geom_aabb[geoms, 3:][:, None, :]
        R = data.geom_xmat[geoms].reshape(-1, 3, 3)
        out.append((np.einsum("gij,gkj->gki", R, c) + data.geom_xpos[geoms][:, None, :]).reshape(-1, 3))
    return out


#: Penetrations shallower than this are the contact solver's normal working depth, not an error.
PENETRATION_REPORT_M = 0.001


def deepest_penetration(scene, data) -> tuple[float, str, str]:
    """(depth in m, part, part) of the deepest contact between two different things of the
    scene (the hand, a person, an object, the table, the floor, ...: contacts within one of
    them, such as the hand's own segments, are not counted); (0.0, "", "") when none
    penetrates. Contacts come from MuJoCo's collision detection at the state in ``data``."""
    best, pair = 0.0, ("", "")
    names = scene.part_names
    for c in data.contact[:data.ncon]:
        if -c.dist <= best:
            continue
        a, b = names[scene.geom_part[c.geom1]], names[scene.geom_part[c.geom2]]
        if a.split("/", 1)[0] == b.split("/", 1)[0]:
            continue
        best, pair = float(-c.dist), (a, b)
    return best, pair[0], pair[1]


def contacts(model, data, frame_index: int) -> dict:
    """Active contacts: the two bodies (ids into ``body_names``, i.e. MuJoCo body id - 1,
    -1 for the world), position, normal (from body1 to body2), normal force in newtons and
    signed distance (negative: penetration depth)."""
    n = data.ncon
    b = np.zeros((n, 2), np.int32)
    pos = np.zeros((n, 3))
    normal = np.zeros((n, 3))
    force = np.zeros(n)
    dist = np.zeros(n)
    f6 = np.zeros(6)
    for i in range(n):
        con = data.contact[i]
        b[i] = model.geom_bodyid[con.geom1] - 1, model.geom_bodyid[con.geom2] - 1
        pos[i] = con.pos
        dist[i] = con.dist
        normal[i] = con.frame[:3]
        mujoco.mj_contactForce(model, data, i, f6)
        force[i] = f6[0]
    return {
        "contact_frame": np.full(n, frame_index, np.int64),
        "contact_bodies": b,
        "contact_pos_m": pos,
        "contact_normal": normal,
        "contact_normal_force_n": force,
        "contact_dist_m": dist,
    }


def sensor_truth(samples, frame_index: int) -> dict:
    """The tracker-sensor samples since the previous camera tick, up to and including this
    tick's (which triggers the cameras): truth and the noisy 'measured' stream."""
    k = np.array([s[0] for s in samples], np.int64)
    return {
        "sensor_sample": k,
        "sensor_time_s": np.array([s[1] for s in samples]),
        "sensor_frame": np.full(len(k), -1, np.int64) if not len(k) else np.where(k == k.max(), frame_index, -1),
        "sensor_pos_m": np.array([s[2] for s in samples]).reshape(-1, 8, 3),
        "sensor_quat_wxyz": np.array([s[3] for s in samples]).reshape(-1, 8, 4),
        "sensor_measured_pos_m": np.array([s[4] for s in samples]).reshape(-1, 8, 3),
        "sensor_measured_quat_wxyz": np.array([s[5] for s in samples]).reshape(-1, 8, 4),
    }


PER_FRAME_FLAT = ("contact_frame", "contact_bodies", "contact_pos_m", "contact_normal", "contact_normal_force_n", "contact_dist_m",
                  "sensor_sample", "sensor_time_s", "sensor_frame", "sensor_pos_m", "sensor_quat_wxyz",
                  "sensor_measured_pos_m", "sensor_measured_quat_wxyz")


def stack(frames: list[dict], static: dict) -> dict:
    """Per-frame dicts -> one dict of arrays: per-frame arrays get a leading frame axis,
    contact arrays are concatenated."""
    out = dict(static)
    keys = frames[0].keys()
    for k in keys:
        if k in PER_FRAME_FLAT:
            out[k] = np.concatenate([f[k] for f in frames], axis=0)
        else:
            out[k] = np.stack([np.asarray(f[k]) for f in frames])
    return out
