"""Scores of a whole-body tracker against the 16 points of the mass-spring model ([FHD09],
:data:`models.humanoid.spec.MASS_SPRING_POINTS`), pure functions of the estimates and the truth.

Which frames count: from the first frame with an estimate on (the frames before are the
tracker's initialisation, reported as ``body_init_frame`` and its time); a lost frame after it
counts as a failure of every point (every limb is lost in it).

- **3D**: the mean Euclidean error of the 16 points (mm), per point and overall.
- **Lateral and depth**: each error vector in the frame of the sequence's first camera at that
  frame (z along its optical axis): depth is ``|dz|``, lateral ``|(dx, dy)|``; the means of
  each, their ratio, and ``body_depth_share``, the share of the summed squared error that is in
  depth (the ICRA paper: "most of the error is in the depth direction").
- **2D**: the mean image error in px in the first camera (the estimate's own 2D points where it
  gives them, else its 3D points projected through that camera), of the points inside the image.
- **Lost limbs**: a limb (arm or leg) is off in a frame when the 2D error of its end point
  (wrist or ankle) exceeds :data:`LIMB_LOST_PX`; it is *lost* when it is off for at least
  :data:`LIMB_LOST_FRAMES` frames in a row. ``body_limbs_lost`` counts the lost limbs,
  ``body_limb_off_share_<limb>`` is the share of frames each is off.
- **Knee bends**: each knee's flexion, 180 degrees less the hip-knee-ankle angle, from the
  estimate's points and from the truth's: the mean absolute difference, the largest true and
  estimated flexion, and their correlation over the scored frames (the ICRA paper: "knee bends
  are detected"; a detected bend follows the true one, correlation near 1).
"""

from __future__ import annotations

import numpy as np

#: A limb's end point further than this in the image is off the limb: 30 px is 14 cm at 2.5 m
#: with the robot head's lens, about four forearm widths.
LIMB_LOST_PX = 30.0
#: Off for this many frames in a row (0.5 s at 30 fps): lost, not a moment's lag.
LIMB_LOST_FRAMES = 15
LIMB_ENDS = {"arm_left": "wrist_left", "arm_right": "wrist_right", "leg_left": "ankle_left", "leg_right": "ankle_right"}


def body_scores(estimates: list, truth: dict, points: list[str], camera: str, project) -> dict:
    """Scores (module docstring), flat numbers for the study's tables.

    Args:
        estimates: per frame of the results (in order), None (lost) or a dict with
            ``keypoints_3d_m`` and optionally ``keypoints_2d_px``.
        truth: arrays over the same frames: ``world`` (F, 16, 3) m, ``uv`` (F, 16, 2) px and
            ``in_image`` (F, 16) of the first camera, ``cam_from_world`` (F, 4, 4) of it.
        points: the sequence's names of the 16 points (``person/head``, ...), in
            MASS_SPRING_POINTS order.
        camera: the first camera's name; ``project(f, X (16, 3)) -> (16, 2)`` its projection at
            frame f.
    """
    first = next((f for f, e in enumerate(estimates) if e is not None and e.get("keypoints_3d_m")), None)
    short = [p.split("/")[-1] for p in points]
    if first is None:
        return {"body_init_frame": None, "body_frames_scored": 0}
    F = len(estimates) - first
    err3 = np.full((F, len(points)), np.inf)
    lat = np.full((F, len(points)), np.nan)
    dep = np.full((F, len(points)), np.nan)
    err2 = np.full((F, len(points)), np.inf)
    for k, est in enumerate(estimates[first:]):
        f = first + k
        if est is None:
            continue
        pts = est.get("keypoints_3d_m") or {}
        if not all(p in pts for p in points):
            continue
        X = np.array([pts[p] for p in points], float)
        d = X - truth["world"][f]
        err3[k] = 1000 * np.linalg.norm(d, axis=1)
        dc = d @ truth["cam_from_world"][f][:3, :3].T
        lat[k] = 1000 * np.hypot(dc[:, 0], dc[:, 1])
        dep[k] = 1000 * np.abs(dc[:, 2])
        given = (est.get("keypoints_2d_px") or {}).get(camera) or {}
        uv = np.array([given[p] if p in given else [np.nan, np.nan] for p in points], float)
        missing = ~np.isfinite(uv).all(1)
        if missing.any():
            uv[missing] = project(f, X)[missing]
        e2 = np.linalg.norm(uv - truth["uv"][f], axis=1)
        err2[k] = np.where(np.isfinite(e2), e2, np.inf)
    inside = truth["in_image"][first:]
    ok = np.isfinite(err3).all(1)
    out = {"body_init_frame": int(first), "body_frames_scored": int(F), "body_frames_lost": int((~ok).sum())}
    out["body_error3d_mean_mm"] = float(err3[ok].mean()) if ok.any() else None
    out["body_lateral_mean_mm"] = float(np.nanmean(lat[ok])) if ok.any() else None
    out["body_depth_mean_mm"] = float(np.nanmean(dep[ok])) if ok.any() else None
    if ok.any():
        out["body_depth_lateral_ratio"] = float(np.nanmean(dep[ok]) / max(np.nanmean(lat[ok]), 1e-9))
        out["body_depth_share"] = float(np.nansum(dep[ok] ** 2) / max(np.nansum(dep[ok] ** 2 + lat[ok] ** 2), 1e-9))
    e2_in = np.where(inside, err2, np.nan)
    out["body_error2d_mean_px"] = float(np.nanmean(np.where(np.isfinite(e2_in), e2_in, np.nan)[ok])) if ok.any() else None
    for j, name in enumerate(short):
        out[f"body_error3d_{name}_mm"] = float(err3[ok, j].mean()) if ok.any() else None
        out[f"body_depth_{name}_mm"] = float(np.nanmean(dep[ok, j])) if ok.any() else None
    for side in ("left", "right"):
        j = [short.index(f"{n}_{side}") for n in ("hip", "knee", "ankle")]
        est_pts = np.full((F, 3, 3), np.nan)
        for k, est in enumerate(estimates[first:]):
            pts = (est or {}).get("keypoints_3d_m") or {}
            if ok[k]:
                est_pts[k] = [pts[points[i]] for i in j]
        fe, ft = _flexion(est_pts), _flexion(truth["world"][first:][:, j])
        good = np.isfinite(fe)
        out[f"body_knee_flexion_error_{side}_deg"] = float(np.abs(fe - ft)[good].mean()) if good.any() else None
        out[f"body_knee_flexion_true_max_{side}_deg"] = float(ft.max())
        out[f"body_knee_flexion_est_max_{side}_deg"] = float(fe[good].max()) if good.any() else None
        if good.sum() > 2 and ft[good].std() > 1.0 and fe[good].std() > 0:
            out[f"body_knee_flexion_corr_{side}"] = float(np.corrcoef(fe[good], ft[good])[0, 1])
    lost = 0
    for limb, end in LIMB_ENDS.items():
        j = short.index(end)
        off = ~(err2[:, j] <= LIMB_LOST_PX)  # inf (lost frame) or beyond the threshold
        off &= inside[:, j] | ~np.isfinite(err2[:, j])  # an end point outside the image is not judged
        run = best = 0
        for o in off:
            run = run + 1 if o else 0
            best = max(best, run)
        out[f"body_limb_off_share_{limb}"] = float(off.mean())
        out[f"body_limb_longest_off_{limb}"] = int(best)
        lost += best >= LIMB_LOST_FRAMES
    out["body_limbs_lost"] = int(lost)
    return out


def _flexion(pts) -> np.ndarray:
    """(F,) flexion in degrees (180 less the angle at the middle point) of (F, 3, 3) point triples."""
    a, b = pts[:, 0] - pts[:, 1], pts[:, 2] - pts[:, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        c = (a * b).sum(-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return 180.0 - np.degrees(np.arccos(np.clip(c, -1, 1)))
