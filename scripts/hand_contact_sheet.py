"""docs/hands_contact_sheet.png: the rendered (realistic) hand of participants 1-5 in the open
posture and holding a pinch, a cylindrical and a spherical grasp, each the left camera's frame
at 2.8 s of the trial (the hold), seen from 0.5 m; one row per posture, one column per
participant.

Usage: python scripts/hand_contact_sheet.py [-o docs/hands_contact_sheet.png]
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

BASE = "scenarios/grasp/cylinder_cylindrical.yaml"
CLOSE = ["rig.position_m=[0.45, -0.25, 1.05]", "duration_s=2.8", "camera_fps=5"]
ROWS = {
    "open": ("scenarios/grasp/hand_still.yaml", ["rig.position_m=[0.45, -0.25, 1.05]", "duration_s=0.4", "camera_fps=5"]),
    "pinch (matchbox)": (BASE, CLOSE + ["objects.0.type=matchbox", "objects.0.name=matchbox", "subject.grasp.type=pinch",
                                        "subject.grasp.object=matchbox"]),
    "cylindrical (cylinder)": (BASE, CLOSE),
    "spherical (cup)": (BASE, CLOSE + ["objects.0.type=cup", "objects.0.name=cup", "subject.grasp.type=spherical",
                                       "subject.grasp.object=cup"]),
}
TILE = (240, 200)


def tile(seq, label: str) -> np.ndarray:
    gt = seq.groundtruth
    i = len(seq) - 1
    parts = [str(p) for p in gt["part_names"]]
    ids = [k for k, p in enumerate(parts) if p.startswith("hand/") and p not in ("hand/forearm", "hand/sleeve")]
    mask = np.isin(seq.image("left", "parts", i), ids)
    img = seq.image("left", "rgb", i)[..., ::-1]
    ys, xs = np.nonzero(mask)
    cx, cy = (xs.min() + xs.max()) / 2, (ys.min() + ys.max()) / 2
    half = 0.65 * max(xs.max() - xs.min(), ys.max() - ys.min()) + 10
    x0, y0 = int(max(cx - half * 1.2, 0)), int(max(cy - half, 0))
    x1, y1 = int(min(cx + half * 1.2, img.shape[1])), int(min(cy + half, img.shape[0]))
    out = cv2.resize(img[y0:y1, x0:x1], TILE, interpolation=cv2.INTER_AREA)
    cv2.putText(out, label, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("-o", "--output", default=str(REPO / "docs" / "hands_contact_sheet.png"))
    a = ap.parse_args()
    from sim import scenario
    from sim.dataset import Sequence
    from sim.simulate import generate

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for r, (name, (path, overrides)) in enumerate(ROWS.items()):
            tiles = []
            for p in range(1, 6):
                print(f"contact sheet: {name}, participant {p}", file=sys.stderr, flush=True)
                scn = scenario.load(REPO / path, overrides=[*overrides, f"subject.participant={p}"])
                seq = Sequence(generate(scn, Path(tmp) / f"r{r}p{p}", log=lambda s: None))
                tiles.append(tile(seq, f"{name}, participant {p}"))
                seq.close()
            rows.append(np.concatenate(tiles, axis=1))
    cv2.imwrite(a.output, np.concatenate(rows, axis=0))
    print(a.output)


if __name__ == "__main__":
    main()
