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


#: the closing that joins the humanoid's capsules, as a share of the silhouette's height
JOIN_SHARE = 0.03
#: the bands drawn from the neck over each shoulder to the elbow, as a share of the height
BRIDGE_SHARE = 0.04
_BRIDGE_JOINTS = ("neck", "shoulder_left", "elbow_left", "shoulder_right", "elbow_right")


def _joined(mask, joints) -> np.ndarray:
    """A connected person silhouette. The testbed's humanoid is rendered as capsules whose upper
    arms stand clear of the torso (gaps of 10-20 px at 400 px tall), which would cut the arms
    off the outline. So the neck is joined to each shoulder and the shoulder to the elbow by
    a band :data:`BRIDGE_SHARE` of the silhouette's height wide (the truth's projected joints),
    and a morphological closing with a disc of :data:`JOIN_SHARE` of the height joins the
    smaller gaps (hips, wrists), as a clothed person's segmentation would be joined."""
    import cv2

    ys = np.nonzero(mask.any(1))[0]
    height = ys[-1] - ys[0] + 1
    m = mask.astype(np.uint8)
    width = max(2, int(round(BRIDGE_SHARE * height)))
    for side in ("left", "right"):
        pts = np.round([joints["neck"], joints[f"shoulder_{side}"], joints[f"elbow_{side}"]]).astype(np.int32)
        cv2.polylines(m, [pts], False, 1, thickness=width)
    k = max(3, int(round(JOIN_SHARE * height)) | 1)
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    return cv2.morphologyEx(m, cv2.MORPH_CLOSE, disc).astype(bool)


def _silhouettes(seq_dir: Path, kind: str) -> list[dict]:
    import cv2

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
        if kind == "body" and mask.any():
            mask = _joined(mask, {j: uv[frame, cam, names.index(prefix + j)] for j in _BRIDGE_JOINTS})
        try:
            contour = mask_contour(mask)
        except ValueError as e:
            raise DatasetError(f"{seq_dir}: frame {frame}: {e}") from None
        h, w = mask.shape
        border = bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
        joints = np.array([uv[frame, cam, names.index(prefix + j)] for j in JOINTS[kind]], float)
        inside = np.zeros(mask.shape, np.uint8)
        cv2.fillPoly(inside, [np.round(contour).astype(np.int32)], 1)
        out.append({"class": cls, "subject": who, "view": view, "sequence": seq_dir.name, "frame": frame,
                    "contour": contour, "joints": joints, "touches_border": border, "area_px": int(mask.sum()),
                    "outside_share": float((mask & (inside == 0)).sum() / max(1, mask.sum()))})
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
        arrays[f"{kind}_outside_share"] = np.array([r["outside_share"] for r in rows], np.float32)
        for key in ("subject", "frame", "area_px"):
            arrays[f"{kind}_{key}"] = np.array([r[key] for r in rows], np.int64)
        arrays[f"{kind}_touches_border"] = np.array([r["touches_border"] for r in rows])
        arrays[f"{kind}_joints_px"] = np.stack([r["joints"] for r in rows]).astype(np.float32)
        arrays[f"{kind}_joint_names"] = np.array(JOINTS[kind])
        index["sets"][kind] = {"set_file": str(SETS[kind].relative_to(REPO)), "shapes": len(rows),
                               "classes": sorted({r["class"] for r in rows}),
                               "touching_the_border": int(sum(r["touches_border"] for r in rows)),
                               "outside_the_outline_max": round(max(r["outside_share"] for r in rows), 4),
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


# -- evaluation -------------------------------------------------------------------------------------
SWEEPS = {"noise_px": (0.0, 1.0, 2.0, 4.0), "occlusion": (0.0, 0.1, 0.2, 0.3), "scale": (0.25, 0.5, 1.0, 2.0)}
SWEEP_METHODS = ("elastic", "elastic_uniform", "idsc", "hu")


def _rows_task(args):
    """One worker's rows of a distance matrix: (rows, distances, seconds)."""
    from trackers.shapes.retrieval import METHODS, distance_rows

    name, feats, rows, columns = args
    method = METHODS[name]()
    method.distance(feats[rows[0]], feats[rows[0]])  # outside the clock: the compiled code's first call
    t0 = time.process_time()
    d = distance_rows(method, feats, rows, columns)
    return rows, d, time.process_time() - t0


def _prepare(name, contours):
    from trackers.shapes.retrieval import METHODS

    m = METHODS[name]()
    return [m.prepare(c) for c in contours]


def _distances(pool, name, feats, columns=None, chunk=8):
    """The distance matrix of ``feats`` (upper triangle mirrored) or of ``feats`` against
    ``columns``; and (pairs computed, CPU seconds)."""
    from trackers.shapes.retrieval import symmetric

    n = len(feats)
    rows = list(range(n))
    tasks = [(name, feats, rows[i:i + chunk], columns) for i in range(0, n, chunk)]
    out = np.full((n, n if columns is None else len(columns)), np.nan)
    cpu = 0.0
    for r, d, s in pool.map(_rows_task, tasks):
        out[r] = d
        cpu += s
    pairs = int(np.isfinite(out).sum())
    return (symmetric(out) if columns is None else out), pairs, cpu


def perturb(contour, kind: str, level: float, rng) -> np.ndarray:
    """A degraded copy of a closed contour: ``noise_px`` (Gaussian jitter of every point, sd
    ``level`` px), ``occlusion`` (a contiguous ``level`` share of the perimeter, starting at a
    random point, replaced by its chord, as where an occluder cuts the silhouette) or ``scale``
    (the silhouette filled, rescaled by ``level`` and its outline extracted again: the pixel
    grid's effect at small sizes included)."""
    import cv2

    from trackers.shapes.contour import mask_contour, resample

    c = np.asarray(contour, float)
    if kind == "noise_px":
        return c + rng.normal(0, level, c.shape) if level > 0 else c.copy()
    if kind == "occlusion":
        if level <= 0:
            return c.copy()
        dense = resample(c, 400)
        start = int(rng.integers(len(dense)))
        drop = int(round(level * len(dense)))
        keep = np.roll(dense, -start, axis=0)[drop:]
        return keep  # the closing edge from the last point to the first is the chord
    if kind == "scale":
        lo = c.min(0) - 2
        pts = (c - lo) * level + 2
        size = np.ceil(pts.max(0) + 3).astype(int)
        mask = np.zeros((size[1], size[0]), np.uint8)
        cv2.fillPoly(mask, [np.round(pts).astype(np.int32)], 1)
        return mask_contour(mask)
    raise ValueError(f"unknown perturbation {kind!r}")


def _reference(d, cls):
    """The reference instance of a class: its lowest subject, then its first view."""
    idx = [i for i, c in enumerate(d["class"]) if c == cls]
    return min(idx, key=lambda i: (int(d["subject"][i]), str(d["view"][i])))


def _on_outline(contour, joints, names):
    """name -> the contour point nearest each joint that lies within ON_OUTLINE_PX of it."""
    out = {}
    for n, xy in zip(names, joints):
        dd = np.linalg.norm(contour - xy, axis=1)
        if dd.min() <= ON_OUTLINE_PX:
            out[str(n)] = contour[int(np.argmin(dd))]
    return out


def _open_matching(kind, d, log) -> dict:
    from trackers.shapes.retrieval import match_prototype, open_sampling, prototype, transfer

    classes = sorted(set(d["class"]))
    names = list(d["joint_names"])
    refs = {c: _reference(d, c) for c in classes}
    protos = {}
    for c, i in refs.items():
        cont, jts = d["contours"][i], d["joints_px"][i]
        on = _on_outline(cont, jts, names)
        for pname, (a, b) in PROTOTYPES[kind].items():
            pa, pb = jts[names.index(a)], jts[names.index(b)]
            part, marks = prototype(cont, pa, pb, on)
            protos[(c, pname)] = (part, marks, i)
    queries = [i for i in range(len(d["contours"])) if i not in refs.values()]
    correct = {p: 0 for p in PROTOTYPES[kind]}
    correct_all = 0
    errors, t_match, n_match = [], 0.0, 0
    examples = []
    for q in queries:
        tgt = open_sampling(d["contours"][q])
        truth = _on_outline(d["contours"][q], d["joints_px"][q], names)
        dist = {}
        for key, (part, marks, _) in protos.items():
            t0 = time.process_time()
            m = match_prototype(part, tgt)
            t_match += time.process_time() - t0
            n_match += 1
            dist[key] = (m.distance, m)
        for pname in PROTOTYPES[kind]:
            best = min(classes, key=lambda c: dist[(c, pname)][0])
            correct[pname] += best == d["class"][q]
            part, marks, _ = protos[(d["class"][q], pname)]
            moved = transfer(dist[(d["class"][q], pname)][1], marks, tgt)
            for jn, xy in moved.items():
                if jn in truth:
                    errors.append(float(np.linalg.norm(np.asarray(xy) - truth[jn])))
            if len(examples) < 6 and q % 7 == 0:
                examples.append({"query": q, "prototype": pname, "class": d["class"][q], "moved": moved,
                                 "pairs": dist[(d["class"][q], pname)][1].pairs.tolist()})
        total = {c: sum(dist[(c, p)][0] for p in PROTOTYPES[kind]) for c in classes}
        correct_all += min(total, key=total.get) == d["class"][q]
    n = len(queries)
    log(f"shapes evaluate: {kind}: open prototypes: {100 * correct_all / n:.1f} % of {n} queries, joint transfer "
        f"median {np.median(errors):.1f} px")
    return {"queries": n, "references": {c: int(i) for c, i in refs.items()},
            "accuracy": {p: correct[p] / n for p in correct}, "accuracy_all_prototypes": correct_all / n,
            "joint_error_px": {"median": float(np.median(errors)), "mean": float(np.mean(errors)),
                               "p90": float(np.percentile(errors, 90)), "count": len(errors)},
            "matches_per_s": n_match / t_match if t_match > 0 else None, "examples": examples,
            "prototype_names": list(PROTOTYPES[kind])}


def evaluate(set_path, out_dir, *, jobs: int = 1, methods=None, sweeps: bool = True, sweep_every: int = 3,
             seed: int = 0, log=print) -> dict:
    """Bull's-eye retrieval, open-contour matching with joint transfer, and the degradation
    sweeps (``sweep_every``-th shape as query against the clean set, its own clean copy left
    out), for every kind in the set; writes ``shapes_eval.json`` and the figures."""
    from concurrent.futures import ProcessPoolExecutor

    from trackers.shapes.retrieval import METHODS, bullseye, bullseye_queries

    data = load_set(set_path)
    methods = list(methods or METHODS)
    for m in methods:
        if m not in METHODS:
            raise ValueError(f"shapes evaluate: unknown method {m!r} ({', '.join(METHODS)})")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = {"set": str(set_path), "methods": methods, "kinds": {}}
    rng = np.random.default_rng(seed)
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        for kind, d in data.items():
            labels = list(d["class"])
            kd = {"shapes": len(labels), "classes": sorted(set(labels)), "retrieval": {}}
            dists = {}
            for name in methods:
                t0 = time.perf_counter()
                feats = _prepare(name, d["contours"])
                prep = time.perf_counter() - t0
                D, pairs, cpu = _distances(pool, name, feats)
                score, per = bullseye(D, labels)
                dists[name] = D
                kd["retrieval"][name] = {"bullseye": score, "per_class": {
                    c: float(np.mean([s for s, lab in zip(per, labels) if lab == c])) for c in kd["classes"]},
                    "pairs": pairs, "matches_per_s": pairs / cpu if cpu > 0 else None, "prepare_s": prep}
                log(f"shapes evaluate: {kind}: {name}: bull's-eye {100 * score:.1f} %, {pairs / cpu:.0f} matches/s")
            kd["open"] = _open_matching(kind, d, log)
            if sweeps:
                kd["sweeps"] = {}
                qs = list(range(0, len(labels), sweep_every))
                galleries = {}
                for var, levels in SWEEPS.items():
                    kd["sweeps"][var] = {"levels": list(levels), "bullseye": {m: [] for m in SWEEP_METHODS if m in methods}}
                    for level in levels:
                        pert = [perturb(d["contours"][q], var, level, rng) for q in qs]
                        for name in kd["sweeps"][var]["bullseye"]:
                            if name not in galleries:
                                galleries[name] = _prepare(name, d["contours"])
                            D, _, _ = _distances(pool, name, _prepare(name, pert), columns=galleries[name])
                            for r, q in enumerate(qs):
                                D[r, q] = np.inf  # its own clean copy is not in the gallery
                            gl = np.array(labels)
                            sc = []
                            for r, q in enumerate(qs):
                                keep = np.arange(len(labels)) != q
                                sc.append(bullseye_queries(D[r:r + 1, keep], [labels[q]], gl[keep])[0])
                            kd["sweeps"][var]["bullseye"][name].append(float(np.mean(sc)))
                        log(f"shapes evaluate: {kind}: {var} {level}: " + ", ".join(
                            f"{n} {100 * v[-1]:.0f} %" for n, v in kd["sweeps"][var]["bullseye"].items()))
            doc["kinds"][kind] = kd
            from .shapes_plots import plot_open, plot_retrieval, plot_sweeps

            plot_retrieval(kind, d, dists.get("elastic", next(iter(dists.values()))), out / f"{kind}_retrieval.png")
            plot_open(kind, d, kd["open"], out / f"{kind}_open.png")
            if sweeps:
                plot_sweeps(kind, kd["sweeps"], out / f"{kind}_sweeps.png")
    (out / "shapes_eval.json").write_text(json.dumps(doc, indent=1))
    return doc
