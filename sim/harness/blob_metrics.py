"""Scores of a blob tracker (report section 2.3) against the exact skin identities, as pure
functions of the truth's identity images and the tracker's label images.

Truth per frame, in the tracked camera: every person's head is one identity and each of
their hands another, a bare forearm counted with its hand (with short sleeves hand and
forearm are one connected skin region, which a colour tracker sees as one blob: the report
tracks hands and faces); the mask of an identity is the pixels of its parts in the part
image, and it counts as present when it covers at least :data:`MIN_GT_PIXELS`.
Hypotheses: the tracker's label image. Objects are matched by mask IoU (a match needs IoU
>= :data:`IOU_MATCH`).

- MOTA, IDF1, identity switches and fragmentations from py-motmetrics (distance
  ``1 - IoU``, no match beyond ``1 - IOU_MATCH``);
- HOTA (and its DetA and AssA) from TrackEval's HOTA metric on the IoU similarities;
- the testbed's pixel score: every hypothesis id is mapped to the identity it overlaps
  most over the whole sequence; the share of skin pixels whose hypothesis maps to their
  own identity, overall and inside merged blobs (pixels of a connected skin region in which
  two or more identities touch).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

MIN_GT_PIXELS = 20
IOU_MATCH = 0.2


def identity_groups(part_names, skin_ids) -> np.ndarray:
    """(len(skin_ids),) identity (1..) of each skin part: forearms join their side's hand."""
    names = [str(part_names[q]) for q in skin_ids]
    keys = [n.replace("forearm_", "hand_") for n in names]
    uniq = list(dict.fromkeys(keys))
    return np.array([uniq.index(k) + 1 for k in keys], np.int32)


def _ious(gt_img, gt_ids, hyp_img, hyp_ids):
    M = np.zeros((len(gt_ids), len(hyp_ids)))
    for i, g in enumerate(gt_ids):
        gm = gt_img == g
        for j, h in enumerate(hyp_ids):
            hm = hyp_img == h
            inter = np.logical_and(gm, hm).sum()
            if inter:
                M[i, j] = inter / np.logical_or(gm, hm).sum()
    return M


def identity_image(parts, skin_ids, groups) -> np.ndarray:
    """(H, W) int32 identity of every pixel of a part image (0: no skin)."""
    out = np.zeros(parts.shape, np.int32)
    for q, k in zip(skin_ids, groups):
        out[parts == q] = k
    return out


def blob_scores(identities, labels, *, iou_match: float = IOU_MATCH) -> dict:
    """Scores of a blob tracker (module docstring) from the truth and the estimates alone.

    Args:
        identities: per frame, the (H, W) int identity image of the truth (0: no skin).
        labels: per frame, the tracker's (H, W) int label image (0: no hypothesis).
    """
    import motmetrics as mm
    from trackeval.metrics import HOTA

    if len(identities) != len(labels):
        raise ValueError(f"{len(labels)} label images for {len(identities)} frames of truth")
    acc = mm.MOTAccumulator(auto_id=True)
    hota_gt, hota_tr, hota_sim = [], [], []
    pair_counts = {}
    for g_img, h_img in zip(identities, labels):
        gids = [int(k) for k in np.unique(g_img) if k and (g_img == k).sum() >= MIN_GT_PIXELS]
        hids = [int(k) for k in np.unique(h_img) if k]
        iou = _ious(g_img, gids, h_img, hids)
        dist = np.where(iou >= iou_match, 1 - iou, np.nan)
        acc.update(gids, hids, dist)
        hota_gt.append(np.array(gids, int))
        hota_tr.append(np.array(hids, int))
        hota_sim.append(iou)
        both = (g_img > 0) & (h_img > 0)
        for gk, hk in zip(g_img[both], h_img[both]):
            pair_counts[(int(hk), int(gk))] = pair_counts.get((int(hk), int(gk)), 0) + 1
    mh = mm.metrics.create()
    summ = mh.compute(acc, metrics=["mota", "idf1", "num_switches", "num_fragmentations", "num_false_positives",
                                    "num_misses", "num_objects"], name="seq")
    # TrackEval's HOTA on the same similarities (ids re-indexed to 0..n-1 as it expects)
    g_all = sorted({int(k) for a in hota_gt for k in a})
    t_all = sorted({int(k) for a in hota_tr for k in a})
    gi, ti = {k: n for n, k in enumerate(g_all)}, {k: n for n, k in enumerate(t_all)}
    data = {"num_timesteps": len(hota_gt), "num_gt_ids": len(g_all), "num_tracker_ids": len(t_all),
            "num_gt_dets": int(sum(len(a) for a in hota_gt)), "num_tracker_dets": int(sum(len(a) for a in hota_tr)),
            "gt_ids": [np.array([gi[k] for k in a], int) for a in hota_gt],
            "tracker_ids": [np.array([ti[k] for k in a], int) for a in hota_tr],
            "similarity_scores": hota_sim}
    h = HOTA().eval_sequence(data)
    # pixel score
    owner = {}
    for (hk, gk), c in pair_counts.items():
        if c > owner.get(hk, (0, 0))[1]:
            owner[hk] = (gk, c)
    right = total = right_m = total_m = 0
    per_frame = {"objects": [len(a) for a in hota_gt], "hypotheses": [len(a) for a in hota_tr],
                 "matched": [int((m >= iou_match).any(1).sum()) if m.size else 0 for m in hota_sim],
                 "pixel_identity_share": []}
    for g_img, h_img in zip(identities, labels):
        mapped = np.zeros_like(h_img)
        for hk, (gk, _) in owner.items():
            mapped[h_img == hk] = gk
        sk = g_img > 0
        right += int((mapped[sk] == g_img[sk]).sum())
        total += int(sk.sum())
        per_frame["pixel_identity_share"].append(float((mapped[sk] == g_img[sk]).mean()) if sk.any() else None)
        n, comp = cv2.connectedComponents(sk.astype(np.uint8), connectivity=8)
        for c in range(1, n):
            cm = comp == c
            if len(np.unique(g_img[cm])) >= 2:
                right_m += int((mapped[cm] == g_img[cm]).sum())
                total_m += int(cm.sum())
    row = summ.loc["seq"]
    return {"frames": len(identities),
            "mota": float(row["mota"]), "idf1": float(row["idf1"]), "id_switches": int(row["num_switches"]),
            "fragmentations": int(row["num_fragmentations"]), "false_positives": int(row["num_false_positives"]),
            "misses": int(row["num_misses"]), "objects": int(row["num_objects"]),
            "hota": float(np.mean(h["HOTA"])), "deta": float(np.mean(h["DetA"])), "assa": float(np.mean(h["AssA"])),
            "pixel_identity_share": right / total if total else None,
            "pixel_identity_share_merged": right_m / total_m if total_m else None,
            "merged_pixels": total_m, "iou_match": iou_match, "per_frame": per_frame}


def read_motchallenge(path) -> dict:
    """A MOTChallenge text file (``frame, id, left, top, width, height, conf, x, y, z`` per line,
    frames from 1) -> {frame: [(id, left, top, width, height)]}. ValueError naming the file
    and the line for anything else: a value that is no finite number, a negative size, or an
    id given twice in one frame (a tracker's results give each identity one box per frame)."""
    out: dict = {}
    seen: dict = {}
    for n, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        parts = line.replace(" ", "").split(",")
        try:
            frame, ident = int(float(parts[0])), int(float(parts[1]))
            box = tuple(float(v) for v in parts[2:6])
        except (ValueError, IndexError):
            raise ValueError(f"{path}: line {n}: expected frame,id,left,top,width,height,... (MOTChallenge)") from None
        if len(box) != 4 or not all(np.isfinite(box)):
            raise ValueError(f"{path}: line {n}: expected four finite numbers left,top,width,height")
        if box[2] < 0 or box[3] < 0:
            raise ValueError(f"{path}: line {n}: a box needs a width and height >= 0")
        if (frame, ident) in seen:
            raise ValueError(f"{path}: line {n}: id {ident} has a box in frame {frame} already (line "
                             f"{seen[frame, ident]}); results give one box per identity and frame")
        seen[frame, ident] = n
        out.setdefault(frame, []).append((ident, *box))
    return out


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of (N, 4) and (M, 4) boxes given as left, top, width, height -> (N, M)."""
    a, b = np.asarray(a, float).reshape(-1, 4), np.asarray(b, float).reshape(-1, 4)
    ax1, ay1, bx1, by1 = a[:, :1], a[:, 1:2], b[None, :, 0], b[None, :, 1]
    ax2, ay2 = ax1 + a[:, 2:3], ay1 + a[:, 3:4]
    bx2, by2 = bx1 + b[None, :, 2], by1 + b[None, :, 3]
    iw = np.clip(np.minimum(ax2, bx2) - np.maximum(ax1, bx1), 0, None)
    ih = np.clip(np.minimum(ay2, by2) - np.maximum(ay1, by1), 0, None)
    inter = iw * ih
    union = a[:, 2:3] * a[:, 3:4] + b[None, :, 2] * b[None, :, 3] - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(union > 0, inter / union, 0.0)


def label_boxes(images, min_pixels: int = 1) -> dict:
    """Boxes of the ids of label images (0: none) in MOTChallenge's convention: frame -> [(id,
    left, top, width, height)], frames from 1 (image ``k`` of the list is frame ``k + 1``) and
    1-based pixel indices (the top-left pixel is (1, 1); a box covers the pixels ``left ..
    left + width - 1``). An id counts where it covers at least ``min_pixels`` pixels."""
    from scipy import ndimage

    out: dict = {}
    for f, img in enumerate(images, 1):
        img = np.asarray(img)
        counts = np.bincount(img.ravel().clip(0), minlength=1) if img.size else np.zeros(1, int)
        for k, sl in enumerate(ndimage.find_objects(img.clip(0)), 1):
            if sl is not None and counts[k] >= min_pixels:
                rows, cols = sl
                out.setdefault(f, []).append((k, float(cols.start + 1), float(rows.start + 1),
                                              float(cols.stop - cols.start), float(rows.stop - rows.start)))
    return out


def write_motchallenge(path, boxes: dict):
    """Boxes (frame -> [(id, left, top, width, height)]) as a MOTChallenge text file: ``frame, id,
    left, top, width, height, 1, -1, -1, -1`` per line (confidence 1, no 3D position), sorted by
    frame and id; readable by :func:`read_motchallenge` and by py-motmetrics' ``mot15-2D``."""
    lines = [f"{f},{b[0]},{b[1]:g},{b[2]:g},{b[3]:g},{b[4]:g},1,-1,-1,-1"
             for f in sorted(boxes) for b in sorted(boxes[f], key=lambda b: b[0])]
    Path(path).write_text("\n".join(lines) + ("\n" if lines else ""))


def box_scores(truth: dict, hypotheses: dict, *, iou_match: float = 0.5, per_frame: bool = False) -> dict:
    """CLEAR-MOT and identity scores of boxes with ids (MOTChallenge's protocol: a match needs
    IoU >= ``iou_match``, 0.5 by default) through py-motmetrics, with our own IoU: ``truth``
    and ``hypotheses`` map frame -> [(id, left, top, width, height)]. With ``per_frame``, also
    ``per_frame``: frame -> {objects, hypotheses, matched, misses, false_positives, switches}."""
    import motmetrics as mm

    acc = mm.MOTAccumulator(auto_id=False)
    frames = sorted(set(truth) | set(hypotheses))
    for f in frames:
        g, h = truth.get(f, []), hypotheses.get(f, [])
        iou = box_iou([x[1:] for x in g], [x[1:] for x in h]) if g and h else np.zeros((len(g), len(h)))
        acc.update([x[0] for x in g], [x[0] for x in h], np.where(iou >= iou_match, 1 - iou, np.nan), frameid=f)
    row = mm.metrics.create().compute(acc, metrics=["mota", "motp", "idf1", "idp", "idr", "recall", "precision",
                                                    "num_switches", "num_false_positives", "num_misses",
                                                    "num_objects", "num_unique_objects"], name="seq").loc["seq"]
    return {"mota": float(row["mota"]), "motp": float(row["motp"]), "idf1": float(row["idf1"]),
            "idp": float(row["idp"]), "idr": float(row["idr"]), "recall": float(row["recall"]),
            "precision": float(row["precision"]), "id_switches": int(row["num_switches"]),
            "false_positives": int(row["num_false_positives"]), "misses": int(row["num_misses"]),
            "objects": int(row["num_objects"]), "unique_objects": int(row["num_unique_objects"]), "iou_match": iou_match,
            **({"per_frame": _box_events(acc.mot_events, frames, truth, hypotheses)} if per_frame else {})}


def _box_events(events, frames, truth, hypotheses) -> dict:
    out = {f: {"objects": len(truth.get(f, [])), "hypotheses": len(hypotheses.get(f, [])), "matched": 0, "misses": 0,
               "false_positives": 0, "switches": 0} for f in frames}
    key = {"MATCH": "matched", "SWITCH": "switches", "MISS": "misses", "FP": "false_positives"}
    for (f, _), kind in events["Type"].items():
        if kind in key:
            out[f][key[kind]] += 1
    for f in out:  # a switch is a match too
        out[f]["matched"] += out[f]["switches"]
    return out
