"""Scores of a hand tracker as pure functions of (estimates, truth): no files, no sequence.

Per frame (:func:`hand_frame_errors`):
- palm error: distance of the estimated palm origin from the true one, mm;
- keypoint error: the 20 joint centres and tips of the estimated hand (its pose and angles
  through the nominal hand's kinematics) against the true keypoints, mean, mm;
- fingertip error: the same for the 5 tips alone (the tip spheres' centres), mean, mm;
- the same split by whether a camera sees the tip (:func:`tips_seen`): over the seen tips and
  over the hidden ones, where the truth gives the part pixel counts (a tip that no camera
  sees, behind the object or the hand's own palm, is one the images cannot place; the split
  tells a tracker's error from what the views leave open). Per frame the mean over that
  frame's tips of the kind; summaries the mean over the frames that have one, and the share
  of (frame, tip) pairs hidden;
- reprojection error: the same points projected by each camera, mean, px;
- joint-angle error: RMS over the 20 angles, degrees;
- NEES of the 6-D pose error (position, and the rotation vector of ``R_est^T R_true``)
  where the tracker gave a covariance, and the tracker's own NIS per degree of freedom
  where it gave one.

Summary (:func:`summarise`): means, the share of frames under 10 / 20 / 40 mm keypoint
error, the frames reported lost, and the frames *missed lost* (keypoint error above
:data:`LOST_MM` while the tracker claimed to track). Lost frames count as failures in the
shares. For a grasp, :func:`phase_summary` splits the errors by the trial's phases
(:func:`grasp_phase`).

Regression (:func:`compare`): each metric of a new summary against a baseline's, within a
per-metric tolerance (:data:`DEFAULT_TOLERANCES`, in the metric's units); worse beyond it is
a regression.
"""

from __future__ import annotations

import numpy as np

LOST_MM = 40.0
#: rows of the 5 tips among the 20 points of models.hand.kinematics.POINT_NAMES (base, joint1, joint2, tip per digit)
TIP_INDEX = np.arange(3, 20, 4)
SHARES_MM = (10.0, 20.0, 40.0)
#: A tip counts as seen in a frame when its distal segment (part ``hand/<digit>_2``) covers at
#: least this share of the most pixels that segment covers in any frame and camera of the
#: sequence, in at least one camera. Relative, so that it holds at any image size and distance;
#: a fifth keeps a segment seen end-on or cut by an edge (half its area or more is typical) and
#: drops the sliver at a silhouette's rim that holds no position (at the grasp-lab rig a fully
#: visible distal segment covers 100-300 px: a fifth is 20-60 px, a strip 2-3 px wide).
TIP_SEEN_SHARE = 0.2
DIGIT_NAMES = ("thumb", "index", "middle", "ring", "little")
#: metric -> (direction: +1 lower is better / -1 higher is better, tolerance), hand trackers
DEFAULT_TOLERANCES = {"palm_error_mean_mm": (1, 2.0), "keypoint_error_mean_mm": (1, 2.0),
                      "reprojection_error_mean_px": (1, 1.0), "share_under_10mm": (-1, 0.05),
                      "share_under_20mm": (-1, 0.05), "share_under_40mm": (-1, 0.02), "lost_frames": (1, 0),
                      "missed_lost_frames": (1, 0)}
#: the same for blob trackers (the identity and detection scores of blob_metrics)
BLOB_TOLERANCES = {"mota": (-1, 0.02), "idf1": (-1, 0.02), "hota": (-1, 0.02), "id_switches": (1, 0),
                   "pixel_identity_share": (-1, 0.02), "pixel_identity_share_merged": (-1, 0.05)}
#: the same for keypoint trackers and detectors (keypoint_metrics)
KEYPOINT_TOLERANCES = {"mpjpe_mm": (1, 2.0), "pck3d_20mm": (-1, 0.05), "pck3d_auc_20_50mm": (-1, 0.05),
                       "error2d_mean_px": (1, 1.0), "pck2d_10px": (-1, 0.05), "pck2d_auc_0_30px": (-1, 0.05),
                       "lost_frames": (1, 0),
                       # whole-body trackers (body_metrics): 1 px, 5 mm (a twentieth of the goal), no new lost limb
                       "body_error2d_mean_px": (1, 1.0), "body_error3d_mean_mm": (1, 5.0), "body_limbs_lost": (1, 0)}
#: the same for boxes of a MOTChallenge file (blob_metrics.box_scores)
BOX_TOLERANCES = {"mota": (-1, 0.02), "idf1": (-1, 0.02), "id_switches": (1, 0), "recall": (-1, 0.02),
                  "precision": (-1, 0.02)}
TOLERANCES = {"hand": DEFAULT_TOLERANCES, "blobs": BLOB_TOLERANCES, "keypoints": KEYPOINT_TOLERANCES,
              "boxes": BOX_TOLERANCES}
#: What a score and its baseline must share to be compared.
PROVENANCE = ("kind", "tracker", "scenario_sha256")


def consistency(values, dofs, *, correlated: bool = False) -> tuple[float | None, str | None, list | None]:
    """(mean per degree of freedom, verdict, [low, high] the interval) of chi-square statistics (NEES or NIS) with their
    degrees of freedom: ``consistent`` when the mean lies inside the two-sided 95 % interval of
    the mean of chi-square variables of those degrees of freedom, ``overconfident`` above it
    (the filter's covariance is too small for its errors), ``underconfident`` below it; (None,
    None, None) without any.

    ``correlated`` (the NEES): the values are one run's consecutive frames, whose estimation
    errors are correlated in time even under a consistent filter, and the interval is widened
    by the series' integrated autocorrelation
    (:func:`trackers.filters.consistency.time_average_bounds`). Without it (the NIS: a
    consistent filter's innovations are white) the frames count as independent. Frames without
    a value (lost, no covariance) are left out of the series, which joins its pieces."""
    from trackers.filters.consistency import time_average_bounds

    v = [(x, d) for x, d in zip(values, dofs) if x is not None and d and np.isfinite(x)]
    if not v:
        return None, None, None
    x, d = np.array([a for a, _ in v], float), np.array([b for _, b in v], float)
    lo, hi, _ = time_average_bounds(x, d, correlated=correlated)
    mean = float(x.sum() / d.sum())
    verdict = "overconfident" if mean > hi else "underconfident" if mean < lo else "consistent"
    return mean, verdict, [float(lo), float(hi)]


def _consistency_fields(name: str, values, dof: int) -> dict:
    """A NEES's verdict and interval for the summary (:func:`consistency`, one run's frames:
    correlated): ``NAME_consistency`` and ``NAME_interval`` ([low, high] of the mean per degree
    of freedom times ``dof``, on the scale of ``NAME_mean``; null without values)."""
    _, verdict, iv = consistency(values, [dof] * len(values), correlated=True)
    return {f"{name}_consistency": verdict, f"{name}_interval": None if iv is None else [dof * iv[0], dof * iv[1]]}


def rotation_error(world_from_est, world_from_true) -> np.ndarray:
    """(3,) rotation vector of ``R_est^T R_true`` (the protocol's rotation error), rad."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(world_from_est[:3, :3].T @ world_from_true[:3, :3]).as_rotvec()


def reprojection_error_px(points_est, points_true, cameras) -> float:
    """Mean image distance, over cameras and points, of (N, 3) estimated world points from
    the true ones; points that a camera does not image (behind it, beyond its lens) are left
    out. NaN when no camera images any pair (or there is no camera)."""
    rep = [np.zeros(0)]
    for cam in cameras:
        a, _ = cam.project(points_est)
        b, _ = cam.project(points_true)
        ok = np.isfinite(a).all(1) & np.isfinite(b).all(1)
        rep.append(np.linalg.norm(a[ok] - b[ok], axis=1))
    rep = np.concatenate(rep)
    return float(rep.mean()) if len(rep) else float("nan")


def tips_seen(part_pixel_count, part_names, share: float = TIP_SEEN_SHARE) -> np.ndarray | None:
    """(T, 5) bool: whether some camera sees each tip's distal segment in each frame
    (:data:`TIP_SEEN_SHARE`), digits in :data:`DIGIT_NAMES` order; from the truth's
    ``part_pixel_count`` (T, C, P) and ``part_names`` (P,). None when the parts lack a digit's
    distal segment (not a hand sequence)."""
    names = [str(n) for n in part_names]
    try:
        idx = [names.index(f"hand/{d}_2") for d in DIGIT_NAMES]
    except ValueError:
        return None
    px = np.asarray(part_pixel_count, float)[:, :, idx]  # (T, C, 5)
    most = px.max(axis=(0, 1))  # (5,) each segment's largest count over the sequence
    return (px >= share * np.maximum(most, 1.0)).any(axis=1) & (most > 0)


def hand_frame_errors(estimate: dict, truth: dict, cameras, *, spec) -> dict:
    """Errors of one frame's hand estimate.

    Args:
        estimate: ``world_from_hand`` (4, 4), ``joints_rad`` (20,), optional ``pose_cov``
            (6, 6), ``nis`` and ``nis_dof`` (as a results file holds them).
        truth: ``world_from_hand`` (4, 4), ``joints_rad`` (20,), ``points_m`` (20, 3) the
            true joint centres and tips in :data:`models.hand.kinematics.POINT_NAMES` order;
            optional ``tips_seen`` (5,) bool (:func:`tips_seen`), which adds
            ``fingertip_seen_error_mm`` and ``fingertip_hidden_error_mm`` (NaN where no tip is of
            the kind) and ``tips_seen`` (how many).
        cameras: the calibrated cameras the reprojection error is measured in.
        spec: the hand specification the estimate's angles are put through (the nominal hand).
    """
    from models.hand.kinematics import forward_kinematics
    from trackers.filters.consistency import nees

    W = np.asarray(estimate["world_from_hand"], float)
    q = np.asarray(estimate["joints_rad"], float)
    Wt = np.asarray(truth["world_from_hand"], float)
    pts = forward_kinematics(spec, q, W)["points"]
    true_pts = np.asarray(truth["points_m"], float)
    err = np.linalg.norm(pts - true_pts, axis=1)
    row = {"palm_error_mm": 1000 * float(np.linalg.norm(W[:3, 3] - Wt[:3, 3])),
           "keypoint_error_mm": 1000 * float(err.mean()),
           "fingertip_error_mm": 1000 * float(err[TIP_INDEX].mean()),
           "reprojection_error_px": reprojection_error_px(pts, true_pts, cameras),
           "joint_error_deg": float(np.degrees(np.sqrt(np.mean((q - np.asarray(truth["joints_rad"])) ** 2)))),
           "rotation_error_deg": float(np.degrees(np.linalg.norm(rotation_error(W, Wt))))}
    if truth.get("tips_seen") is not None:
        seen = np.asarray(truth["tips_seen"], bool)
        tip = err[TIP_INDEX]
        row["fingertip_seen_error_mm"] = 1000 * float(tip[seen].mean()) if seen.any() else float("nan")
        row["fingertip_hidden_error_mm"] = 1000 * float(tip[~seen].mean()) if not seen.all() else float("nan")
        row["tips_seen"] = int(seen.sum())
    if estimate.get("pose_cov") is not None:
        e = np.concatenate([Wt[:3, 3] - W[:3, 3], rotation_error(W, Wt)])
        P = np.asarray(estimate["pose_cov"], float)
        row["nees"] = float(nees(e, P))
        # the marginals: a total inside its interval can hide one block over and one under
        row["nees_position"] = float(nees(e[:3], P[:3, :3]))
        row["nees_rotation"] = float(nees(e[3:], P[3:, 3:]))
    if estimate.get("nis") is not None and estimate.get("nis_dof"):
        row["nis_per_dof"] = float(estimate["nis"]) / float(estimate["nis_dof"])
        row["nis"], row["nis_dof"] = float(estimate["nis"]), int(estimate["nis_dof"])
    return row


def skin_iou(rgb, truth_mask, skin_rg, background_rg) -> float:
    """The IoU of a tracker's skin segmentation with the true skin: the pixels whose colour is
    likelier under the skin Gaussian than under the background one (``skin_rg``,
    ``background_rg``: rg mean (2) then covariance (4), as ``pf-hand`` reports them) against
    ``truth_mask`` (H, W) bool."""
    from trackers.observation.skin import ColourGaussian, log_ratio_image

    def gauss(v):
        v = np.asarray(v, float)
        return ColourGaussian(v[:2], v[2:].reshape(2, 2))

    seg = log_ratio_image(rgb, gauss(skin_rg), gauss(background_rg)) > 0
    truth = np.asarray(truth_mask, bool)
    union = (seg | truth).sum()
    return float((seg & truth).sum() / union) if union else 1.0


def summarise(rows: list[dict]) -> dict:
    """The summary of per-frame rows (each with ``lost``, ``step_s`` and, when tracked, the
    errors of :func:`hand_frame_errors`); module docstring."""
    tracked = [r for r in rows if not r["lost"]]
    n = len(rows)

    def mean(key):
        v = [r[key] for r in tracked if key in r and np.isfinite(r[key])]
        return float(np.mean(v)) if v else None

    kp = np.array([r["keypoint_error_mm"] if not r["lost"] else np.inf for r in rows])
    return {"frames": n,
            "palm_error_mean_mm": mean("palm_error_mm"), "keypoint_error_mean_mm": mean("keypoint_error_mm"),
            "fingertip_error_mean_mm": mean("fingertip_error_mm"),
            **({"fingertip_seen_error_mean_mm": mean("fingertip_seen_error_mm"),
                "fingertip_hidden_error_mean_mm": mean("fingertip_hidden_error_mm"),
                "tips_hidden_share": float(1 - np.mean([r["tips_seen"] for r in tracked]) / 5)}
               if any("tips_seen" in r for r in tracked) else {}),
            "reprojection_error_mean_px": mean("reprojection_error_px"), "joint_error_mean_deg": mean("joint_error_deg"),
            **{f"share_under_{int(t)}mm": float((kp < t).mean()) if n else None for t in SHARES_MM},
            "lost_frames": int(sum(r["lost"] for r in rows)),
            "missed_lost_frames": int(sum(1 for r in tracked if r["keypoint_error_mm"] > LOST_MM)),
            "nees_mean": mean("nees"), "nis_per_dof_mean": mean("nis_per_dof"),
            **_consistency_fields("nees", [r.get("nees") for r in tracked], 6),
            **{k: v for b in ("position", "rotation")
               for k, v in _consistency_fields(f"nees_{b}", [r.get(f"nees_{b}") for r in tracked], 3).items()},
            **{f"nees_{b}_mean": mean(f"nees_{b}") for b in ("position", "rotation")},
            "nis_consistency": consistency([r.get("nis") for r in tracked], [r.get("nis_dof") for r in tracked])[1],
            "step_time_mean_s": float(np.mean([r["step_s"] for r in rows])) if rows else None} \
        | ({"skin_iou_mean": mean("skin_iou")} if any("skin_iou" in r for r in tracked) else {})


#: An automatic initialisation meets the goal when its first estimate is this close to the truth
#: (the hand-tracking issue's 20 mm at the palm and 15 degrees).
INIT_GOAL_MM, INIT_GOAL_DEG = 20.0, 15.0


def initialisation_summary(rows: list[dict]) -> dict:
    """A self-initialised run (``--init none``, rows from frame 0): the first frame with an
    estimate (``frame``; None when the hand was never found), its palm, rotation and
    fingertip errors, the time the frames up to it took (``time_s``), and whether it meets
    :data:`INIT_GOAL_MM` and :data:`INIT_GOAL_DEG` (``within_goal``; the scores carry each as
    ``init_<key>``, ``within_goal`` as 1.0 or 0.0 so that a study's mean is the share)."""
    spent = 0.0
    for r in rows:
        spent += r["step_s"]
        if not r["lost"]:
            return {"frame": r["frame"], "time_s": spent, "palm_error_mm": r["palm_error_mm"],
                    "rotation_error_deg": r["rotation_error_deg"], "fingertip_error_mm": r["fingertip_error_mm"],
                    "joint_error_deg": r["joint_error_deg"],
                    "within_goal": bool(r["palm_error_mm"] <= INIT_GOAL_MM and r["rotation_error_deg"] <= INIT_GOAL_DEG)}
    return {"frame": None, "time_s": spent, "palm_error_mm": None, "rotation_error_deg": None,
            "fingertip_error_mm": None, "joint_error_deg": None, "within_goal": False}


#: The phases of a grasp trial, by the grasp program's times (meta.json scene_extras.grasp):
#: reach until the digits start to close, close until the lift starts, hold from the lift on
#: (the object in the hand, lifted and held).
PHASES = ("reach", "close", "hold")


def grasp_phase(time_s: float, grasp: dict) -> str:
    """The phase of :data:`PHASES` at ``time_s`` of a trial with program times ``grasp``
    (``close_start_s``, ``lift_start_s``)."""
    if time_s < grasp["close_start_s"]:
        return "reach"
    return "close" if time_s < grasp["lift_start_s"] else "hold"


def phase_summary(rows: list[dict]) -> dict:
    """Per phase (rows carry ``phase``): frames, lost frames, mean keypoint and fingertip
    error (mm) over the tracked frames, and where the rows have them the fingertip errors of
    the seen and the hidden tips (:func:`hand_frame_errors`)."""
    out = {}
    for ph in PHASES:
        sel = [r for r in rows if r.get("phase") == ph]
        tracked = [r for r in sel if not r["lost"]]
        keys = ["keypoint_error", "fingertip_error"]
        if any("tips_seen" in r for r in tracked):
            keys += ["fingertip_seen_error", "fingertip_hidden_error"]
        out[ph] = {"frames": len(sel), "lost_frames": len(sel) - len(tracked)}
        for k in keys:
            v = [r[f"{k}_mm"] for r in tracked if np.isfinite(r.get(f"{k}_mm", np.nan))]
            out[ph][f"{k}_mean_mm"] = float(np.mean(v)) if v else None
    return out


def parse_tolerances(doc) -> dict:
    """Per-metric tolerances from the user's JSON: ``{metric: tolerance}`` (the direction is the
    default's) or ``{metric: [direction, tolerance]}`` (direction +1: lower is better, -1:
    higher is better). A metric without a default tolerance needs the direction. ValueError
    for anything else, naming the metric (a misspelt name is not silently ignored)."""
    if not isinstance(doc, dict):
        raise ValueError("--tolerances: expected a JSON object of metric -> tolerance")
    out = {}
    def number(x):
        return isinstance(x, (int, float)) and not isinstance(x, bool) and abs(x) < 1e300

    known = DEFAULT_TOLERANCES | BLOB_TOLERANCES | KEYPOINT_TOLERANCES | BOX_TOLERANCES
    for key, v in doc.items():
        if number(v):
            if key not in known:
                raise ValueError(f"--tolerances: {key}: no such metric with a default direction (known: "
                                 f"{', '.join(known)}); give [direction, tolerance] for another metric")
            direction, tol = known[key][0], v
        elif isinstance(v, list) and len(v) == 2 and type(v[0]) is int and v[0] in (1, -1) and number(v[1]):
            direction, tol = v
        else:
            raise ValueError(f"--tolerances: {key}: expected a tolerance or [direction (1 or -1), tolerance], got {v!r}")
        if not np.isfinite(tol) or tol < 0:
            raise ValueError(f"--tolerances: {key}: the tolerance must be a finite number >= 0, got {tol!r}")
        out[key] = (int(direction), float(tol))
    return out


def compare(new: dict, baseline: dict, tolerances: dict | None = None) -> list[str]:
    """Regressions of ``new`` against ``baseline`` (score summaries): one line per metric
    that got worse by more than its tolerance, under the default tolerances of the score's kind
    (:data:`TOLERANCES`) updated by ``tolerances``. ValueError when the two do not describe the
    same thing (:data:`PROVENANCE`: another kind of tracker, another tracker, another scenario)."""
    for key in PROVENANCE:
        a, b = new.get(key), baseline.get(key)
        if a is not None and b is not None and a != b:
            raise ValueError(f"the score and its baseline do not describe the same thing: {key} {a!r} against {b!r}")
    tol = dict(TOLERANCES.get(new.get("kind", "hand"), DEFAULT_TOLERANCES))
    tol.update(tolerances or {})
    unknown = sorted(k for k in tolerances or {} if k not in new and k not in baseline)
    if unknown:
        raise ValueError(f"tolerances for metrics neither score has: {', '.join(unknown)} "
                         f"(the scores have: {', '.join(k for k, v in new.items() if isinstance(v, (int, float)))})")
    worse = []
    for key, (direction, t) in tol.items():
        a, b = new.get(key), baseline.get(key)
        if b is None or (isinstance(b, float) and not np.isfinite(b)):  # the baseline has no value to keep
            continue
        if isinstance(b, bool) or not isinstance(b, (int, float)):
            raise ValueError(f"baseline: {key}: expected a number, got {b!r}")
        if a is None or not np.isfinite(a) or direction * (a - b) > t:  # a metric that became NaN got worse
            worse.append(f"{key}: {a} against the baseline's {b} (tolerance {t})")
    return worse
