"""Running a tracker on a sequence: ``grasp-testbed track``.

The tracker (a registered name, :mod:`trackers.protocol`) is reset with the sequence's
calibrated rig (a :class:`models.camera.StereoRig`) and its declared initialisation, then
stepped by the one loop of :mod:`.loop`. It sees only what that loop gives (frame index, time,
RGB images, and with ``odometry`` the rig's pose at the frame). A method that needs a manual
initialisation gets it through ``init``:

- hand trackers: ``init="first-frame-truth"`` hands over the true palm pose and joint angles
  of frame 0 and its time (a manual initialisation), and tracking starts at frame 1;
  ``init="none"`` gives no pose, and tracking starts at frame 0, whose step holds the
  tracker's own initialisation (its time and its error are scored as any frame's); with a
  ``train`` sequence (or a folder of them) the tracker gets the skin-colour histogram learned
  there (:func:`train_hand_skin_model`), which is how it finds the hand;
- blob trackers (``kind = "blobs"``): the skin-colour model learned from a *training*
  sequence (:func:`train_skin_model`), never the one tracked; tracking starts at frame 0.

The results file (JSON, FORMAT.md) holds per frame the estimate or the reason track was lost,
the tracker's own time for the step, and the run's settings, including what was declared
(``init``, ``init_note``, ``odometry``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..dataset import DatasetError, Sequence
from ..groundtruth import palm_pose
from . import loop

INITS = ("first-frame-truth", "none")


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


#: The hand skin table's chroma bins: finer than the blob tracker's 32, so that a wooden
#: table's chroma (YCrCb about (151, 103) on the study's scenes) falls in other cells than the
#: hands' (154-158, 105-108).
HAND_SKIN_BINS = 64
#: (Blurring the counts over the chroma plane, so that tones between the training participants'
#: count as skin, was tried and dropped: the table's many counts spill into the skin cells beside
#: them, and on the study's scenes the hand's mean P fell from 0.71 to 0.24.)


def _training_sequences(train) -> list[Path]:
    """A training sequence, or every sequence (a folder with meta.json) under a folder."""
    path = Path(train)
    if (path / "meta.json").exists():
        return [path]
    found = sorted(p.parent for p in path.glob("*/meta.json"))
    if not found:
        raise DatasetError(f"{train}: neither a sequence nor a folder of sequences (no meta.json)")
    return found


def train_hand_skin_model(train, bins: int = HAND_SKIN_BINS, every: int = 10):
    """A hand tracker's skin-colour table for ``--init none``: ``P(H | c)`` with no foreground
    (which a tracker does not have on its first frame), a Gaussian skin locus against a
    histogram of everything else (:meth:`trackers.blobs.layer1.SkinModel.fit_locus`: it
    generalises to a participant's tone that training did not show, where a ratio of counts
    calls it unseen), from every ``every``-th frame of both cameras of the training
    sequence(s) ``train`` (a sequence or a folder of them), their skin being the hand's parts
    and the forearm (not the sleeve)."""
    from trackers.blobs.layer1 import SkinModel

    frames, skins = [], []
    for path in _training_sequences(train):
        seq = Sequence(path)
        try:
            gt = seq.groundtruth
            if "hand_joints_rad" not in gt:
                raise DatasetError(f"{path}: groundtruth.npz: no hand_joints_rad (not a hand sequence)")
            ids = [i for i, n in enumerate(gt["part_names"]) if str(n).startswith("hand/") and str(n) != "hand/sleeve"]
            for cam in seq.camera_names:
                for i in range(0, len(seq), every):
                    frames.append(seq.image(cam, "rgb", i))
                    skins.append(np.isin(seq.image(cam, "parts", i), ids))
        finally:
            seq.close()
    return SkinModel.fit_locus(frames, skins, bins=bins)


def sequence_contents(seq) -> set[str]:
    """What a sequence shows a tracker (the ``needs`` of :mod:`trackers.protocol`): ``hand``
    (the 26-DOF hand's truth), ``people`` (persons with skin regions)."""
    gt = seq.groundtruth
    return ({"hand"} if "hand_joints_rad" in gt else set()) | ({"people"} if "skin_part_ids" in gt else set())


def _check_training(train, sequence):
    if Path(sequence).resolve() in [p.resolve() for p in _training_sequences(train)]:
        raise ValueError("the training sequence must not be the sequence tracked")


def hand_init(gt, init: str):
    """The declared initialisation of a hand tracker (module docstring), or None."""
    if init == "first-frame-truth":
        return {"world_from_hand": palm_pose(gt, 0), "joints_rad": gt["hand_joints_rad"][0].copy(),
                "time_s": float(gt["time_s"][0])}
    if init != "none":
        raise ValueError(f"unknown init {init!r} (one of: {', '.join(INITS)})")
    return None


def _hand_record(tracker_name, i, r, dt) -> dict:
    from trackers.protocol import Estimate, Lost

    if isinstance(r, Lost):
        return {"frame": i, "lost": r.reason, "step_s": dt}
    if isinstance(r, Estimate):
        return {"frame": i, "world_from_hand": np.asarray(r.world_from_hand).tolist(),
                "joints_rad": np.asarray(r.joints_rad).tolist(), "step_s": dt,
                "pose_cov": None if r.pose_cov is None else np.asarray(r.pose_cov).tolist(),
                "nis": r.nis, "nis_dof": r.nis_dof, "info": r.info}
    raise TypeError(f"tracker {tracker_name} returned {type(r).__name__}, not an Estimate or Lost")


def _keypoint_record(tracker_name, i, r, dt) -> dict:
    from trackers.protocol import KeypointEstimate, Lost

    if isinstance(r, Lost):
        return {"frame": i, "lost": r.reason, "step_s": dt}
    if isinstance(r, KeypointEstimate):
        rec = {"frame": i, "step_s": dt}
        if r.points_3d_m is not None:
            rec["keypoints_3d_m"] = {n: np.asarray(p, float).tolist() for n, p in r.points_3d_m.items()}
        if r.points_2d_px is not None:
            rec["keypoints_2d_px"] = {c: {n: np.asarray(p, float).tolist() for n, p in pts.items()}
                                      for c, pts in r.points_2d_px.items()}
        if r.confidence is not None:
            rec["confidence"] = {n: float(v) for n, v in r.confidence.items()}
        return rec
    raise TypeError(f"tracker {tracker_name} returned {type(r).__name__}, not a KeypointEstimate or Lost")


def _blob_record(tracker_name, i, r, dt, shape) -> tuple[dict, np.ndarray]:
    from trackers.protocol import BlobEstimate, Lost

    if isinstance(r, Lost):
        return {"frame": i, "lost": r.reason, "step_s": dt}, np.zeros(shape, np.int32)
    if isinstance(r, BlobEstimate):
        return {"frame": i, "hypotheses": r.hypotheses, "step_s": dt}, np.asarray(r.labels, np.int32)
    raise TypeError(f"tracker {tracker_name} returned {type(r).__name__}, not a BlobEstimate or Lost")


def _viz(viz_dir, every):
    """after_step callback drawing a blob tracker's state every ``every`` frames."""
    if viz_dir is None:
        return None

    def draw(i, tracker):
        if i % every or not hasattr(tracker, "last"):
            return
        import cv2

        from trackers.blobs.tracker import render_state

        Path(viz_dir).mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(Path(viz_dir) / f"state_{i:06d}.png"), render_state(tracker)[:, :, ::-1])
    return draw


def track(tracker_name: str | None, sequence, out_path, *, init: str = "first-frame-truth", params: dict | None = None,
          odometry: bool = True, progress=None, train=None, viz_dir=None, viz_every: int = 10,
          tracker_cmd: str | None = None) -> Path:
    """Run a registered tracker over a sequence; write its results JSON to ``out_path``
    (module docstring). Blob trackers learn skin colour from the ``train`` sequence; with
    ``viz_dir`` every ``viz_every``-th frame's tracker state is drawn there (the report's
    Figure 2.9). Returns the results path."""
    from trackers.catalog import get_tracker

    if (tracker_name is None) == (tracker_cmd is None):
        raise ValueError("track: give a tracker name or --tracker-cmd, not both or neither")
    out = Path(out_path)
    if out.is_dir():  # found before the run, not after it
        raise ValueError(f"{out}: is a directory; -o is the results file to write (e.g. {out / 'results.json'})")
    blocking = next((a for a in out.parents if a.exists() and not a.is_dir()), None)
    if blocking is not None:
        raise ValueError(f"{out}: cannot write the results there: {blocking} is a file, not a folder")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"{out}: cannot write the results there ({e.strerror or e})") from None
    seq = Sequence(sequence)
    tracker = None
    try:
        gt = seq.groundtruth
        if tracker_cmd is not None:  # a program in its own process (sim/harness/subprocess_tracker.py)
            from .subprocess_tracker import SubprocessTracker

            if params:
                raise ValueError("--param goes to registered trackers; a --tracker-cmd program takes its own arguments")
            tracker = SubprocessTracker(tracker_cmd)
            tracker_name = f"cmd:{tracker.name}"
        else:
            tracker = get_tracker(tracker_name, **(params or {}))
        kind = tracker.kind
        has = sequence_contents(seq)
        if tracker.needs not in has:
            raise DatasetError(f"{sequence}: tracker {tracker_name} needs a sequence with {tracker.needs}; this one "
                               f"has {', '.join(sorted(has)) or 'neither a hand nor people'}")
        doc = {"tracker": tracker_name, "kind": kind, "sequence": str(Path(sequence).resolve()), "odometry": odometry}
        if kind == "blobs":
            if train is None:
                raise ValueError(f"tracker {tracker_name} learns skin colour: give a training sequence (--train)")
            _check_training(train, sequence)
            # the tracker says how finely it wants the colour space cut (SkinBlobTracker.skin_bins)
            tracker.reset(seq.rig, {"skin_model": train_skin_model(train, bins=int(getattr(tracker, "skin_bins", 32)))})
            steps = loop.run(tracker, seq, range(len(seq)), odometry=odometry, progress=progress,
                             after_step=_viz(viz_dir, viz_every))
            shape = tuple(seq.rig.left.size_px[::-1])
            recs = [_blob_record(tracker_name, i, r, dt, shape) for i, r, dt in steps]
            out = Path(out_path)
            out.parent.mkdir(parents=True, exist_ok=True)
            lab_path = out.with_suffix(".labels.npz")
            np.savez_compressed(lab_path, labels=np.stack([lab for _, lab in recs]))
            doc |= {"params": getattr(tracker, "params", params or {}), "camera": seq.camera_names[0],
                    "init": "skin model from a training sequence", "train_sequence": str(Path(train).resolve()),
                    "labels": lab_path.name, "frames": [rec for rec, _ in recs]}
        elif kind == "keypoints":  # detectors: every frame; a declared init only where there is a hand
            declared = hand_init(gt, init) if "hand_joints_rad" in gt else None
            tracker.reset(seq.rig, declared)
            steps = loop.run(tracker, seq, range(1 if declared else 0, len(seq)), odometry=odometry, progress=progress)
            doc |= {"params": getattr(tracker, "params", params or {}), "init": init if declared else "none",
                    "frames": [_keypoint_record(tracker_name, i, r, dt) for i, r, dt in steps]}
        else:
            declared = hand_init(gt, init)
            if declared is None:  # --init none: the tracker finds the hand itself, from frame 0
                if train is not None:
                    _check_training(train, sequence)
                    declared = {"skin_model": train_hand_skin_model(train)}
                    doc["train_sequence"] = str(Path(train).resolve())
                note = "none: the tracker initialises itself on frame 0" + (
                    " (skin-colour histogram from the training sequence)" if train is not None else "")
            else:
                note = "the true palm pose and joint angles of frame 0 (a manual initialisation)"
            tracker.reset(seq.rig, declared)
            first = 0 if init == "none" else 1
            steps = loop.run(tracker, seq, range(first, len(seq)), odometry=odometry, progress=progress)
            doc |= {"params": getattr(tracker, "params", params or {}), "init": init, "init_note": note,
                    "frames": [_hand_record(tracker_name, i, r, dt) for i, r, dt in steps]}
    finally:
        seq.close()
        if tracker is not None and hasattr(tracker, "close"):
            tracker.close()
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1))
    tmp.replace(out)
    return out
