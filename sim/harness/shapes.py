"""Contour-matching sets and their evaluation (GRASP D3 report section 2.2):
``grasp-testbed shapes build-set`` and ``shapes evaluate``.

**build-set** renders ``scenarios/shapes/hand_postures.yaml`` (8 postures x 5 participants x 3
views; one frame each) and ``scenarios/shapes/body_postures.yaml`` (a person passing through 9
postures x 5 persons x 3 ways of facing), through ``generate-set`` (parallel, resumable), and
cuts one silhouette per posture from the left camera's part segmentation:

- the hand: the ``hand/`` parts without the forearm and the sleeve (a hand cut at the wrist,
  as a hand segmenter gives it), frame 0;
- the body: the ``person/`` parts, at the middle of each motion of the scenario's list (the
  class is the motion: ``wave_right``, ``reach_left``, ``knee_bend``, ...).

Per silhouette it keeps the outer contour (OpenCV, counter-clockwise), the class, the subject
(participant or person), the view, and the truth's joints projected into the image
(``keypoints_uv_px``). Written as ``shapes.npz`` (FORMAT.md) in the output folder, with the
rendered sequences under ``sequences/KIND``.

**Open prototypes** (:data:`PROTOTYPES`): per kind, named parts of the outline between two
joints (the contour points nearest them), cut from the reference instance of each class
(subject 1, view 0), annotated with the joints that lie on the outline (within
:data:`ON_OUTLINE_PX` of it).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..dataset import DatasetError

REPO = Path(__file__).resolve().parents[2]
SETS = {"hand": REPO / "scenarios" / "shapes" / "hand_postures.yaml",
        "body": REPO / "scenarios" / "shapes" / "body_postures.yaml"}
#: the joints kept per kind (truth keypoint names without the subject's prefix)
JOINTS = {
    "hand": ["wrist"] + [f"{d}_{k}" for d in ("thumb", "index", "middle", "ring", "little")
                         for k in ("base", "joint1", "joint2", "tip_end")],
    "body": ["head", "neck", "shoulder_left", "elbow_left", "wrist_left", "hand_center_left", "shoulder_right",
             "elbow_right", "wrist_right", "hand_center_right", "hip_left", "knee_left", "ankle_left", "hip_right",
             "knee_right", "ankle_right"],
}
#: open prototypes: name -> (from joint, to joint), the counter-clockwise part of the outline
PROTOTYPES = {
    "hand": {"thumb_to_index": ("thumb_tip_end", "index_tip_end"),
             "index_to_little": ("index_tip_end", "little_tip_end")},
    "body": {"right_arm": ("hand_center_right", "head"), "left_arm": ("head", "hand_center_left"),
             "legs": ("ankle_left", "ankle_right")},
}
ON_OUTLINE_PX = 10.0
EXCLUDED_HAND_PARTS = ("hand/forearm", "hand/sleeve")


def _classes_from_motions(motions) -> list[tuple[str, float]]:
    """(class, time) per motion of a humanoid's list: its type (with the arm or side when it
    has one) and the middle of its span."""
    out, t = [], 0.0
    for m in motions:
        d = float(m.get("duration_s", 3.0))
        name = m["type"]
        if name in ("wave", "reach", "point"):
            name += f"_{m.get('arm', 'right')}"
        elif name == "one_leg":
            name += f"_{m.get('side', 'left')}"
        out.append((name, t + d / 2))
        t += d
    return out


def _silhouettes(seq_dir: Path, kind: str) -> list[dict]:
    from trackers.shapes.contour import mask_contour

    from ..dataset import Sequence

    seq = Sequence(seq_dir)
    gt = seq.groundtruth
    scn = seq.scenario
    parts = [str(p) for p in gt["part_names"]]
    names = [str(n) for n in gt["keypoint_names"]]
    cam = seq.camera_names.index("left")
    subj = scn["subject"]
    if kind == "hand":
        ids = [i for i, p in enumerate(parts) if p.startswith("hand/") and p not in EXCLUDED_HAND_PARTS]
        prefix = "hand/"
        case = seq_dir.name.split("__")[0]
        wanted = [(case, 0)]
        who = int(subj["participant"])
        view = str(scn["rig"]["position_m"])
    else:
        prefix = "person/"
        ids = [i for i, p in enumerate(parts) if p.startswith(prefix)]
        fps = float(scn["camera_fps"])
        wanted = [(c, int(round(t * fps))) for c, t in _classes_from_motions(subj["motions"])]
        who = int(subj["person"])
        view = str(subj["yaw_deg"])
    out = []
    uv = gt["keypoints_uv_px"]
    for cls, frame in wanted:
        if frame >= len(seq):
            raise DatasetError(f"{seq_dir}: no frame {frame} for posture {cls} (the sequence has {len(seq)})")
        lab = seq.image("left", "parts", frame)
        mask = np.isin(lab, ids)
        try:
            contour = mask_contour(mask)
        except ValueError as e:
            raise DatasetError(f"{seq_dir}: frame {frame}: {e}") from None
        h, w = mask.shape
        border = bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
        joints = np.array([uv[frame, cam, names.index(prefix + j)] for j in JOINTS[kind]], float)
        out.append({"class": cls, "subject": who, "view": view, "sequence": seq_dir.name, "frame": frame,
                    "contour": contour, "joints": joints, "touches_border": border, "area_px": int(mask.sum())})
    return out


def build_set(out_dir, *, kinds=("hand", "body"), jobs: int = 1, log=print) -> Path:
    """Render the sets (resuming what exists) and write ``shapes.npz`` (module docstring)."""
    from ..studyset import generate_set

    out = Path(out_dir)
    arrays, index = {}, {"kinds": list(kinds), "sets": {}}
    for kind in kinds:
        if kind not in SETS:
            raise ValueError(f"shapes build-set: unknown kind {kind!r} (hand or body)")
        seqs = out / "sequences" / kind
        t0 = time.perf_counter()
        generate_set(SETS[kind], seqs, jobs, log=log)
        rows = []
        for d in sorted(p for p in seqs.iterdir() if (p / "manifest.json").is_file()):
            rows += _silhouettes(d, kind)
        if not rows:
            raise DatasetError(f"{seqs}: no sequences rendered")
        lens = [len(r["contour"]) for r in rows]
        arrays[f"{kind}_contour_points"] = np.concatenate([r["contour"] for r in rows]).astype(np.float32)
        arrays[f"{kind}_contour_offsets"] = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
        for key in ("class", "view", "sequence"):
            arrays[f"{kind}_{key}"] = np.array([r[key] for r in rows])
        for key in ("subject", "frame", "area_px"):
            arrays[f"{kind}_{key}"] = np.array([r[key] for r in rows], np.int64)
        arrays[f"{kind}_touches_border"] = np.array([r["touches_border"] for r in rows])
        arrays[f"{kind}_joints_px"] = np.stack([r["joints"] for r in rows]).astype(np.float32)
        arrays[f"{kind}_joint_names"] = np.array(JOINTS[kind])
        index["sets"][kind] = {"set_file": str(SETS[kind].relative_to(REPO)), "shapes": len(rows),
                               "classes": sorted({r["class"] for r in rows}),
                               "touching_the_border": int(sum(r["touches_border"] for r in rows)),
                               "seconds": round(time.perf_counter() - t0, 1)}
        log(f"shapes build-set: {kind}: {len(rows)} silhouettes of {len(index['sets'][kind]['classes'])} classes")
    tmp = out / "shapes.tmp.npz"
    np.savez_compressed(tmp, **arrays)
    tmp.replace(out / "shapes.npz")
    (out / "shapes.json").write_text(json.dumps(index, indent=1))
    return out / "shapes.npz"


def load_set(path) -> dict:
    """``shapes.npz`` (a file or its folder) as kind -> {contours: [...], class, subject, view,
    joints_px, joint_names, ...}."""
    p = Path(path)
    if p.is_dir():
        p = p / "shapes.npz"
    if not p.is_file():
        raise DatasetError(f"{path}: no shapes.npz (run grasp-testbed shapes build-set first)")
    try:
        z = dict(np.load(p, allow_pickle=False))
    except (OSError, ValueError) as e:
        raise DatasetError(f"{p}: unreadable shapes file ({e})") from None
    out = {}
    for kind in ("hand", "body"):
        if f"{kind}_contour_offsets" not in z:
            continue
        off = z[f"{kind}_contour_offsets"]
        pts = z[f"{kind}_contour_points"].astype(float)
        d = {k[len(kind) + 1:]: v for k, v in z.items() if k.startswith(kind + "_")}
        d["contours"] = [pts[off[i]:off[i + 1]] for i in range(len(off) - 1)]
        out[kind] = d
    if not out:
        raise DatasetError(f"{p}: holds no hand_* or body_* shapes")
    return out
