"""The scoring harness: run a tracker on a sequence, score its results against the ground
truth, and compare scores with a stored baseline.

Running (:func:`track`). The tracker (by registered name, :mod:`trackers.protocol`) gets the
rig's calibrated cameras and, frame by frame, a :class:`TrackerFrame` holding the frame
index, its time and the RGB images: nothing else of the sequence. A method that needs a
manual initialisation gets the declared ``init`` (``--init first-frame-truth``: the true
palm pose and joint angles of frame 0 and its time), and the results say so. The results
file (JSON) holds per frame the estimate (or the reason it lost track), the tracker's own
time for the step, and the run's settings.

Scoring (:func:`score`): per frame
- palm error: distance of the estimated palm origin from the true one, mm;
- keypoint error: the 20 joint centres and tips of the estimated hand (its pose and
  angles through the nominal hand's kinematics) against the true keypoints, mean, mm;
- reprojection error: the same points projected by each camera, mean, px;
- joint-angle error: RMS over the 20 angles, degrees;
- NEES of the 6-D pose error (position, and the rotation vector of ``R_est^T R_true``)
  where the tracker gave a covariance, and the tracker's own NIS per degree of freedom where it gave one;
summarised as means, the share of frames under 10 / 20 / 40 mm keypoint error, the frames
reported lost, and the frames *missed lost* (keypoint error above :data:`LOST_MM` while
the tracker claimed to track). Lost frames count as failures in the shares. A plot of the
errors over time goes next to the scores.

Regression (:func:`compare`): each metric of a new score against a baseline score, within
a per-metric tolerance (:data:`DEFAULT_TOLERANCES`, in the metric's units); worse beyond
it is a regression.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .dataset import DatasetError, Sequence

LOST_MM = 40.0
SHARES_MM = (10.0, 20.0, 40.0)
#: metric -> (direction: +1 lower is better / -1 higher is better, tolerance)
DEFAULT_TOLERANCES = {"palm_error_mean_mm": (1, 2.0), "keypoint_error_mean_mm": (1, 2.0),
                      "reprojection_error_mean_px": (1, 1.0), "share_under_10mm": (-1, 0.05),
                      "share_under_20mm": (-1, 0.05), "share_under_40mm": (-1, 0.02), "lost_frames": (1, 0),
                      "missed_lost_frames": (1, 0)}


@dataclass(frozen=True)
class TrackerFrame:
    """All a tracker is given per frame."""

    index: int
    time_s: float
    images: dict  # camera name -> (H, W, 3) uint8, in the rig's camera order


def true_palm_pose(gt, i: int) -> np.ndarray:
    """world_from_hand (4, 4) of frame ``i`` of a hand sequence's ground truth."""
    import mujoco

    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(gt["hand_palm_quat_wxyz"][i], float))
    W = np.eye(4)
    W[:3, :3] = R.reshape(3, 3)
    W[:3, 3] = gt["hand_palm_pos_m"][i]
    return W


def train_skin_model(train_sequence, bins: int = 32):
    """The blob tracker's declared initialisation: ``P(H | c, f)`` learned from a *training*
    sequence (not the one tracked) -- its first camera's frames, the true skin masks (its
    skin parts) and the foreground the tracker's own background model finds in them."""
    from trackers.blobs.layer1 import BackgroundModel, SkinModel

    seq = Sequence(train_sequence)
    gt = seq.groundtruth
    if "skin_part_ids" not in gt:
        raise DatasetError(f"{train_sequence}: groundtruth.npz: no skin_part_ids (not a sequence with people)")
    cam = seq.camera_names[0]
    bg = BackgroundModel()
    frames, skins, fgs = [], [], []
    for i in range(len(seq)):
        rgb = seq.image(cam, "rgb", i)
        fgs.append(bg.apply(rgb))
        frames.append(rgb)
        skins.append(np.isin(seq.image(cam, "parts", i), gt["skin_part_ids"]))
    seq.close()
    return SkinModel.fit(frames, skins, fgs, bins=bins)


def _track_blobs(tracker, tracker_name, seq, sequence, out_path, train, progress, viz_dir=None, viz_every=10):
    from trackers.protocol import BlobEstimate, Lost

    if train is None:
        raise ValueError(f"tracker {tracker_name} learns skin colour: give a training sequence (--train)")
    if Path(train).resolve() == Path(sequence).resolve():
        raise ValueError("the training sequence must not be the sequence tracked")
    tracker.reset([seq.rig.cameras[0]], {"skin_model": train_skin_model(train)})
    cam = seq.camera_names[0]
    frames, labels = [], []
    for i in range(len(seq)):
        f = seq.frame(i)
        tf = TrackerFrame(i, f.time_s, {cam: f.images[cam]})
        t0 = time.perf_counter()
        r = tracker.step(tf)
        dt = time.perf_counter() - t0
        if viz_dir is not None and i % viz_every == 0 and hasattr(tracker, "last"):
            import cv2

            from trackers.blobs.tracker import render_state

            Path(viz_dir).mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(Path(viz_dir) / f"state_{i:06d}.png"), render_state(tracker)[:, :, ::-1])
        if isinstance(r, Lost):
            frames.append({"frame": i, "lost": r.reason, "step_s": dt})
            labels.append(np.zeros(f.images[cam].shape[:2], np.int32))
        elif isinstance(r, BlobEstimate):
            frames.append({"frame": i, "hypotheses": r.hypotheses, "step_s": dt})
            labels.append(np.asarray(r.labels, np.int32))
        else:
            raise TypeError(f"tracker {tracker_name} returned {type(r).__name__}, not a BlobEstimate or Lost")
        if progress:
            progress(i + 1, len(seq))
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    lab_path = out.with_suffix(".labels.npz")
    np.savez_compressed(lab_path, labels=np.stack(labels))
    doc = {"tracker": tracker_name, "kind": "blobs", "params": getattr(tracker, "params", {}),
           "sequence": str(Path(sequence).resolve()), "camera": cam, "init": "skin model from a training sequence",
           "train_sequence": str(Path(train).resolve()), "labels": lab_path.name, "frames": frames}
    out.write_text(json.dumps(doc, indent=1))
    seq.close()
    return out


def track(tracker_name: str, sequence, out_path, init: str = "first-frame-truth", params: dict | None = None,
          progress=None, train=None, viz_dir=None) -> Path:
    """Run a registered tracker over a sequence; write its results JSON to ``out_path``.
    Blob trackers (``kind = "blobs"``) learn skin colour from the ``train`` sequence; with
    ``viz_dir`` every 10th frame's tracker state is drawn there (the report's Figure 2.9)."""
    from trackers.protocol import Estimate, Lost, get_tracker

    seq = Sequence(sequence)
    gt = seq.groundtruth
    tracker = get_tracker(tracker_name, **(params or {}))
    if getattr(tracker, "kind", "hand") == "blobs":
        return _track_blobs(tracker, tracker_name, seq, sequence, out_path, train, progress, viz_dir)
    if "hand_joints_rad" not in gt:
        raise DatasetError(f"{sequence}: groundtruth.npz: no hand truth (tracker {tracker_name} tracks a hand)")
    declared = None
    if init == "first-frame-truth":
        declared = {"world_from_hand": true_palm_pose(gt, 0), "joints_rad": gt["hand_joints_rad"][0].copy(),
                    "time_s": float(gt["time_s"][0])}
    elif init != "none":
        raise ValueError(f"unknown init {init!r} (first-frame-truth or none)")
    tracker.reset(seq.rig, declared)
    frames = []
    n = len(seq)
    for i in range(1, n):
        f = seq.frame(i)
        tf = TrackerFrame(i, f.time_s, dict(f.images))
        t0 = time.perf_counter()
        r = tracker.step(tf)
        dt = time.perf_counter() - t0
        if isinstance(r, Lost):
            frames.append({"frame": i, "lost": r.reason, "step_s": dt})
        elif isinstance(r, Estimate):
            frames.append({"frame": i, "world_from_hand": np.asarray(r.world_from_hand).tolist(),
                           "joints_rad": np.asarray(r.joints_rad).tolist(), "step_s": dt,
                           "pose_cov": None if r.pose_cov is None else np.asarray(r.pose_cov).tolist(),
                           "nis": r.nis, "nis_dof": r.nis_dof, "info": r.info})
        else:
            raise TypeError(f"tracker {tracker_name} returned {type(r).__name__}, not an Estimate or Lost")
        if progress:
            progress(i, n - 1)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    doc = {"tracker": tracker_name, "params": getattr(tracker, "params", params or {}),
           "sequence": str(Path(sequence).resolve()), "init": init,
           "init_note": "the true palm pose and joint angles of frame 0 (a manual initialisation)" if declared else None,
           "frames": frames}
    out.write_text(json.dumps(doc, indent=1))
    seq.close()
    return out


def _rotation_error(W_est, W_true):
    """Rotation vector of ``R_est^T R_true`` (the protocol's rotation error)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(W_est[:3, :3].T @ W_true[:3, :3]).as_rotvec()


def score(results_path, out_dir=None) -> dict:
    """Metrics of a results file (module docstring); writes ``scores.json`` and
    ``errors.png`` into ``out_dir`` (default: next to the results)."""
    from models.hand.kinematics import POINT_NAMES, forward_kinematics
    from models.hand.spec import load_spec


    res = json.loads(Path(results_path).read_text())
    if res.get("kind") == "blobs":
        from .evaluate_blobs import score_blobs

        return score_blobs(results_path, res, out_dir)
    seq = Sequence(res["sequence"])
    gt = seq.groundtruth
    names = list(gt["keypoint_names"])
    kp_idx = [names.index(f"hand/{p}") for p in POINT_NAMES]
    spec = load_spec()
    rows = []
    for fr in res["frames"]:
        i = fr["frame"]
        row = {"frame": i, "time_s": float(gt["time_s"][i]), "step_s": fr["step_s"], "lost": "lost" in fr}
        if not row["lost"]:
            W = np.array(fr["world_from_hand"])
            q = np.array(fr["joints_rad"])
            Wt = true_palm_pose(gt, i)
            pts = forward_kinematics(spec, q, W)["points"]
            true_pts = gt["keypoints_world_m"][i][kp_idx]
            row["palm_error_mm"] = 1000 * float(np.linalg.norm(W[:3, 3] - Wt[:3, 3]))
            row["keypoint_error_mm"] = 1000 * float(np.linalg.norm(pts - true_pts, axis=1).mean())
            rep = []
            for cam in seq.rig.cameras:
                a, _ = cam.project(pts)
                b, _ = cam.project(true_pts)
                ok = np.isfinite(a).all(1) & np.isfinite(b).all(1)
                rep.append(np.linalg.norm(a[ok] - b[ok], axis=1))
            row["reprojection_error_px"] = float(np.concatenate(rep).mean())
            row["joint_error_deg"] = float(np.degrees(np.sqrt(np.mean((q - gt["hand_joints_rad"][i]) ** 2))))
            if fr.get("pose_cov") is not None:
                from trackers.filters.consistency import nees

                e = np.concatenate([Wt[:3, 3] - W[:3, 3], _rotation_error(W, Wt)])
                row["nees"] = float(nees(e, np.array(fr["pose_cov"])))
            if fr.get("nis") is not None and fr.get("nis_dof"):
                row["nis_per_dof"] = float(fr["nis"]) / float(fr["nis_dof"])
        rows.append(row)
    seq.close()
    tracked = [r for r in rows if not r["lost"]]
    n = len(rows)

    def mean(key):
        v = [r[key] for r in tracked if key in r]
        return float(np.mean(v)) if v else None

    kp = np.array([r["keypoint_error_mm"] if not r["lost"] else np.inf for r in rows])
    summary = {"tracker": res["tracker"], "sequence": res["sequence"], "init": res["init"], "frames": n,
               "palm_error_mean_mm": mean("palm_error_mm"), "keypoint_error_mean_mm": mean("keypoint_error_mm"),
               "reprojection_error_mean_px": mean("reprojection_error_px"), "joint_error_mean_deg": mean("joint_error_deg"),
               **{f"share_under_{int(t)}mm": float((kp < t).mean()) if n else None for t in SHARES_MM},
               "lost_frames": int(sum(r["lost"] for r in rows)),
               "missed_lost_frames": int(sum(1 for r in tracked if r["keypoint_error_mm"] > LOST_MM)),
               "nees_mean": mean("nees"), "nis_per_dof_mean": mean("nis_per_dof"),
               "step_time_mean_s": float(np.mean([r["step_s"] for r in rows])) if rows else None}
    out = Path(out_dir) if out_dir else Path(results_path).with_suffix("")
    out.mkdir(parents=True, exist_ok=True)
    (out / "scores.json").write_text(json.dumps({"summary": summary, "frames": rows}, indent=1))
    _plot(rows, summary, out / "errors.png")
    return summary


def _plot(rows, summary, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    t = [r["time_s"] for r in rows if not r["lost"]]
    for key, label in (("palm_error_mm", "palm"), ("keypoint_error_mm", "keypoints (mean)")):
        ax[0].plot(t, [r[key] for r in rows if not r["lost"]], label=label)
    lost = [r["time_s"] for r in rows if r["lost"]]
    if lost:
        ax[0].plot(lost, [0] * len(lost), "rx", label="lost")
    ax[0].axhline(10, color="0.7", lw=0.8, ls="--")
    ax[0].set_ylabel("3D error, mm")
    ax[0].legend(loc="upper left")
    ax[0].set_title(f"{summary['tracker']}: keypoint error mean {summary['keypoint_error_mean_mm'] or float('nan'):.1f} mm, "
                    f"{summary['lost_frames']} lost")
    ax[1].plot(t, [r["reprojection_error_px"] for r in rows if not r["lost"]])
    ax[1].set_ylabel("reprojection, px")
    ax[1].set_xlabel("time, s")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def compare(new: dict, baseline: dict, tolerances: dict | None = None) -> list[str]:
    """Regressions of ``new`` against ``baseline`` (score summaries): one line per metric
    that got worse by more than its tolerance."""
    tol = dict(DEFAULT_TOLERANCES)
    tol.update(tolerances or {})
    worse = []
    for key, (direction, t) in tol.items():
        a, b = new.get(key), baseline.get(key)
        if b is None:
            continue
        if a is None or direction * (a - b) > t:
            worse.append(f"{key}: {a} against the baseline's {b} (tolerance {t})")
    return worse
