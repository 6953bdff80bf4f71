"""Scores of a keypoint tracker or detector as the field reports them, pure functions of the
estimates and the truth.

Which keypoints count: those the results name (by the sequence's keypoint names, e.g.
``hand/index_tip``) in any frame; a frame reported lost, or a named keypoint missing from a
frame, counts as a failure at every threshold (it is in the denominators, never under a
threshold).

- **3D** (``keypoints_3d_m``): MPJPE, the mean Euclidean error over (frame, keypoint) pairs in
  mm; PCK at each threshold of :data:`PCK3D_MM` (the share of pairs within it); and the AUC of
  the PCK curve over 20-50 mm (the hand-pose literature's range), the mean of PCK at 20, 25,
  ..., 50 mm.
- **2D** (``keypoints_2d_px``, per camera): the mean image error in px over the pairs whose true
  keypoint is in that camera's image; PCK at each threshold of :data:`PCK2D_PX`; AUC over 0-30 px
  (the mean of PCK at 0, 1, ..., 30 px).
- **Per keypoint** and **per visibility class**: the same errors split by keypoint name and by
  the truth's visibility (in 2D: in that camera; in 3D: in at least one camera): COCO's flag
  ``keypoints_visibility == 2`` (:mod:`sim.visibility`: the camera sees the keypoint or the
  front of its joint), or ``keypoints_unoccluded`` for sequences written before that flag.
"""

from __future__ import annotations

import numpy as np

PCK3D_MM = tuple(range(0, 101, 5))
AUC3D_MM = tuple(range(20, 51, 5))
PCK2D_PX = tuple(range(0, 31))
AUC2D_PX = tuple(range(0, 31))


def _pck(errors, thresholds) -> dict:
    e = np.asarray(errors, float)  # inf for failures
    return {t: float((e <= t).mean()) if len(e) else None for t in thresholds}


def _stats(errors, thresholds, auc_range, unit: str) -> dict:
    e = np.asarray(errors, float)
    finite = e[np.isfinite(e)]
    pck = _pck(e, thresholds)
    auc = float(np.mean([pck[t] for t in auc_range])) if len(e) else None
    return {f"mean_{unit}": float(finite.mean()) if len(finite) else None, "pairs": int(len(e)),
            "failures": int((~np.isfinite(e)).sum()), "pck": pck, "auc": auc}


def keypoint_scores(estimates: list, truth: dict, names: list[str], cameras: list[str]) -> dict:
    """Scores (module docstring).

    Args:
        estimates: per scored frame, None (lost) or a dict with optional ``keypoints_3d_m``
            ({name: (3,)}) and ``keypoints_2d_px`` ({camera: {name: (2,)}}).
        truth: per scored frame (same order), arrays of the ground truth restricted to those
            frames: ``world`` (F, K, 3) m, ``uv`` (F, C, K, 2) px, ``in_image`` (F, C, K),
            ``unoccluded`` (F, C, K), indexed by ``names`` and ``cameras``.
        names: the sequence's keypoint names (the K axis); cameras: the C axis.
    """
    index = {n: k for k, n in enumerate(names)}
    asked3 = sorted({n for e in estimates if e for n in (e.get("keypoints_3d_m") or {})})
    asked2 = sorted({n for e in estimates if e for v in (e.get("keypoints_2d_px") or {}).values() for n in v})
    unknown = sorted(set(asked3 + asked2) - set(index))
    if unknown:
        raise ValueError(f"keypoints the sequence does not have: {', '.join(unknown[:5])}"
                         f"{' ...' if len(unknown) > 5 else ''} (it has e.g. {', '.join(names[:4])})")
    e3 = {n: [] for n in asked3}
    vis3 = {True: [], False: []}
    e2 = {n: [] for n in asked2}
    vis2 = {True: [], False: []}
    for f, est in enumerate(estimates):
        for n in asked3:
            k = index[n]
            p = None if est is None else (est.get("keypoints_3d_m") or {}).get(n)
            err = 1000 * float(np.linalg.norm(np.asarray(p, float) - truth["world"][f, k])) if p is not None else np.inf
            e3[n].append(err)
            vis3[bool(truth["unoccluded"][f, :, k].any())].append(err)
        for c, cam in enumerate(cameras):
            for n in asked2:
                k = index[n]
                if not truth["in_image"][f, c, k]:
                    continue
                p = None if est is None else ((est.get("keypoints_2d_px") or {}).get(cam) or {}).get(n)
                err = float(np.linalg.norm(np.asarray(p, float) - truth["uv"][f, c, k])) if p is not None else np.inf
                e2[n].append(err)
                vis2[bool(truth["unoccluded"][f, c, k])].append(err)
    out = {"keypoints_3d": asked3, "keypoints_2d": asked2}
    if asked3:
        out |= _summary("3d", e3, vis3, PCK3D_MM, AUC3D_MM, "mm", {"mpjpe_mm": "mean", "pck3d_20mm": 20,
                                                                   "pck3d_auc_20_50mm": "auc"})
    if asked2:
        out |= _summary("2d", e2, vis2, PCK2D_PX, AUC2D_PX, "px", {"error2d_mean_px": "mean", "pck2d_10px": 10,
                                                                   "pck2d_auc_0_30px": "auc"})
    return out


def _summary(dim: str, errors: dict, by_visibility: dict, thresholds, auc_range, unit: str, headline: dict) -> dict:
    """The summary entries of one dimension: the headline figures (``name: "mean" | "auc" |
    threshold``), the PCK curve, the failures, and the breakdowns per keypoint and visibility."""
    s = _stats([x for v in errors.values() for x in v], thresholds, auc_range, unit)
    pick = {"mean": s[f"mean_{unit}"], "auc": s["auc"]}
    out = {name: pick[what] if isinstance(what, str) else s["pck"][what] for name, what in headline.items()}
    return out | {f"pck{dim}": s["pck"], f"missing_{dim}": s["failures"],
                  f"per_keypoint_{dim}": {n: _stats(e, thresholds, auc_range, unit)[f"mean_{unit}"]
                                          for n, e in errors.items()},
                  f"per_visibility_{dim}": {("unoccluded" if v else "occluded"): _stats(x, thresholds, auc_range, unit)
                                            for v, x in by_visibility.items() if x}}
