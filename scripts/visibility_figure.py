"""docs/visibility.png: the keypoint visibility flag of FORMAT.md drawn on three frames (a grasping
hand seen close, an open hand, and a person turned sideways): green visible (flag 2), red
occluded (flag 1), each crop enlarged around the subject.

Usage: python scripts/visibility_figure.py [-o docs/visibility.png]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

#: label -> (scenario, overrides, frame from the end, keypoint prefix)
SHOTS = {
    "grasp (camera 0.45 m away)": ("scenarios/grasp/cylinder_cylindrical.yaml",
                                   ["duration_s=2.8", "camera_fps=10", "rig.position_m=[0.45, -0.25, 1.05]"], "hand/"),
    "open hand": ("scenarios/grasp/hand_still.yaml", ["duration_s=0.2", "camera_fps=10", "rig.position_m=[0.45, -0.25, 1.05]"],
                  "hand/"),
    "person turned 90 degrees": ("scenarios/body/wave.yaml",
                                 ["duration_s=2.5", "camera_fps=10", "subject.motions=[{type: stance, duration_s: 0.5}, "
                                  "{type: turn, duration_s: 1.0, yaw_deg: 90}, {type: wave, arm: right, duration_s: 1.0}]"],
                                 "person/"),
}


def crop(seq, prefix: str, index: int, size=(360, 360)) -> np.ndarray:
    gt = seq.groundtruth
    names = [str(n) for n in gt["keypoint_names"]]
    sel = [k for k, n in enumerate(names) if n.startswith(prefix) and "sensor_" not in n]
    img = seq.image(seq.camera_names[0], "rgb", index)[..., ::-1].copy()
    uv = gt["keypoints_uv_px"][index, 0, sel]
    flag = gt["keypoints_visibility"][index, 0, sel]
    inside = flag > 0
    lo, hi = uv[inside].min(0), uv[inside].max(0)
    pad = 0.25 * max(hi - lo) + 10
    x0, y0 = np.maximum((lo - pad).astype(int), 0)
    x1, y1 = np.minimum((hi + pad).astype(int), [img.shape[1] - 1, img.shape[0] - 1])
    s = min(size[0] / (x1 - x0), size[1] / (y1 - y0))
    out = cv2.resize(img[y0:y1, x0:x1], (int((x1 - x0) * s), int((y1 - y0) * s)), interpolation=cv2.INTER_CUBIC)
    for (u, v), f in zip(uv, flag):
        if f:
            cv2.circle(out, (int((u - x0) * s), int((v - y0) * s)), 5, (0, 200, 0) if f == 2 else (0, 0, 255), -1, cv2.LINE_AA)
    canvas = np.full((size[1], size[0], 3), 255, np.uint8)
    canvas[:out.shape[0], :out.shape[1]] = out[:size[1], :size[0]]
    return canvas


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("-o", "--output", default=str(REPO / "docs" / "visibility.png"))
    a = ap.parse_args()
    from sim import scenario
    from sim.dataset import Sequence
    from sim.simulate import generate

    tiles = []
    with tempfile.TemporaryDirectory() as tmp:
        for n, (label, (path, overrides, prefix)) in enumerate(SHOTS.items()):
            seq_dir = generate(scenario.load(REPO / path, overrides=overrides), Path(tmp) / f"s{n}", log=lambda s: None)
            seq = Sequence(seq_dir)
            tile = crop(seq, prefix, len(seq) - 1)
            cv2.putText(tile, label, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
            tiles.append(tile)
            seq.close()
    img = np.concatenate(tiles, axis=1)
    legend = np.full((28, img.shape[1], 3), 255, np.uint8)
    cv2.circle(legend, (14, 14), 6, (0, 200, 0), -1, cv2.LINE_AA)
    cv2.putText(legend, "visible (2)", (26, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.circle(legend, (140, 14), 6, (0, 0, 255), -1, cv2.LINE_AA)
    cv2.putText(legend, "inside the image, occluded (1)", (152, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.imwrite(a.output, np.concatenate([img, legend], axis=0))
    print(a.output)


if __name__ == "__main__":
    main()
