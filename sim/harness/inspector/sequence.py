"""What the sequence viewer (``grasp-testbed view SEQUENCE [--results RESULTS.json]``) shows of
one frame and one camera, read from the dataset folder:

- the RGB image, optionally with the part segmentation blended over it;
- the truth: every keypoint in the image with its COCO visibility flag
  (``keypoints_visibility``: 2 visible, 1 occluded; older sequences without the flag use
  ``keypoints_unoccluded``), and the box of every part present (``part_bbox_px``);
- a tracker's estimate in that camera (the results file's, through
  :class:`sim.harness.report.ResultsDrawer`, as the score report draws it);
- per frame, the error the score report ranks frames by (:func:`sim.harness.report.frame_badness`:
  the mean keypoint error in mm for hand trackers, misses plus false positives for blob
  trackers, a lost frame as no value), from the ``scores.json`` that ``grasp-testbed score``
  wrote beside the results when there is one, else scored afresh into a temporary folder
  (the user's folders are not written).
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

from ...visibility import stored_flags
from .live import encode_jpeg


class SequenceView:
    def __init__(self, path, results=None):
        from ...dataset import Sequence

        self.seq = Sequence(path)
        self.path = Path(path)
        self.results_path = Path(results) if results else None
        self.res = None
        self.drawer = None
        self.errors: dict = {}
        self.failed: set = set()
        if self.results_path is not None:
            self._load_results()

    @property
    def camera_names(self) -> list[str]:
        return self.seq.camera_names

    def _load_results(self):
        from ..report import ResultsDrawer, frame_badness
        from ..scoring import read_results, score

        p = self.results_path
        self.res = read_results(p, self.path)
        self.drawer = ResultsDrawer(self.res, p, self.seq)
        beside = p.with_suffix("") / "scores.json"
        if beside.is_file():
            doc = json.loads(beside.read_text())
        else:
            with tempfile.TemporaryDirectory(prefix="grasp-view-") as tmp:
                score(p, tmp)
                doc = json.loads((Path(tmp) / "scores.json").read_text())
        self.errors, self.failed = frame_badness(self.res, doc, self.seq)

    def meta(self) -> dict:
        gt = self.seq.groundtruth
        n = len(self.seq)
        errors = None
        if self.res is not None:
            errors = [None if i not in self.errors or not np.isfinite(self.errors[i]) else float(self.errors[i])
                      for i in range(n)]
        kind = (self.res or {}).get("kind", "hand")
        unit = {"hand": "mm (mean keypoint error)", "keypoints": "mm (mean 3D error) or px",
                "blobs": "misses + false positives"}.get(kind, "")
        return {"sequence": str(self.path.resolve()), "frames": n, "cameras": self.camera_names,
                "fps": float(self.seq.meta.get("camera_fps", 30.0)), "time_s": [float(t) for t in gt["time_s"]],
                "has_parts": "parts" in self.seq.meta["images"],
                "results": None if self.res is None else {"path": str(self.results_path.resolve()),
                                                          "tracker": self.res.get("tracker"), "kind": kind},
                "errors": errors, "error_unit": unit, "failed": sorted(int(i) for i in self.failed)}

    def frame(self, i: int, camera: str, parts: bool = False) -> dict:
        from ..report import PALETTE

        n = len(self.seq)
        if not 0 <= i < n:
            raise IndexError(f"frame {i} is not in the sequence (0..{n - 1})")
        if camera not in self.camera_names:
            raise KeyError(f"camera {camera!r} is not one of {', '.join(self.camera_names)}")
        c = self.camera_names.index(camera)
        img = self.seq.image(camera, "rgb", i)
        gt = self.seq.groundtruth
        names = [str(x) for x in gt["keypoint_names"]]
        part_names = [str(x) for x in gt["part_names"]]
        if parts and "parts" in self.seq.meta["images"]:
            lab = self.seq.image(camera, "parts", i)
            m = lab > 0
            img = img.copy()
            img[m] = (0.45 * img[m] + 0.55 * PALETTE[(lab[m].astype(int) - 1) % len(PALETTE)]).astype(np.uint8)
        flag = stored_flags(gt, i, c)
        uv = gt["keypoints_uv_px"][i, c]
        kps = [{"name": names[k], "uv": [round(float(uv[k, 0]), 2), round(float(uv[k, 1]), 2)], "visibility": int(flag[k])}
               for k in range(len(names)) if flag[k] > 0]
        boxes = []
        if "part_bbox_px" in gt:
            for p, b in enumerate(gt["part_bbox_px"][i, c]):
                if b[0] >= 0 and part_names[p] not in ("background", ""):
                    boxes.append({"part": part_names[p], "box": [int(x) for x in b]})
        est, why, err = None, None, None
        if self.drawer is not None:
            uv_e = self.drawer.estimate_uv(i, c)
            fr = self.drawer.frames.get(i)
            if uv_e is not None:
                ok = np.isfinite(uv_e).all(1)
                est = np.round(uv_e[ok], 2).tolist()
            else:
                why = "not in the results" if fr is None else ("lost: " + str(fr["lost"]) if "lost" in fr else "nothing in this camera")
            e = self.errors.get(i)
            err = None if e is None or not np.isfinite(e) else float(e)
        return {"frame": i, "camera": camera, "time_s": float(gt["time_s"][i]), "width": int(img.shape[1]),
                "height": int(img.shape[0]), "image": encode_jpeg(img), "keypoints": kps, "boxes": boxes,
                "estimate": est, "estimate_missing": why, "error": err, "failed": i in self.failed}

    def close(self):
        self.seq.close()
