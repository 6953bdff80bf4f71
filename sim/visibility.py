"""Per-keypoint visibility in the sense of the COCO and FreiHAND annotations.

``keypoints_visibility`` (per camera and keypoint, uint8, COCO's ``v``): **0** outside the image
(or behind the camera), **1** inside the image but occluded, **2** visible. A keypoint is visible
when, at its (distorted, rounded) pixel, the rendered surface

- is not nearer than the keypoint by more than ``VISIBILITY_TOL_M`` (nothing covers it: the
  depth test of ``keypoints_visible``), or
- belongs to the keypoint's own part, a neighbouring part (the part of the parent or of a
  child of the keypoint's body in the kinematic tree) or, for a hand keypoint, the palm, and lies no nearer
  than the keypoint's depth minus its radius (:func:`keypoint_radii`) minus
  :data:`SELF_DEPTH_TOL_M`. For a joint centre seen face on this is the surface point of that
  joint facing the camera; seen obliquely (a finger pointing away, a knuckle behind the heel
  of the palm) the ray meets the same digit or the palm a little in front of the joint, and
  the joint still counts as in view, as an annotator would mark it.

So an elbow inside its own arm capsule, or a knuckle's centre inside its own segment, is
visible when the camera sees that joint's front; it is occluded when another finger, the
other hand, an object or a far part of the same person is in front of it. Keypoints of objects
and of the table are visible by the depth test alone (their allowed set is their own part,
radius 0: a box corner on the far side of its box stays occluded).

The radius of a keypoint (:func:`keypoint_radii`) is the depth of the keypoint inside the
geoms of its allowed bodies, at the model's rest pose: for a sphere ``r - d`` (``d`` the distance
from the sphere's centre), for a capsule or cylinder ``r - d`` (``d`` from its axis, within its
length), for a box the distance to its nearest face, for an ellipsoid the smallest semi-axis
minus the distance from its centre; the largest
over those geoms, and 0 outside all of them. Meshes count by their bounding sphere only if it is
smaller than 5 mm (a tip's cone does not: the spheres at the joints give the radius).
"""

from __future__ import annotations

import mujoco
import numpy as np

VISIBLE, OCCLUDED, OUTSIDE = 2, 1, 0
#: How far behind the first surface of its own body (own part, neighbours, palm) a keypoint may
#: lie, beyond its radius, and still count as visible: 25 mm, about a finger's thickness or the
#: half-thickness of a palm. The back of the hand seen through the palm (30 mm) is hidden; a
#: part of another digit or of anything else in front hides a keypoint whatever the depth.
SELF_DEPTH_TOL_M = 0.025


def neighbour_bodies(model, body: int) -> set[int]:
    """The body, its parent (unless the world) and its children."""
    out = {body}
    parent = int(model.body_parentid[body])
    if parent > 0:
        out.add(parent)
    out.update(int(b) for b in np.flatnonzero(model.body_parentid == body) if b != body)
    return out


def allowed_parts(scene) -> np.ndarray:
    """(K, P) bool: the parts whose surface may show keypoint k without hiding it (module
    docstring)."""
    m = scene.model
    K, P = len(scene.keypoint_names), len(scene.part_names)
    allowed = np.zeros((K, P), bool)
    palm = scene.part_names.index("hand/palm") if "hand/palm" in scene.part_names else None
    geom_part = np.asarray(scene.geom_part)
    index = {p: i for i, p in enumerate(scene.part_names)}
    for k, (name, sid) in enumerate(zip(scene.keypoint_names, scene.keypoint_site_ids)):
        allowed[k, scene.keypoint_part[k]] = True
        if not _is_subject(name):
            continue
        for b in neighbour_bodies(m, int(m.site_bodyid[sid])):
            bname = m.body(b).name
            if bname in index:  # a body that is a part of its own (the hand's segments, a person's bodies)
                allowed[k, index[bname]] = True
            else:  # else the parts of its geoms (an external humanoid's mapped parts)
                allowed[k, np.unique(geom_part[m.geom_bodyid == b])] = True
        if palm is not None and name.startswith("hand/"):
            allowed[k, palm] = True
        allowed[k, 0] = False  # part 0 is "none": never a surface
    return allowed


def _is_subject(name: str) -> bool:
    return name.startswith(("hand/", "person"))


def keypoint_radii(scene) -> np.ndarray:
    """(K,) metres: how deep each keypoint lies inside the geoms of its allowed bodies at the
    rest pose (module docstring); 0 for objects' and the table's keypoints."""
    m = scene.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    out = np.zeros(len(scene.keypoint_names))
    for k, (name, sid) in enumerate(zip(scene.keypoint_names, scene.keypoint_site_ids)):
        if not _is_subject(name):
            continue
        p = d.site_xpos[sid]
        bodies = list(neighbour_bodies(m, int(m.site_bodyid[sid])))
        best = 0.0
        for g in np.flatnonzero(np.isin(m.geom_bodyid, bodies)):
            best = max(best, _depth_inside(m, d, int(g), p))
        out[k] = best
    return out


def _depth_inside(m, d, g: int, p: np.ndarray) -> float:
    t = int(m.geom_type[g])
    size = m.geom_size[g]
    c, R = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)
    q = R.T @ (p - c)  # the point in the geom's frame
    G = mujoco.mjtGeom
    if t == G.mjGEOM_SPHERE:
        return max(0.0, float(size[0] - np.linalg.norm(q)))
    if t in (G.mjGEOM_CAPSULE, G.mjGEOM_CYLINDER):
        half = size[1] + (size[0] if t == G.mjGEOM_CAPSULE else 0.0)
        if abs(q[2]) > half:
            return 0.0
        if t == G.mjGEOM_CAPSULE and abs(q[2]) > size[1]:  # in an end cap: the distance to its centre
            return max(0.0, float(size[0] - np.linalg.norm(q - [0, 0, np.sign(q[2]) * size[1]])))
        return max(0.0, float(size[0] - np.hypot(q[0], q[1])))
    if t == G.mjGEOM_BOX:
        return max(0.0, float(np.min(size - np.abs(q))))
    if t == G.mjGEOM_ELLIPSOID:
        if np.sum((q / size) ** 2) > 1:
            return 0.0
        return max(0.0, float(size.min() - np.linalg.norm(q)))
    if t == G.mjGEOM_MESH and m.geom_rbound[g] < 0.005:
        return max(0.0, float(m.geom_rbound[g] - np.linalg.norm(q)))
    return 0.0


def visibility_flags(in_image, z, rendered_depth, seen_part, allowed, radius, tol: float) -> np.ndarray:
    """COCO flags for one camera (module docstring): ``in_image`` (K,) bool, ``z`` (K,) the
    keypoints' depths, ``rendered_depth`` (K,) the rendered depth at their pixels (0 where
    nothing is rendered), ``seen_part`` (K,) the part id there, ``allowed`` (K, P), ``radius``
    (K,), ``tol`` metres."""
    flags = np.where(in_image, OCCLUDED, OUTSIDE).astype(np.uint8)
    idx = np.flatnonzero(in_image)
    if not len(idx):
        return flags
    d, zz = rendered_depth[idx], z[idx]
    clear = (d == 0) | (zz <= d + tol)
    own = allowed[idx, seen_part[idx]] & (d >= zz - radius[idx] - SELF_DEPTH_TOL_M - tol)
    flags[idx[clear | own]] = VISIBLE
    return flags


def stored_flags(gt, frame: int, camera: int) -> np.ndarray:
    """(K,) COCO flags of one frame and camera as a sequence's ``groundtruth.npz`` holds them
    (``gt``); a sequence older than ``keypoints_visibility`` gets 2 where a keypoint in the
    image is ``keypoints_unoccluded``, 1 where it is not, 0 outside the image."""
    if "keypoints_visibility" in gt:
        return np.asarray(gt["keypoints_visibility"][frame, camera])
    inside = np.asarray(gt["keypoints_in_image"][frame, camera], bool)
    return np.where(inside, np.where(gt["keypoints_unoccluded"][frame, camera], 2, 1), 0).astype(np.uint8)
