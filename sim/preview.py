"""Preview image of a sequence frame: left and right side by side with the ground truth
drawn on top (keypoints by COCO's visibility flag ``keypoints_visibility``: green visible, red
occluded (:mod:`sim.visibility`; ``keypoints_unoccluded`` in sequences without the flag); object
boxes from the projected 3D bounding boxes in yellow, with the object's name). The keypoints are
all of ``keypoint_names``: the hand's, the objects' (a cup's centre, rim and handle) and the
furniture's (a table's four corners: of the grasp scenes' table the far corners are in view, one
a lone dot at the table's edge)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .dataset import Sequence


def draw_frame(seq: Sequence, index: int) -> np.ndarray:
    gt = seq.groundtruth
    names = list(gt["object_names"])
    panels = []
    for c, cam in enumerate(seq.camera_names):
        img = seq.image(cam, "rgb", index)[..., ::-1].copy()  # BGR for OpenCV drawing
        uv = gt["keypoints_uv_px"][index, c]
        vis = (gt["keypoints_visibility"][index, c] == 2) if "keypoints_visibility" in gt else gt["keypoints_unoccluded"][index, c]
        inside = gt["keypoints_in_image"][index, c]
        for (u, v), ok, on in zip(uv, vis, inside):
            if on:
                cv2.circle(img, (int(round(u)), int(round(v))), 3, (0, 200, 0) if ok else (0, 0, 255), -1, cv2.LINE_AA)
        for o, name in enumerate(names):
            box = gt["object_box_px"][index, c, o]
            if np.isfinite(box).all():
                p0, p1 = tuple(int(round(x)) for x in box[:2]), tuple(int(round(x)) for x in box[2:])
                cv2.rectangle(img, p0, p1, (0, 220, 255), 1, cv2.LINE_AA)
                cv2.putText(img, name, (p0[0], max(12, p0[1] - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 220, 255), 1, cv2.LINE_AA)
        t = float(gt["time_s"][index])
        cv2.putText(img, f"{cam}  frame {index}  t={t:.3f} s", (8, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        panels.append(img)
    return np.concatenate(panels, axis=1)


def write_preview(seq_dir, out_png=None, index: int | None = None) -> Path:
    seq = Sequence(seq_dir)
    try:
        index = len(seq) - 1 if index is None else index
        if not 0 <= index < len(seq):
            raise ValueError(f"{seq_dir}: frame {index} is out of range (0..{len(seq) - 1})")
        out = Path(out_png) if out_png else Path(str(seq.path) + "_preview.png")
        if out.suffix.lower() != ".png":
            raise ValueError(f"{out}: the preview is a PNG file; give a name ending in .png")
        try:
            ok = cv2.imwrite(str(out), draw_frame(seq, index))
        except cv2.error:
            ok = False
        if not ok:
            raise OSError(f"{out}: cannot write the preview image (does its folder exist?)")
        return out
    finally:
        seq.close()
