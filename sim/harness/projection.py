"""How far the tracker's quadric hand is from the rendered hand: ``grasp-testbed validate-projection``.

The tracker's model (:mod:`trackers.hand.outline`) is projected at the ground-truth pose
and compared with the renderer's own buffers of the same view (segmentation and depth):

- **contour distance** of every valid, visible sample of body B: the distance along its
  normal to where the rendered mask of part B changes, or, where none is found, of B with
  its neighbours in the kinematic chain (where a cone meets the sphere tangent to it the
  two surfaces coincide and the renderer's depth test shows either part), found as the 0.5 crossing of the
  bilinearly interpolated mask within :data:`SEARCH_PX`, so the boundary is located between
  pixel centres (a rasterised edge is known only to +-0.5 px: a perfect model scores a mean
  near 0.25 px). No crossing within the search counts as :data:`SEARCH_PX`.
- **visibility agreement** for the valid samples farther than :data:`EDGE_CLEAR_PX` from
  every occluding edge: every other primitive's outline, the rims where cones and the
  palm's cylinder are cut off (a joint sphere's outline disappears under the cone tangent
  to it at that cone's rim), and the points where an outline passes from visible to
  hidden (where an edge crosses it, such as the curve along which a finger's base enters
  the palm). A misplaced transition still counts against the model beyond those 2 px. Just inside the
  outline (against the normal) the renderer shows the sample's
  own surface, or something in front of it (the nearest pixel centre inwards whose ray meets
  that primitive, :data:`INSIDE_STEPS_PX`): it says *visible* when that pixel shows part B
  no nearer than the sample's own primitive is along that pixel's ray (the primitive alone,
  cast analytically) by more than :data:`DEPTH_TOL_M`, and *occluded* otherwise. Comparing
  with the primitive's own depth at the same pixel removes the surface's curvature from
  the test, and the depth is what tells a sample hidden inside its own body (a joint
  sphere's outline under the cone tangent to it) from a visible one: both show part B.
- **silhouette IoU** of the model's filled mask with the rendered hand (all hand parts).

Lens: the renderer draws a distortion-free camera and warps its images through the lens,
with nearest-neighbour part images; the model projects through the same lens analytically.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from trackers.geometry import quadric as qd
from models.camera import Camera
from trackers.observation.edges import bilinear
from trackers.hand.outline import hand_outline, silhouette_mask

SEARCH_PX = 4.0
EDGE_CLEAR_PX = 2.0
INSIDE_STEPS_PX = (0.5, 0.75, 1.0, 1.25, 1.5)
DEPTH_TOL_M = 0.0003


@dataclass
class ViewScore:
    distances_px: np.ndarray  # (n,) visible samples' distance to the rendered part boundary
    vis_agree: np.ndarray  # (m,) bool, samples clear of other outlines: flag == rendered
    iou: float
    outline: object  # trackers.hand.outline.Outline (one pose)
    mask: np.ndarray  # (H, W) the model's filled silhouette
    judged: np.ndarray = None  # (m,) sample indices of vis_agree
    rendered_visible: np.ndarray = None  # (m,) the renderer's verdict for them


def boundary_distance(mask: np.ndarray, uv: np.ndarray, normal: np.ndarray, *, search: float = SEARCH_PX) -> np.ndarray:
    """Distance (n,) from points ``uv`` (n, 2) along their normals (n, 2) to the nearest 0.5
    crossing of the bilinearly interpolated ``mask``; ``search`` where there is none."""
    m = mask.astype(float)
    s = np.arange(-search, search + 1e-9, 0.05)
    pts = uv[:, None, :] + s[None, :, None] * normal[:, None, :]
    val = bilinear(m, pts[..., 0], pts[..., 1]) - 0.5
    cross = np.signbit(val[:, :-1]) != np.signbit(val[:, 1:])
    # sub-step position of each crossing, then the one nearest s = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = val[:, :-1] / (val[:, :-1] - val[:, 1:])
    pos = s[:-1][None, :] + frac * 0.05
    dist = np.where(cross, np.abs(pos), np.inf).min(axis=1)
    return np.minimum(dist, search)


def _chain_neighbours(b: int) -> tuple:
    """Body ``b`` and the bodies it touches in the kinematic chain (BODY_NAMES order: the
    palm, then three segments per digit)."""
    if b == 0:
        return (0,) + tuple(1 + 3 * k for k in range(5))
    k, s = divmod(b - 1, 3)
    return (b, 0 if s == 0 else b - 1) + ((b + 1,) if s < 2 else ())


def _densified_outlines(model, o, step_px: float):
    """Every primitive's outline as a polyline through its consecutive valid samples (closed
    for ellipses; the two lines of a cone apart), resampled every ``step_px``: the curves
    the samples stand for, to measure distances to them rather than to the samples. Also
    returned, with owner -1: the points where the outline passes from visible to hidden
    (halfway between the two samples), which is where an occluding edge crosses it."""
    uv, valid, vis = o.uv_px[0], o.valid[0], o.visible[0]
    out, own = [], []
    start = 0
    for m, pr in enumerate(model.primitives):
        closed = pr.kind in ("sphere", "ellipsoid")
        runs = [np.arange(start, start + pr.samples)] if closed else [
            np.arange(start, start + pr.samples), np.arange(start + pr.samples, start + 2 * pr.samples)]
        start += pr.samples * (1 if closed else 2)
        for r in runs:
            a, b = (r, np.roll(r, -1)) if closed else (r[:-1], r[1:])
            ok = valid[a] & valid[b]
            for i, j in zip(a[ok], b[ok]):
                n = max(1, int(np.ceil(np.linalg.norm(uv[j] - uv[i]) / step_px)))
                out.append(uv[i] + (uv[j] - uv[i]) * (np.arange(n + 1)[:, None] / n))
                own.append(np.full(n + 1, m))
            turn = ok & (vis[a] != vis[b])
            if turn.any():
                out.append((uv[a[turn]] + uv[b[turn]]) / 2)
                own.append(np.full(int(turn.sum()), -1))
    return out, own


def _rims(model, camera, angles_rad, world_from_hand, step_px: float):
    """The truncation rims of cones and cylinders in the image, resampled every ``step_px``."""
    bodies = model.body_poses(angles_rad, world_from_hand)[0]
    f = float(camera.K[0, 0])
    out, own = [], []
    for m, pr in enumerate(model.primitives):
        if pr.rim_radii_m is None:
            continue
        for (x, _, _), (ry, rz) in zip(pr.axis_m, pr.rim_radii_m):
            n = max(16, int(np.ceil(2 * np.pi * max(ry, rz) * f / 0.2 / step_px)))
            t = 2 * np.pi * np.arange(n) / n
            P = np.stack([np.full(n, x), ry * np.cos(t), rz * np.sin(t), np.ones(n)], 1)
            Xw = (bodies[pr.body] @ P.T).T[:, :3]
            uv, _ = camera.project(Xw)
            ok = np.isfinite(uv).all(1)
            out.append(uv[ok])
            own.append(np.full(ok.sum(), m))
    return out, own


def score_view(model, camera: Camera, angles_rad, *, world_from_hand, parts: np.ndarray, depth: np.ndarray,
               body_part_ids) -> ViewScore:
    """Compare the model at one pose with one rendered view. ``parts``/``depth``: the
    renderer's part ids and metric depth (0: nothing); ``body_part_ids`` (16,): the part id
    of each hand body in ``parts``."""
    o = hand_outline(model, camera, angles_rad, world_from_hand=world_from_hand)
    body_part_ids = np.asarray(body_part_ids)
    uv, n, valid, vis = o.uv_px[0], o.normal_px[0], o.valid[0], o.visible[0]
    part_of = body_part_ids[o.body]
    dists = []
    for b in np.unique(o.body):
        sel = vis & (o.body == b)
        if sel.any():
            d1 = boundary_distance(parts == body_part_ids[b], uv[sel], n[sel])
            miss = d1 >= SEARCH_PX
            if miss.any():
                near = body_part_ids[list(_chain_neighbours(b))]
                d1[miss] = boundary_distance(np.isin(parts, near), uv[sel][miss], n[sel][miss])
            dists.append(d1)
    dists = np.concatenate(dists) if dists else np.zeros(0)
    # visibility, away from other primitives' outlines
    clear = valid.copy()
    pts, owner = _densified_outlines(model, o, 0.5)
    rp_, ro_ = _rims(model, camera, angles_rad, world_from_hand, 0.5)
    pts, owner = pts + rp_, owner + ro_
    if pts:
        pts, owner = np.concatenate(pts), np.concatenate(owner)
        tree = cKDTree(pts)
        idx = np.flatnonzero(valid)
        for j, near in zip(idx, tree.query_ball_point(uv[idx], EDGE_CLEAR_PX)):
            if np.any(owner[near] != o.primitive[j]):
                clear[j] = False
    h, w = parts.shape
    sel = np.flatnonzero(clear)
    # the pixel nearest inside the outline that the sample's own primitive covers (its ray
    # meets the primitive), searched inwards along the normal
    Q, planes, _ = model.placed(camera.cam_from_world @ model.body_poses(angles_rad, world_from_hand))
    prim = o.primitive[sel]
    p_in = np.zeros((len(sel), 2), int)
    z_own = np.full(len(sel), np.inf)
    for off in INSIDE_STEPS_PX:
        todo = ~np.isfinite(z_own)
        if not todo.any():
            break
        p = np.rint(uv[sel[todo]] - off * n[sel[todo]]).astype(int)
        p[:, 0], p[:, 1] = np.clip(p[:, 0], 0, w - 1), np.clip(p[:, 1], 0, h - 1)
        x_in = camera.rays_from_pixels(p.astype(float))
        d = np.concatenate([x_in, np.ones((len(p), 1))], 1)
        z = qd.ray_entry(Q[0, prim[todo]], planes[0, prim[todo]], np.zeros(3), direction=d)
        p_in[todo], z_own[todo] = p, z
    judged = np.isfinite(z_own)
    rp = parts[p_in[:, 1], p_in[:, 0]]
    rd = depth[p_in[:, 1], p_in[:, 0]]
    rendered_visible = (rp == part_of[sel]) & (rd > z_own - DEPTH_TOL_M)
    agree = (rendered_visible == vis[sel])[judged]
    mask = silhouette_mask(model, camera, angles_rad, world_from_hand=world_from_hand, outline=o)
    hand = np.isin(parts, body_part_ids)
    union = (mask | hand).sum()
    iou = float((mask & hand).sum() / union) if union else 1.0
    return ViewScore(dists, agree, iou, o, mask, sel[judged], rendered_visible[judged])


def summarise(scores: list) -> dict:
    """Pooled figures over many views: contour distance mean / 95th percentile / share
    beyond 1 px, visibility agreement, IoU mean and minimum."""
    d = np.concatenate([s.distances_px for s in scores]) if scores else np.zeros(0)
    a = np.concatenate([s.vis_agree for s in scores]) if scores else np.zeros(0, bool)
    iou = np.array([s.iou for s in scores])
    return {"views": len(scores), "contour_samples": int(len(d)),
            "contour_mean_px": float(d.mean()) if len(d) else None,
            "contour_p95_px": float(np.percentile(d, 95)) if len(d) else None,
            "contour_beyond_1px": float((d > 1).mean()) if len(d) else None,
            "visibility_samples": int(len(a)), "visibility_agreement": float(a.mean()) if len(a) else None,
            "iou_mean": float(iou.mean()) if len(iou) else None, "iou_min": float(iou.min()) if len(iou) else None}


def overlay(rgb: np.ndarray, score: ViewScore) -> np.ndarray:
    """The rendered image with the model drawn on it: visible outline samples green,
    occluded ones red, the model silhouette's edge yellow."""
    import cv2

    img = rgb.copy()
    edge = score.mask ^ cv2.erode(score.mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    img[edge] = (255, 220, 0)
    o = score.outline
    for (u, v), ok, vis in zip(o.uv_px[0], o.valid[0], o.visible[0]):
        if ok:
            img[int(round(v)), int(round(u))] = (0, 255, 0) if vis else (255, 0, 0)
    return img


def check_sequence(path, out_dir=None, worst: int = 3, *, every: int = 1, progress=None, log=print,
                   spec=None, spec_note: str | None = None) -> Path:
    """Project the nominal quadric hand (or the hand of ``spec``, e.g. a shape calibration's,
    described by ``spec_note``) at the ground-truth pose of every ``every``-th frame
    of a hand sequence, in every camera; write ``report.json`` (pooled and per-frame
    figures) and overlays of the ``worst`` views (by mean contour distance) to ``out_dir``
    (default ``SEQUENCE_projection``). Returns the report's path."""
    import json

    import cv2

    from models.hand.kinematics import BODY_NAMES
    from trackers.hand.model import QuadricHand

    from ..dataset import DatasetError, Sequence
    from ..groundtruth import palm_pose

    seq = Sequence(path)
    gt = seq.groundtruth
    if "hand_joints_rad" not in gt:
        raise DatasetError(f"{path}: groundtruth.npz: no hand_joints_rad (not a hand sequence)")
    if "parts" not in seq.meta["images"] or "depth" not in seq.meta["images"]:
        raise DatasetError(f"{path}: meta.json: images: the check needs the part and depth images")
    appearance = seq.meta.get("scene_extras", {}).get("hand_appearance", {}).get("appearance", "model")
    if appearance != "model":
        log(f"{path}: the sequence renders the {appearance} hand, so the figures measure the model mismatch "
            "as well as the projection; generate with subject.hand_appearance=model to check the projection alone")
    out = Path(out_dir) if out_dir else Path(str(Path(path).resolve()) + "_projection")
    out.mkdir(parents=True, exist_ok=True)
    parts = list(gt["part_names"])
    body_ids = [parts.index(f"hand/{b}") for b in BODY_NAMES]
    model = QuadricHand(spec)
    frames = list(range(0, len(seq), max(1, every)))
    rows, scores, keep = [], [], []
    for n, i in enumerate(frames):
        W = palm_pose(gt, i)
        for c, name in enumerate(seq.camera_names):
            cam = seq.rig.cameras[c]
            if "camera_world_from_cam" in gt:
                cam = cam.with_pose(gt["camera_world_from_cam"][i, c])
            s = score_view(model, cam, gt["hand_joints_rad"][i], world_from_hand=W, parts=seq.frame(i, "parts").images[name],
                           depth=seq.frame(i, "depth").images[name], body_part_ids=body_ids)
            scores.append(s)
            one = summarise([s])
            rows.append({"frame": i, "camera": name, **{k: one[k] for k in (
                "contour_samples", "contour_mean_px", "contour_p95_px", "visibility_agreement", "iou_mean")}})
            keep.append((one["contour_mean_px"] if one["contour_mean_px"] is not None else -1.0, i, name, len(scores) - 1))
        if progress:
            progress(n + 1, len(frames))
    report = {"sequence": str(Path(path).resolve()), "hand_appearance": appearance,
              "model": spec_note or ("nominal hand (models/hand/hand_spec.yaml)" if spec is None else "a given spec"),
              "participant": int(gt["hand_participant"]), "frames_checked": len(frames),
              "summary": summarise(scores), "views": rows, "overlays": []}
    for _, i, name, k in sorted(keep, reverse=True)[:worst]:
        f = out / f"worst_{i:06d}_{name}.png"
        cv2.imwrite(str(f), overlay(seq.frame(i, "rgb").images[name], scores[k])[:, :, ::-1])
        report["overlays"].append(f.name)
    seq.close()
    rp = out / "report.json"
    rp.write_text(json.dumps(report, indent=1))
    s = report["summary"]
    log(f"participant {report['participant']}: contour distance mean {s['contour_mean_px']:.3f} px, 95th percentile "
        f"{s['contour_p95_px']:.3f} px; visibility agreement {100 * s['visibility_agreement']:.2f} %; silhouette IoU "
        f"mean {s['iou_mean']:.4f}, min {s['iou_min']:.4f} ({s['views']} views)")
    return rp
