"""The rendered hand of ``subject.hand_appearance: realistic``: one skinned surface with palm
flesh, a thenar and a hypothenar eminence, webbing, a forearm, nails and an optional sleeve.
Only what the cameras see changes: the physics keeps the hand's simple collision geoms
(:mod:`sim.hand.mjcf`), so grasps are the same; the tracker keeps the report's quadric hand.

Technique: an implicit surface meshed once per participant, then linear blend skinning.

1. **Shape** (:func:`hand_sdf`): a signed distance field in the hand frame at the meshing pose
   :data:`MESH_POSE` (fingers straight and a little spread, so that neighbouring fingers do
   not touch). The digits are the spec's round cones between the joint spheres (the model's
   own segments, radii times :data:`DIGIT_RADIUS_SCALE`). The palm is a tapered rounded box
   inside the spec's palm, with a thenar eminence over the thumb's metacarpal, a hypothenar
   eminence, and a forearm of elliptic section. The palm pieces are merged with a smooth
   minimum (blend radius :data:`PALM_BLEND_M`), and so is the first web space
   (:func:`first_web`): a thin round cone from the thumb's metacarpophalangeal joint to the
   index's knuckle, so that the thumb leaves the hand's mass at that joint, as a real thumb
   does, and not half-way along its metacarpal (without it a pretrained landmark detector put
   the thumb's joints 8-12 px palmward of the truth on the open hand, BENCHMARKS.md). Each
   digit is merged with the palm the same way (:data:`WEB_BLEND_M`), which makes the
   knuckles' webbing. Digits are merged with each other by a plain minimum, so fingers stay
   separate.
2. **Mesh**: marching cubes (scikit-image) at :data:`VOXEL_M`.
3. **Skinning weights**: each vertex belongs to its nearest digit when it lies within that
   digit's flesh (:data:`DIGIT_REACH`), otherwise to the palm. Along its digit the weights
   blend linearly between neighbouring bones over half a joint radius either side of each
   joint (palm to segment 0 at the base, segment 0 to 1 at joint 1, 1 to 2 at joint 2); at
   the thumb's base, inside the thenar, over :data:`THUMB_BASE_BLEND` radii. Palm vertices
   around the first web's cone (within :data:`WEB_SKIN_REACH_M` of it) follow the thumb's
   metacarpal with weight ``(1 - u)`` times their nearness, ``u`` their position along the cone
   from the thumb (0) to the index (1), so the web stretches between the two as the thumb
   abducts.
4. **Per frame** (:meth:`RealisticHand.deform`): every vertex is moved by its bones' motion
   since the meshing pose, ``v = sum_b w_b T_b(q) T_b(q_mesh)^-1 v_mesh``, with the bones'
   poses relative to the palm read from the simulator. Normals are recomputed from the faces.
5. **Parts**: each triangle belongs to the bone of its largest weight. The part-id images
   keep the truth's parts (``hand/palm``, ``hand/DIGIT_S``), and the forearm becomes the part
   ``hand/forearm`` (skin), the sleeve ``hand/sleeve`` (cloth).

Nails are small ellipsoids on the distal segments, skin-toned pink. The skin is textured in
the participant's tone (:func:`skin_rgb`) with mottling, knuckle creases and the palm's
flexion creases: :mod:`sim.hand.skin_texture`. How far this surface lies from the model's is
:func:`surface_departure` (tested).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.hand.kinematics import BODY_NAMES, forward_kinematics
from models.hand.spec import HandSpec

VOXEL_M = 0.002
PALM_BLEND_M = 0.012
WEB_BLEND_M = 0.009
DIGIT_RADIUS_SCALE = 0.95
DIGIT_REACH = 1.45  # a vertex within this many radii of a digit's axis belongs to the digit
FOREARM_LENGTH_M = 0.15
THUMB_BASE_BLEND = 2.5  # half-width of the thumb's base blend, in base radii (step 3)
#: The first web space (between the thumb and the index): a round cone from the thumb's
#: metacarpophalangeal joint to the index's knuckle, radii these fractions of the digits' radii
#: there, merged with the palm by PALM_BLEND_M; skinned from the thumb's metacarpal (at the
#: thumb) to the palm (at the index) over WEB_SKIN_REACH_M around the cone (step 3).
WEB_RADII = (0.6, 0.55)
WEB_SKIN_REACH_M = 0.012
SLEEVE_START_M = 0.05  # behind the wrist end of the palm
#: The meshing pose: abduction spreads the fingers (index radial, little ulnar), 5 degrees of
#: flexion at every joint, the thumb half-way to the open posture's abduction (so that skinning
#: deforms the thenar least over the postures the grasp programs use).
MESH_POSE = {"thumb": (np.radians(20), np.radians(5), np.radians(5), np.radians(5)), "index": (np.radians(6), np.radians(5), np.radians(5), np.radians(5)),
             "middle": (np.radians(1), np.radians(5), np.radians(5), np.radians(5)),
             "ring": (np.radians(-5), np.radians(5), np.radians(5), np.radians(5)),
             "little": (np.radians(-11), np.radians(5), np.radians(5), np.radians(5))}


def _smin(a, b, k):
    """Polynomial smooth minimum (blend radius k)."""
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b * (1 - h) + a * h - k * h * (1 - h)


def _round_cone(p, a, b, ra, rb):
    """Signed distance to the round cone between spheres (a, ra) and (b, rb) (exact)."""
    ba = b - a
    l2 = float(ba @ ba)
    rr = ra - rb
    a2 = l2 - rr * rr
    il2 = 1.0 / l2
    pa = p - a
    y = pa @ ba
    z = y - l2
    x2 = np.sum((pa * l2 - np.outer(y, ba)) ** 2, axis=1)
    y2, z2 = y * y * l2, z * z * l2
    k = np.sign(rr) * rr * rr * x2
    d = (np.sqrt(np.maximum(x2 * a2 * il2, 0)) + y * rr) * il2 - ra
    d = np.where(np.sign(y) * a2 * y2 < k, np.sqrt(x2 + y2) * il2 - ra, d)
    return np.where(np.sign(z) * a2 * z2 > k, np.sqrt(x2 + z2) * il2 - rb, d)


def _ellipsoid(p, c, R, r):
    """Approximate signed distance to an ellipsoid (centre c, rotation R, semi-axes r)."""
    q = (p - c) @ R
    k0 = np.linalg.norm(q / r, axis=1)
    k1 = np.linalg.norm(q / (r * r), axis=1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def _rounded_box(p, c, h, rad):
    q = np.abs(p - c) - h
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0) - rad


def _rot_z(deg):
    t = np.radians(deg)
    return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])


def mesh_pose_angles(spec: HandSpec) -> np.ndarray:
    return np.concatenate([MESH_POSE[d.name] for d in spec.digits])


def digit_chains(spec: HandSpec, angles) -> list[dict]:
    """Per digit at ``angles`` (hand frame): joint centres (4, 3) base..tip and radii (4,)."""
    fk = forward_kinematics(spec, angles)
    out = []
    for k, d in enumerate(spec.digits):
        pts = fk["points"][4 * k:4 * k + 4]
        out.append({"name": d.name, "points": pts, "radii": np.asarray(d.radii_m) * DIGIT_RADIUS_SCALE,
                    "bones": [1 + 3 * k, 2 + 3 * k, 3 + 3 * k]})
    return out


def palm_sdf(spec: HandSpec, p: np.ndarray, forearm: bool = True) -> np.ndarray:
    """The palm's flesh: a tapered rounded box, thenar, hypothenar, forearm (module docstring)."""
    pl = spec.palm
    L, a, b = pl.length_m, pl.half_width_m, pl.half_thickness_m
    x = p[:, 0]
    taper = 1.0 + 0.22 * np.clip((0.45 * L - x) / (0.45 * L), 0, 1)  # narrower towards the wrist
    q = p.copy()
    q[:, 1] *= taper
    rad = 0.8 * b
    d = _rounded_box(q, np.array([0.5 * L, 0.0, 0.0]), np.array([0.5 * L + 0.3 * pl.cap_length_m - rad, a - rad, b - rad]),
                     rad) / taper
    thumb = next(dd for dd in spec.digits if dd.name == "thumb")
    tb = np.asarray(thumb.base_m)
    # thenar: over the thumb's metacarpal, towards the palm's centre, on the palmar side
    c_th = np.array([0.45 * tb[0] + 0.2 * L, 0.55 * tb[1], -0.45 * b])
    d = _smin(d, _ellipsoid(p, c_th, _rot_z(35), np.array([0.36 * L, 0.42 * a, 0.75 * b])), PALM_BLEND_M)
    # hypothenar: the ulnar edge of the palm, palmar side
    c_hy = np.array([0.42 * L, -0.68 * a, -0.35 * b])
    d = _smin(d, _ellipsoid(p, c_hy, np.eye(3), np.array([0.42 * L, 0.32 * a, 0.72 * b])), PALM_BLEND_M)
    if forearm:
        s = a / b  # an elliptic section: the forearm's depth is its width over s
        w = p.copy()
        w[:, 2] *= s * 0.7
        fa = _round_cone(w, np.array([-0.2 * L, 0.0, 0.0]), np.array([-FOREARM_LENGTH_M, 0.0, 0.0]), 0.72 * a, 0.82 * a)
        d = _smin(d, fa / (s * 0.7), PALM_BLEND_M * 1.5)
    return d


def first_web(chains: list[dict]) -> tuple:
    """The first web space's round cone: (thumb end, index end, radius there, radius there)."""
    th = next(c for c in chains if c["name"] == "thumb")
    ix = next(c for c in chains if c["name"] == "index")
    return th["points"][1], ix["points"][0], WEB_RADII[0] * th["radii"][1], WEB_RADII[1] * ix["radii"][0]


def hand_sdf(spec: HandSpec, p: np.ndarray, angles=None) -> np.ndarray:
    """Signed distance (m) of points ``p`` (N, 3), hand frame, to the realistic hand at
    ``angles`` (default :data:`MESH_POSE`)."""
    angles = mesh_pose_angles(spec) if angles is None else angles
    chains = digit_chains(spec, angles)
    palm = _smin(palm_sdf(spec, p), _round_cone(p, *first_web(chains)), PALM_BLEND_M)
    total = np.full(len(p), np.inf)
    for ch in chains:
        P, R = ch["points"], ch["radii"]
        dig = np.minimum.reduce([_round_cone(p, P[s], P[s + 1], R[s], R[s + 1]) for s in range(3)])
        total = np.minimum(total, _smin(palm, dig, WEB_BLEND_M))
    return total


def _bounds(spec: HandSpec, angles, pad=0.012):
    pts = forward_kinematics(spec, angles)["points"]
    lo = np.minimum(pts.min(0), [-FOREARM_LENGTH_M - 0.04, -spec.palm.half_width_m * 1.3, -0.05]) - pad
    hi = np.maximum(pts.max(0), [spec.palm.length_m, spec.palm.half_width_m * 1.3, 0.04]) + pad
    return lo, hi


@dataclass
class RealisticHand:
    """The skinned mesh of one participant: template vertices (hand frame, meshing pose),
    triangles, per-vertex bone weights over BODY_NAMES, the part of every triangle, and the
    bones' meshing-pose frames."""

    spec: HandSpec
    vertices: np.ndarray  # (V, 3)
    faces: np.ndarray  # (F, 3)
    weights: np.ndarray  # (V, 16)
    face_part: np.ndarray  # (F,) index into PART_NAMES
    bind_inv: np.ndarray  # (16, 4, 4) inverse of palm_from_bone at the meshing pose
    sleeve: dict | None = None  # {"vertices", "faces"} (rigid with the palm) or None
    submeshes: list = field(default_factory=list)

    def deform(self, palm_from_bone: np.ndarray) -> np.ndarray:
        """(V, 3) vertices in the palm frame for bone poses ``palm_from_bone`` (16, 4, 4)."""
        M = palm_from_bone @ self.bind_inv  # (16, 4, 4): bone motion since the meshing pose
        if not hasattr(self, "_top"):  # every vertex has at most two bones (a blend across one joint)
            order = np.argsort(-self.weights, axis=1)[:, :2]
            self._top = order
            self._topw = np.take_along_axis(self.weights, order, axis=1)
        A = np.einsum("vk,vkij->vij", self._topw, M[self._top])  # (V, 4, 4) blended transforms
        return np.einsum("vij,vj->vi", A[:, :3, :3], self.vertices) + A[:, :3, 3]


#: Parts of the realistic hand: the truth's parts, then the forearm; the sleeve is its own mesh.
PART_NAMES = tuple(f"hand/{b}" for b in BODY_NAMES) + ("hand/forearm",)


def build_realistic_hand(spec: HandSpec, *, sleeve: bool = False) -> RealisticHand:
    """Mesh and skin the participant's hand (module docstring); about a second."""
    from skimage.measure import marching_cubes

    q = mesh_pose_angles(spec)
    lo, hi = _bounds(spec, q)
    n = np.ceil((hi - lo) / VOXEL_M).astype(int) + 1
    axes = [lo[i] + VOXEL_M * np.arange(n[i]) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    sdf = np.empty(len(grid))
    step = 400_000
    for i in range(0, len(grid), step):
        sdf[i:i + step] = hand_sdf(spec, grid[i:i + step], q)
    verts, faces, _, _ = marching_cubes(sdf.reshape(n), level=0.0, spacing=(VOXEL_M,) * 3)
    verts = verts + lo  # scikit-image's winding is already outward for a field negative inside
    weights, forearm_v = _skin_weights(spec, q, verts)
    fk = forward_kinematics(spec, q)["bodies"]
    bind_inv = np.linalg.inv(fk)
    wf = weights[faces].mean(axis=1)
    face_part = wf.argmax(axis=1)
    face_part[forearm_v[faces].all(axis=1)] = len(BODY_NAMES)  # the forearm's own part
    sl = _sleeve(spec) if sleeve else None
    return RealisticHand(spec, verts, faces, weights, face_part, bind_inv, sl)


def _skin_weights(spec: HandSpec, q, verts):
    """(V, 16) weights and the (V,) forearm mask (module docstring, step 3)."""
    V = len(verts)
    weights = np.zeros((V, len(BODY_NAMES)))
    best = np.full(V, np.inf)
    owner = np.full(V, -1)
    params = np.zeros(V)
    chains = digit_chains(spec, q)
    for k, ch in enumerate(chains):
        P, R = ch["points"], ch["radii"]
        # nearest point on the polyline base..tip: distance, arc position, radius there
        seg_len = np.linalg.norm(np.diff(P, axis=0), axis=1)
        start = np.r_[0, np.cumsum(seg_len)]
        d_best = np.full(V, np.inf)
        t_best = np.zeros(V)
        r_best = np.zeros(V)
        for s in range(3):
            a, b = P[s], P[s + 1]
            ab = b - a
            u = np.clip((verts - a) @ ab / (ab @ ab), 0, 1)
            dist = np.linalg.norm(verts - (a + np.outer(u, ab)), axis=1)
            # before the base (u = 0 on segment 0) the arc position runs negative into the palm
            along = start[s] + u * seg_len[s]
            if s == 0:
                along = np.where(u == 0, (verts - a) @ (ab / seg_len[0]), along)
            better = dist < d_best
            d_best = np.where(better, dist, d_best)
            t_best = np.where(better, along, t_best)
            r_best = np.where(better, R[s] + u * (R[s + 1] - R[s]), r_best)
        mine = (d_best < DIGIT_REACH * r_best + 0.002) & (d_best / r_best < best) & (t_best > -R[0])
        best = np.where(mine, d_best / r_best, best)
        owner = np.where(mine, k, owner)
        params = np.where(mine, t_best, params)
        chains[k]["start"] = start
    weights[owner < 0, 0] = 1.0
    # the first web space: palm vertices around its cone follow the thumb's metacarpal in
    # proportion to how near the thumb they lie along the cone
    a, b, ra, rb = first_web(chains)
    ab = b - a
    u = np.clip((verts - a) @ ab / (ab @ ab), 0, 1)
    near = np.clip(1 - (np.linalg.norm(verts - (a + np.outer(u, ab)), axis=1) - (ra + u * (rb - ra))) / WEB_SKIN_REACH_M, 0, 1)
    w_thumb = np.where(owner < 0, (1 - u) * near, 0.0)
    weights[:, 0] -= w_thumb
    weights[:, next(c for c in chains if c["name"] == "thumb")["bones"][0]] += w_thumb
    for k, ch in enumerate(chains):
        sel = owner == k
        if not sel.any():
            continue
        t = params[sel]
        R, start, bones = ch["radii"], ch["start"], ch["bones"]
        chain = [0] + bones  # palm, segment 0, 1, 2
        w = np.zeros((sel.sum(), 4))
        # joint j between chain[j] and chain[j + 1] sits at arc position start[j]
        # the thumb's base (its carpometacarpal joint) lies inside the thenar: a wide blend spreads
        # the metacarpal's motion over the eminence instead of folding the skin at the joint
        base_half = (THUMB_BASE_BLEND if ch["name"] == "thumb" else 0.5) * R[0]
        joints = [(start[0], base_half), (start[1], 0.5 * R[1]), (start[2], 0.5 * R[2])]
        w[:, 0] = 1.0
        for j, (tj, hj) in enumerate(joints):
            f = np.clip((t - (tj - hj)) / (2 * hj), 0, 1)  # 0 before the joint's blend, 1 after
            w[:, j + 1] = w[:, j] * f
            w[:, j] *= 1 - f
        weights[np.ix_(np.flatnonzero(sel), chain)] = w
    forearm = (verts[:, 0] < -0.2 * spec.palm.length_m) & (owner < 0)
    return weights, forearm


def _sleeve(spec: HandSpec) -> dict:
    """A cloth tube over the forearm from SLEEVE_START_M behind the wrist (rigid with the palm)."""
    a, b = spec.palm.half_width_m, spec.palm.half_thickness_m
    n_ring, n_len = 48, 12
    x = np.linspace(-SLEEVE_START_M - 0.2 * spec.palm.length_m, -FOREARM_LENGTH_M - 0.03, n_len)
    t = 2 * np.pi * np.arange(n_ring) / n_ring
    ry = 0.9 * a + 0.05 * a * np.linspace(0, 1, n_len)[:, None]
    rz = ry * (b / a) / 0.7 * 1.02
    verts = np.stack([np.broadcast_to(x[:, None], (n_len, n_ring)), ry * np.cos(t), rz * np.sin(t)], -1).reshape(-1, 3)
    faces = []
    for i in range(n_len - 1):
        for j in range(n_ring):
            a0, a1 = i * n_ring + j, i * n_ring + (j + 1) % n_ring
            b0, b1 = a0 + n_ring, a1 + n_ring
            # wound counter-clockwise seen from outside (the rings run towards -x): the renderer culls
            # back faces, and the other winding showed only the tube's inside, behind the forearm
            faces += [(a0, b1, a1), (a0, b0, b1)]
    return {"vertices": verts, "faces": np.array(faces)}


def vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (unit)."""
    fn = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    idx = faces.ravel()
    vn = np.stack([np.bincount(idx, weights=np.repeat(fn[:, c], 3), minlength=len(verts)) for c in range(3)], axis=1)
    return vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)


def skin_rgb(spec: HandSpec) -> tuple:
    return tuple(spec.skin_rgb)


def nail_rgb(spec: HandSpec) -> tuple:
    """Nails: the skin tone pinker (the nail bed shows through the plate) and a little darker: a
    nail faces the lights squarely and would otherwise render white."""
    s = np.asarray(spec.skin_rgb)
    return tuple(float(v) for v in 0.9 * (0.8 * s + 0.2 * np.array([0.92, 0.72, 0.72])))


def surface_departure(spec: HandSpec, hand: RealisticHand) -> dict:
    """How far the realistic surface lies from the model's (the union of the spec's spheres and
    round cones and the palm): over the realistic mesh's vertices outside the forearm, the
    largest distance inside the model and outside it, m."""
    q = mesh_pose_angles(spec)
    v = hand.vertices[~(hand.vertices[:, 0] < -0.2 * spec.palm.length_m)]
    model = _model_sdf(spec, v, q)
    return {"max_outside_m": float(max(model.max(), 0.0)), "max_inside_m": float(max(-model.min(), 0.0))}


def _model_sdf(spec: HandSpec, p, q):
    """Signed distance to the model hand (sphere-swept digit cones, elliptic-cylinder palm with
    ellipsoid caps), hand frame."""
    pl = spec.palm
    L, a, b, c = pl.length_m, pl.half_width_m, pl.half_thickness_m, pl.cap_length_m
    # the palm: elliptic cylinder 0..L closed by half-ellipsoids (approximate distance)
    e = np.linalg.norm(p[:, 1:] / [a, b], axis=1)
    cyl = np.maximum((e - 1) * min(a, b), np.maximum(-p[:, 0], p[:, 0] - L))
    caps = np.minimum(_ellipsoid(p, np.zeros(3), np.eye(3), np.array([c, a, b])),
                      _ellipsoid(p, np.array([L, 0, 0]), np.eye(3), np.array([c, a, b])))
    d = np.minimum(cyl, caps)
    for ch in digit_chains(spec, q):
        P = ch["points"]
        R = ch["radii"] / DIGIT_RADIUS_SCALE
        for s in range(3):
            d = np.minimum(d, _round_cone(p, P[s], P[s + 1], R[s], R[s + 1]))
    return d


# --------------------------------------------------------------------------- the scene's side

_CACHE: dict = {}


#: Part of the disk cache's key: raise it whenever the shape, the meshing or the skinning changes.
CACHE_VERSION = 3  # 3: the sleeve's faces wound outwards


def cache_dir() -> Path:
    """Where meshed hands are kept between runs: ``GRASP_TESTBED_CACHE`` or ~/.cache/grasp-testbed."""
    return Path(os.environ.get("GRASP_TESTBED_CACHE") or Path.home() / ".cache" / "grasp-testbed")


def _cache_key(spec: HandSpec, sleeve: bool) -> str:
    consts = (CACHE_VERSION, VOXEL_M, PALM_BLEND_M, WEB_BLEND_M, DIGIT_RADIUS_SCALE, DIGIT_REACH, FOREARM_LENGTH_M,
              SLEEVE_START_M, THUMB_BASE_BLEND, WEB_RADII, WEB_SKIN_REACH_M, sorted((k, tuple(v)) for k, v in MESH_POSE.items()), sleeve)
    spec = dataclasses.replace(spec, source="")  # where the spec file lies does not shape the hand
    return hashlib.sha256(repr((dataclasses.astuple(spec), consts)).encode()).hexdigest()[:24]


def realistic_hand_for(spec: HandSpec, sleeve: bool) -> RealisticHand:
    """:func:`build_realistic_hand`, once per participant: kept in this process and on disk
    (:func:`cache_dir`, keyed by the spec and every constant of the shape), so a set of many
    sequences meshes each participant once. A cache file that cannot be read is rebuilt."""
    key = _cache_key(spec, sleeve)
    if key in _CACHE:
        return _CACHE[key]
    path = cache_dir() / f"hand_{key}.npz"
    hand = None
    try:
        with np.load(path) as z:
            sl = {"vertices": z["sleeve_vertices"], "faces": z["sleeve_faces"]} if "sleeve_vertices" in z else None
            hand = RealisticHand(spec, z["vertices"], z["faces"], z["weights"], z["face_part"], z["bind_inv"], sl)
    except (OSError, KeyError, ValueError):
        hand = None
    if hand is None:
        hand = build_realistic_hand(spec, sleeve=sleeve)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
            extra = {"sleeve_vertices": hand.sleeve["vertices"], "sleeve_faces": hand.sleeve["faces"]} if hand.sleeve else {}
            with open(tmp, "wb") as f:
                np.savez(f, vertices=hand.vertices, faces=hand.faces, weights=hand.weights, face_part=hand.face_part,
                         bind_inv=hand.bind_inv, **extra)
            os.replace(tmp, path)
        except OSError:  # a read-only home: no cache, the same hand
            pass
    _CACHE[key] = hand
    return hand


@dataclass
class SkinLayout:
    """What :func:`attach_skin` added to the MjSpec: per mesh its name, the template vertex
    indices it takes (or ``None`` for the rigid sleeve) and its faces."""

    hand: RealisticHand
    meshes: list  # (mesh name, geom name, vertex index array or None, faces (local))


def attach_skin(mjspec, hand_spec: HandSpec, parts: dict, *, prefix: str = "hand/", sleeve_rgb=None) -> SkinLayout:
    """Add the realistic hand to an attached hand in ``mjspec``: one visual mesh geom per part
    on the palm body (the vertices are rewritten every frame by :class:`SkinUpdater`), nails on
    the distal segments, the sleeve; the model's own geoms move to geom group 3, which the
    renderers do not draw. Registers the skin geoms in ``parts`` by name."""
    import mujoco

    hand = realistic_hand_for(hand_spec, sleeve_rgb is not None)
    palm = mjspec.body(prefix + "palm")
    for g in mjspec.geoms:  # the model hand stays for the physics, out of sight
        if g.name.startswith(prefix) and g.parent.name.startswith(prefix):
            g.group = 3
    from .skin_texture import SkinTexture, TEXELS_ACROSS, TEXELS_ALONG

    key = ("texture", _cache_key(hand_spec, sleeve_rgb is not None))
    if key not in _CACHE:  # once per participant and process (0.17 s)
        _CACHE[key] = SkinTexture(hand, digit_chains(hand_spec, mesh_pose_angles(hand_spec)))
    skin = _CACHE[key]
    tex = mjspec.add_texture()
    tex.name, tex.type = f"{prefix}skin_tex", mujoco.mjtTexture.mjTEXTURE_2D
    tex.width, tex.height, tex.nchannel = 2 * TEXELS_ACROSS, TEXELS_ALONG, 3
    tex.data = skin.image.tobytes()
    mat = mjspec.add_material()
    mat.name, mat.rgba, mat.texuniform, mat.texrepeat = f"{prefix}skin_mat", [1, 1, 1, 1], False, [1, 1]
    mat.specular, mat.shininess = 0.25, 0.3
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    meshes = []
    for k, part in enumerate(PART_NAMES):
        faces = hand.faces[hand.face_part == k]
        if not len(faces):
            continue
        used, local = np.unique(faces, return_inverse=True)
        local = local.reshape(-1, 3)
        mesh_name, geom_name = f"{prefix}skin_{part.split('/', 1)[1]}", f"{prefix}skin_{part.split('/', 1)[1]}"
        sub = hand.vertices[used]
        _add_mesh_geom(mjspec, palm, mesh_name, geom_name, sub, local, [1, 1, 1, 1], material=mat.name,
                       texcoords=skin.texcoords(sub), face_texcoords=skin.face_texcoords(sub, local))
        parts.setdefault(part, []).append(geom_name)
        meshes.append((mesh_name, geom_name, used, local))
    if hand.sleeve is not None:
        name = f"{prefix}sleeve"
        _add_mesh_geom(mjspec, palm, name, name, hand.sleeve["vertices"], hand.sleeve["faces"], [*sleeve_rgb, 1.0])
        parts.setdefault("hand/sleeve", []).append(name)
        meshes.append((name, name, None, hand.sleeve["faces"]))
    nail = [*nail_rgb(hand_spec), 1.0]
    nail_mat = mjspec.add_material()  # a soft sheen: the default specular makes white blobs of them
    nail_mat.name, nail_mat.rgba, nail_mat.specular, nail_mat.shininess = f"{prefix}nail_mat", nail, 0.05, 0.2
    for d in hand_spec.digits:
        body = mjspec.body(f"{prefix}{d.name}_2")
        r, L = d.radii_m[3] * DIGIT_RADIUS_SCALE, d.lengths_m[2]
        g = body.add_geom()
        g.name, g.type = f"{prefix}{d.name}_nail", mujoco.mjtGeom.mjGEOM_ELLIPSOID
        g.size = [0.7 * r, 0.62 * r, 0.16 * r]
        g.pos = [L - 0.35 * r, 0.0, 0.86 * r]
        g.material = nail_mat.name
        g.rgba, g.contype, g.conaffinity, g.group, g.density = nail, 0, 0, 1, 0.0
    return SkinLayout(hand, meshes)


def _add_mesh_geom(mjspec, body, mesh_name, geom_name, verts, faces, rgba, *, material=None, texcoords=None,
                   face_texcoords=None):
    import mujoco

    m = mjspec.add_mesh()
    m.name = mesh_name
    m.uservert = np.asarray(verts, np.float32).ravel().tolist()
    m.userface = np.asarray(faces, np.int32).ravel().tolist()
    if texcoords is not None:
        m.usertexcoord = np.asarray(texcoords, np.float32).ravel().tolist()
        m.userfacetexcoord = np.asarray(face_texcoords, np.int32).ravel().tolist()
    m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    g = body.add_geom()
    g.name, g.type, g.meshname = geom_name, mujoco.mjtGeom.mjGEOM_MESH, mesh_name
    if material is not None:
        g.material = material
    g.rgba, g.contype, g.conaffinity, g.group, g.density = list(rgba), 0, 0, 1, 0.0


class SkinUpdater:
    """After the compile: moves the skin meshes to the hand's pose of the moment. ``update(data)``
    rewrites the meshes' vertices and normals in the model (once per simulated time) and returns
    the ids of the meshes that move, whose GPU copies a renderer must upload again
    (:func:`mujoco.mjr_uploadMesh`) when it has not done so for this time."""

    def __init__(self, model, layout: SkinLayout, prefix: str = "hand/"):
        import mujoco

        self.model, self.layout = model, layout
        self.palm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, prefix + "palm")
        self.bones = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, prefix + b) for b in BODY_NAMES])
        self.items = []
        for mesh_name, geom_name, used, faces in layout.meshes:
            mid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MESH, mesh_name)
            gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, geom_name)
            n = int(model.mesh_vertnum[mid])
            if used is not None and n != len(used):
                raise RuntimeError(f"mesh {mesh_name}: MuJoCo kept {n} of {len(used)} vertices")
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, model.geom_quat[gid])
            self.items.append((mid, used, faces, model.geom_pos[gid].copy(), R.reshape(3, 3), n))
        self.mesh_ids = [it[0] for it in self.items]
        self.mesh_ids_moving = [it[0] for it in self.items if it[1] is not None]
        self._time = None

    def update(self, data) -> list:
        if self._time == data.time:  # already posed for this instant (another camera, another renderer)
            return self.mesh_ids_moving
        self._time = data.time
        m = self.model
        Rp, pp = data.xmat[self.palm].reshape(3, 3), data.xpos[self.palm]
        T = np.zeros((len(self.bones), 4, 4))
        T[:, 3, 3] = 1
        T[:, :3, :3] = np.einsum("ji,bjk->bik", Rp, data.xmat[self.bones].reshape(-1, 3, 3))
        T[:, :3, 3] = (data.xpos[self.bones] - pp) @ Rp
        hand = self.layout.hand
        verts = hand.deform(T)  # palm frame
        normals = vertex_normals(verts, hand.faces)  # over the whole surface: no seams between parts
        for mid, used, faces, gpos, gR, n in self.items:
            if used is None:  # the sleeve moves with the palm: nothing to do
                continue
            adr = m.mesh_vertadr[mid]
            m.mesh_vert[adr:adr + n] = (verts[used] - gpos) @ gR  # the geom's (the mesh's) frame
            if m.mesh_normalnum[mid] == n:
                nadr = m.mesh_normaladr[mid]
                m.mesh_normal[nadr:nadr + n] = normals[used] @ gR
        return self.mesh_ids_moving
