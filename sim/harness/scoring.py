"""Scoring a results file against its sequence's ground truth: ``grasp-testbed score``.

This module reads (the results JSON of :mod:`.tracking`, the sequence's ground truth) and
writes (``scores.json``, a plot); the numbers come from the pure functions of
:mod:`.metrics` (hand trackers) and :mod:`.blob_metrics` (blob trackers).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from ..dataset import DatasetError, Sequence
from ..groundtruth import palm_pose
from . import blob_metrics, metrics


def read_results(results_path, sequence=None) -> dict:
    """A results file, checked (one-line DatasetError naming the file and field); with
    ``sequence``, also that the results are of that sequence folder."""
    p = Path(results_path)
    try:
        res = json.loads(p.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{p}: results file not found") from None
    except ValueError as e:
        raise DatasetError(f"{p}: not valid JSON ({e.__class__.__name__})") from None
    for key in ("tracker", "sequence", "frames"):
        if not isinstance(res, dict) or key not in res:
            raise DatasetError(f"{p}: {key}: missing (not a results file of grasp-testbed track)")
    if not isinstance(res["frames"], list):
        raise DatasetError(f"{p}: frames: expected a list of per-frame results")
    hand = res.get("kind", "hand") == "hand"
    if res.get("kind", "hand") not in ("hand", "blobs", "keypoints"):
        raise DatasetError(f"{p}: kind: {res.get('kind')!r} is not a results kind (hand, blobs, keypoints)")
    for n, fr in enumerate(res["frames"]):
        where = f"{p}: frames[{n}]"
        if not isinstance(fr, dict) or type(fr.get("frame")) is not int or fr["frame"] < 0:
            raise DatasetError(f"{where}: expected a mapping with a frame index (a whole number >= 0)")
        if not isinstance(fr.get("step_s"), (int, float)) or isinstance(fr.get("step_s"), bool):
            raise DatasetError(f"{where}.step_s: expected the step's time in seconds")
        if res.get("kind") == "keypoints" and "lost" not in fr:
            k3, k2 = fr.get("keypoints_3d_m", {}), fr.get("keypoints_2d_px", {})
            if not isinstance(k3, dict) or not isinstance(k2, dict) or not all(isinstance(v, dict) for v in k2.values()):
                raise DatasetError(f"{where}: keypoints_3d_m is {{name: [x, y, z]}} and keypoints_2d_px "
                                   "{camera: {name: [u, v]}}")
            for name, pt in list(k3.items()) + [(n, q) for v in k2.values() for n, q in v.items()]:
                if not isinstance(pt, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in pt):
                    raise DatasetError(f"{where}: {name}: expected a list of numbers, got {pt!r}")
        if hand and "lost" not in fr:
            for key, shape in (("world_from_hand", (4, 4)), ("joints_rad", (20,))):
                try:
                    ok = np.shape(np.asarray(fr.get(key), float)) == shape
                except (TypeError, ValueError):
                    ok = False
                if not ok:
                    raise DatasetError(f"{where}.{key}: expected {'x'.join(map(str, shape))} numbers (or 'lost')")
    if sequence is not None and Path(str(res["sequence"])).resolve() != Path(sequence).resolve():
        raise DatasetError(f"{p}: sequence: the results are of {res['sequence']}, not of {Path(sequence).resolve()}")
    return res


def json_safe(x):
    """``x`` with every NaN or infinite float replaced by None, so that the file is standard JSON
    (``null``) that any reader accepts: a metric without a value (MOTA of a sequence without
    any identity, precision without a hypothesis) is ``null``, as a lost frame's error is."""
    if isinstance(x, float):
        return x if np.isfinite(x) else None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    return x


#: The version of the scores' metrics, written into every scores.json (``scoring_version``) and
#: raised whenever a metric is added or its definition changes, so that a study re-scores the
#: results it keeps (without tracking again) instead of mixing old and new summaries. 2: the
#: fingertip error split by the tips some camera sees. 3: the NEES's verdicts against an interval
#: widened by the frames' correlation, and the ``nees*_interval`` fields.
SCORING_VERSION = 3


def _write_scores(path: Path, doc: dict):
    path.write_text(json.dumps(json_safe(doc | {"scoring_version": SCORING_VERSION}), indent=1, allow_nan=False))


def _check_frame_range(res, n_frames: int, path: str):
    for n, fr in enumerate(res["frames"]):
        if fr["frame"] >= n_frames:
            raise DatasetError(f"{path}: frames[{n}].frame: {fr['frame']} is beyond the sequence's {n_frames} frames")


def _provenance(res: dict, kind: str) -> dict:
    """What a score is of: the kind of results, the tracker and its parameters, the sequence and
    the SHA-256 of its resolved scenario (so that a baseline of another scene is refused)."""
    scen = Path(res["sequence"]) / "scenario.yaml"
    digest = hashlib.sha256(scen.read_bytes()).hexdigest() if scen.is_file() else None
    return {"kind": kind, "tracker": res["tracker"], "params": res.get("params", {}), "sequence": res["sequence"],
            "scenario_sha256": digest}


def score(results_path, out_dir=None, *, iou_match: float | None = None) -> dict:
    """Score a results file; writes ``scores.json``, a plot (``errors.png`` for hand trackers,
    ``blobs.png`` for blob trackers) and ``report.html`` (:mod:`.report`) into ``out_dir`` (default: the results path without ``.json``). Returns the summary."""
    from .report import write_score_report

    res = read_results(results_path)
    out = Path(out_dir) if out_dir else Path(results_path).with_suffix("")
    if res.get("kind") == "blobs":
        summary = _score_blobs(results_path, res, out, iou_match)
    elif iou_match is not None:
        raise ValueError("--iou applies to blob trackers' results")
    elif res.get("kind") == "keypoints":
        summary = _score_keypoints(res, out, results_path)
    else:
        summary = _score_hand(res, out, results_path)
    write_score_report(results_path, out)
    return json_safe(summary)  # as scores.json has it


def _score_keypoints(res: dict, out: Path, results_path) -> dict:
    from . import keypoint_metrics

    seq = Sequence(res["sequence"])
    try:
        gt = seq.groundtruth
        _check_frame_range(res, len(seq), str(results_path))
        idx = [fr["frame"] for fr in res["frames"]]
        # visibility in COCO's sense where the sequence has it (sim/visibility.py), else the older flag
        seen = (gt["keypoints_visibility"] == 2) if "keypoints_visibility" in gt else gt["keypoints_unoccluded"]
        truth = {"world": gt["keypoints_world_m"][idx], "uv": gt["keypoints_uv_px"][idx],
                 "in_image": gt["keypoints_in_image"][idx], "unoccluded": seen[idx]}
        names, cameras = [str(n) for n in gt["keypoint_names"]], seq.camera_names
        body_truth = _body_truth(seq, gt, idx, names)
    finally:
        seq.close()
    estimates = [None if "lost" in fr else fr for fr in res["frames"]]
    try:
        scores = keypoint_metrics.keypoint_scores(estimates, truth, names, cameras)
    except ValueError as e:
        raise DatasetError(f"{results_path}: {e}") from None
    if body_truth is not None and any(set(body_truth["points"]) & set((e or {}).get("keypoints_3d_m") or {})
                                      for e in estimates):
        from .body_metrics import body_scores

        scores |= body_scores(estimates, body_truth, body_truth["points"], cameras[0], body_truth["project"])
    summary = _provenance(res, "keypoints") | {"init": res.get("init"), "frames": len(res["frames"]),
                                               "lost_frames": sum(e is None for e in estimates)} | scores | {
        "step_time_mean_s": float(np.mean([f["step_s"] for f in res["frames"]])) if res["frames"] else None}
    out.mkdir(parents=True, exist_ok=True)
    _write_scores(out / "scores.json", {"summary": summary})
    return summary


def _body_truth(seq, gt, idx, names):
    """The truth :func:`.body_metrics.body_scores` needs (the first camera's view of the 16
    mass-spring points at the results' frames), or None for a sequence without them."""
    if "mass_spring_points" not in gt:
        return None
    points = [str(p) for p in gt["mass_spring_points"]]
    k = [names.index(p) for p in points]
    cam0 = seq.rig.left
    poses = gt["camera_world_from_cam"][idx, 0]

    def project(f, X):
        uv, _ = cam0.with_pose(poses[f]).project(X)
        return uv

    return {"points": points, "world": gt["keypoints_world_m"][idx][:, k], "uv": gt["keypoints_uv_px"][idx][:, 0][:, k],
            "in_image": gt["keypoints_in_image"][idx][:, 0][:, k],
            "cam_from_world": np.linalg.inv(poses), "project": project}


def shape_against_truth(shape: dict, participant: int) -> dict:
    """A tracker's shape calibration (``scale``, ``digit_length``) beside the true participant's
    factors (:data:`sim.hand.spec.PARTICIPANTS`): ``shape_scale``, ``shape_scale_true``,
    ``shape_digit_length`` and ``shape_digit_length_true`` ({digit: factor}), and
    ``shape_scale_error`` and ``shape_digit_length_error_max`` (absolute)."""
    from models.hand.spec import DIGITS

    from ..hand.spec import PARTICIPANTS

    p = PARTICIPANTS[participant]
    true_dl = {d: float(p.digit_length.get(d, 1.0)) for d in DIGITS}
    est_dl = {d: float(shape["digit_length"].get(d, 1.0)) for d in DIGITS}
    return {"shape_scale": float(shape["scale"]), "shape_scale_true": float(p.scale), "shape_digit_length": est_dl,
            "shape_digit_length_true": true_dl, "shape_scale_error": abs(float(shape["scale"]) - float(p.scale)),
            "shape_digit_length_error_max": max(abs(est_dl[d] - true_dl[d]) for d in DIGITS)}


def _score_hand(res: dict, out: Path, results_path) -> dict:
    from models.hand.kinematics import POINT_NAMES
    from models.hand.spec import load_spec, scaled_spec

    seq = Sequence(res["sequence"])
    try:
        gt = seq.groundtruth
        names = list(gt["keypoint_names"])
        kp_idx = [names.index(f"hand/{p}") for p in POINT_NAMES]
        # a tracker that calibrated its hand's shape reports keypoints of that hand: its angles go through it
        shape = next(((fr.get("info") or {}).get("shape") for fr in res["frames"] if (fr.get("info") or {}).get("shape")),
                     None)
        spec = load_spec() if not shape else scaled_spec(load_spec(), shape["scale"], shape["digit_length"])
        _check_frame_range(res, len(seq), str(results_path))
        grasp = (seq.meta.get("scene_extras") or {}).get("grasp")
        if not (isinstance(grasp, dict) and {"close_start_s", "lift_start_s"} <= set(grasp)):
            grasp = None  # not a grasp trial: no phases
        rows, skin_ids = [], None
        seen = (metrics.tips_seen(gt["part_pixel_count"], gt["part_names"])
                if "part_pixel_count" in gt and "part_names" in gt else None)
        participant = int(gt["hand_participant"])
        for fr in res["frames"]:
            i = fr["frame"]
            row = {"frame": i, "time_s": float(gt["time_s"][i]), "step_s": fr["step_s"], "lost": "lost" in fr}
            if grasp:
                row["phase"] = metrics.grasp_phase(row["time_s"], grasp)
            if not row["lost"]:
                truth = {"world_from_hand": palm_pose(gt, i), "joints_rad": gt["hand_joints_rad"][i],
                         "points_m": gt["keypoints_world_m"][i][kp_idx],
                         "tips_seen": None if seen is None else seen[i]}
                row |= metrics.hand_frame_errors(fr, truth, seq.rig_at(i).cameras, spec=spec)
                info = fr.get("info") or {}
                if "skin_rg" in info and "background_rg" in info:  # the tracker's colour models: its skin segmentation
                    cam = seq.camera_names[0]
                    if skin_ids is None:
                        skin_ids = [k for k, n in enumerate(gt["part_names"]) if str(n).startswith("hand/")
                                    and str(n) != "hand/sleeve"]
                    row["skin_iou"] = metrics.skin_iou(seq.image(cam, "rgb", i), np.isin(seq.image(cam, "parts", i), skin_ids),
                                                       info["skin_rg"], info["background_rg"])
            rows.append(row)
    finally:
        seq.close()
    summary = _provenance(res, "hand") | {"init": res.get("init")} | metrics.summarise(rows)
    if shape:  # a shape calibration: its factors beside the true participant's
        summary |= shape_against_truth(shape, participant)
    if res.get("init") == "none":
        init = metrics.initialisation_summary(rows)  # flat keys, so that a study aggregates them
        summary |= {f"init_{k}": (float(v) if isinstance(v, bool) else v) for k, v in init.items()}
    if grasp:
        summary["phases"] = metrics.phase_summary(rows)
    out.mkdir(parents=True, exist_ok=True)
    _write_scores(out / "scores.json", {"summary": summary, "frames": rows})
    _plot(rows, summary, out / "errors.png")
    return summary


def _score_blobs(results_path, res: dict, out: Path, iou_match: float | None = None) -> dict:
    seq = Sequence(res["sequence"])
    try:
        gt = seq.groundtruth
        skin = list(gt["skin_part_ids"])
        groups = blob_metrics.identity_groups(gt["part_names"], skin)
        cam = res["camera"]
        identities = [blob_metrics.identity_image(seq.image(cam, "parts", i), skin, groups) for i in range(len(seq))]
        times = [float(t) for t in gt["time_s"]]
    finally:
        seq.close()
    lab_path = Path(results_path).with_name(res.get("labels", Path(results_path).with_suffix(".labels.npz").name))
    try:
        with np.load(lab_path) as z:
            labels = z["labels"]
    except (OSError, KeyError, ValueError) as e:
        raise DatasetError(f"{lab_path}: the label images are missing or unreadable ({e.__class__.__name__})") from None
    scores = blob_metrics.blob_scores(identities, labels, iou_match=blob_metrics.IOU_MATCH if iou_match is None
                                      else iou_match)
    per_frame = scores.pop("per_frame")
    summary = _provenance(res, "blobs") | {"camera": cam} | scores | {
        "step_time_mean_s": float(np.mean([f["step_s"] for f in res["frames"]]))}
    rows = [{"frame": i, "time_s": times[i]} | {k: v[i] for k, v in per_frame.items()} for i in range(len(identities))]
    out.mkdir(parents=True, exist_ok=True)
    _write_scores(out / "scores.json", {"summary": summary, "frames": rows})
    _plot_blobs(rows, summary, out / "blobs.png")
    return summary


#: The IoU a box match needs by default: MOTChallenge's.
BOX_IOU_MATCH = 0.5


def score_boxes(mot_path, sequence, out_dir=None, *, camera: str | None = None, tracker: str | None = None,
                iou_match: float | None = None) -> dict:
    """Score a MOTChallenge text file (boxes with ids, written by any program) against a
    sequence's skin identities in one camera (the rig's first unless ``camera``): the truth
    boxes are the bounding boxes of each identity's pixels (:func:`.blob_metrics.label_boxes`
    of the identity images, an identity present where it covers at least ``MIN_GT_PIXELS``),
    in MOTChallenge's frame and pixel convention (frames from 1). Writes ``scores.json``,
    ``gt.txt`` (those truth boxes as a MOTChallenge file, for other tools) and ``report.html``
    into ``out_dir`` (default: the file's path without ``.txt``). Returns the summary, of kind
    ``boxes``, with the CLEAR-MOT and identity scores of :func:`.blob_metrics.box_scores`."""
    from .report import write_score_report

    mot_path = Path(mot_path)
    try:
        hyp = blob_metrics.read_motchallenge(mot_path)
    except FileNotFoundError:
        raise DatasetError(f"{mot_path}: results file not found") from None
    except UnicodeDecodeError:
        raise DatasetError(f"{mot_path}: not a MOTChallenge text file (not text)") from None
    except ValueError as e:
        raise DatasetError(str(e)) from None
    seq = Sequence(sequence)
    try:
        cam = camera or seq.camera_names[0]
        if cam not in seq.camera_names:
            raise DatasetError(f"--camera: {cam!r} is not a camera of {sequence} ({', '.join(seq.camera_names)})")
        gt = seq.groundtruth
        skin = list(gt["skin_part_ids"])
        groups = blob_metrics.identity_groups(gt["part_names"], skin)
        n = len(seq)
        truth = blob_metrics.label_boxes(
            (blob_metrics.identity_image(seq.image(cam, "parts", i), skin, groups) for i in range(n)),
            min_pixels=blob_metrics.MIN_GT_PIXELS)
        times = [float(t) for t in gt["time_s"]]
    finally:
        seq.close()
    beyond = sorted(f for f in hyp if not 1 <= f <= n)
    if beyond:
        raise DatasetError(f"{mot_path}: frame {beyond[0]} is outside the sequence's frames 1..{n} (MOTChallenge counts from 1)")
    iou = BOX_IOU_MATCH if iou_match is None else iou_match
    scores = blob_metrics.box_scores(truth, hyp, iou_match=iou, per_frame=True)
    per_frame = scores.pop("per_frame")
    res = {"tracker": tracker or mot_path.stem, "params": {}, "sequence": str(Path(sequence).resolve())}
    summary = _provenance(res, "boxes") | {"camera": cam, "results": str(mot_path.resolve())} | scores
    rows = [{"frame": i, "time_s": times[i]} | per_frame.get(i + 1, {"objects": 0, "hypotheses": 0, "matched": 0,
                                                                      "misses": 0, "false_positives": 0, "switches": 0})
            for i in range(n)]
    out = Path(out_dir) if out_dir else mot_path.with_suffix("")
    out.mkdir(parents=True, exist_ok=True)
    blob_metrics.write_motchallenge(out / "gt.txt", truth)
    _write_scores(out / "scores.json", {"summary": summary, "frames": rows})
    _plot_blobs(rows, summary, out / "blobs.png")
    write_score_report(mot_path, out)
    return json_safe(summary)


def _plot_blobs(rows, summary, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = [r["time_s"] for r in rows]
    fig, ax = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    ax[0].step(t, [r["objects"] for r in rows], where="mid", label="true identities present")
    ax[0].step(t, [r["hypotheses"] for r in rows], where="mid", label="hypotheses")
    ax[0].step(t, [r["matched"] for r in rows], where="mid", ls="--",
               label=f"identities matched (IoU >= {summary.get('iou_match', blob_metrics.IOU_MATCH):g})")
    ax[0].set_ylabel("count")
    ax[0].set_ylim(0, max([r["objects"] for r in rows] + [r["hypotheses"] for r in rows] + [0]) + 1)
    ax[0].legend(loc="upper left", fontsize=8)
    ax[0].set_title(f"{summary['tracker']}: MOTA {summary['mota']:.2f}, IDF1 {summary['idf1']:.2f}, "
                    f"{summary['id_switches']} switches")
    if "pixel_identity_share" in rows[0]:
        ax[1].plot(t, [r["pixel_identity_share"] if r["pixel_identity_share"] is not None else float("nan") for r in rows])
        ax[1].set_ylim(0, 1.05)
        ax[1].set_ylabel("skin pixels to the right identity")
    else:  # boxes
        ax[1].step(t, [r["misses"] for r in rows], where="mid", label="misses")
        ax[1].step(t, [r["false_positives"] for r in rows], where="mid", label="false positives")
        ax[1].step(t, [r["switches"] for r in rows], where="mid", ls="--", label="switches")
        ax[1].legend(loc="upper left", fontsize=8)
        ax[1].set_ylabel("count")
    ax[1].set_xlabel("time, s")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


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
