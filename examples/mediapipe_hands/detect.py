"""A pretrained hand-landmark detector (MediaPipe Hands, trained on real photographs) as an
external tracker of the testbed: a program in its own virtual environment that speaks the
frame protocol of FORMAT.md on its standard input and output.

    python3 -m venv examples/mediapipe_hands/.venv
    examples/mediapipe_hands/.venv/bin/pip install -r examples/mediapipe_hands/requirements.txt
    .venv/bin/grasp-testbed track --tracker-cmd \\
        'examples/mediapipe_hands/.venv/bin/python examples/mediapipe_hands/detect.py' SEQUENCE -o R.json
    .venv/bin/grasp-testbed score R.json

What it reports, per frame (kind ``keypoints``):

- ``keypoints_2d_px``: in every camera where MediaPipe finds a hand, its 21 landmarks under the
  testbed's names (MediaPipe's order is the testbed's: the wrist, then per digit thumb to little
  the base, two joints and the tip; the thumb's base is its carpometacarpal joint, a finger's its
  knuckle; a tip is the fingertip's end, ``DIGIT_tip_end``). MediaPipe gives coordinates normalised to the image, 0 at the left edge of the first
  pixel; the testbed puts pixel centres at integers, so u = x W - 0.5, v = y H - 0.5.
- ``keypoints_3d_m``: where both cameras found the hand, each landmark triangulated from the two
  views with the calibration the harness sent (lens undone by ``cv2.undistortPoints``, linear
  triangulation by ``cv2.triangulatePoints``), in the world frame.
- ``confidence``: MediaPipe's handedness score of the detection, for every landmark.
- ``lost`` where no camera found a hand.

It runs MediaPipe in video mode (one detector per camera, tracking between frames), with one hand
at most; ``--static`` detects every frame afresh. It never sees the ground truth.
"""

from __future__ import annotations

import argparse
import json
import sys

import cv2
import numpy as np

#: MediaPipe's 21 landmarks under the testbed's names; its tips are on the fingertips' ends,
#: which the testbed's truth has as ``DIGIT_tip_end`` (``DIGIT_tip`` is the tip sphere's centre).
NAMES = ["hand/wrist"] + [f"hand/{d}_{p}" for d in ("thumb", "index", "middle", "ring", "little")
                          for p in ("base", "joint1", "joint2", "tip_end")]


def camera_matrices(rig):
    out = {}
    for cam in rig["cameras"]:
        world_from_cam = np.asarray(cam["world_from_cam"], float)
        cam_from_world = np.linalg.inv(world_from_cam)
        out[cam["name"]] = {"K": np.asarray(cam["K"], float), "dist": np.asarray(cam["dist"], float),
                            "P": cam_from_world[:3, :]}
    return out


def triangulate(cams, uv_a, uv_b, a, b):
    """(21, 3) world points from the same landmarks seen in cameras a and b (distorted pixels)."""
    na = cv2.undistortPoints(uv_a.reshape(-1, 1, 2), cams[a]["K"], cams[a]["dist"]).reshape(-1, 2)
    nb = cv2.undistortPoints(uv_b.reshape(-1, 1, 2), cams[b]["K"], cams[b]["dist"]).reshape(-1, 2)
    X = cv2.triangulatePoints(cams[a]["P"], cams[b]["P"], na.T, nb.T)
    return (X[:3] / X[3]).T


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--static", action="store_true", help="detect every frame afresh (no tracking)")
    ap.add_argument("--complexity", type=int, default=1, choices=(0, 1), help="MediaPipe's model complexity")
    a = ap.parse_args()
    import mediapipe as mp

    detectors, cams = {}, {}
    for line in sys.stdin:
        msg = json.loads(line)
        if msg["type"] == "hello":
            out = {"kind": "keypoints", "needs": "hand", "name": "mediapipe-hands",
                   "params": {"mediapipe": mp.__version__, "static": a.static, "complexity": a.complexity}}
        elif msg["type"] == "reset":
            cams = camera_matrices(msg["rig"])
            for d in detectors.values():
                d.close()
            detectors = {name: mp.solutions.hands.Hands(static_image_mode=a.static, max_num_hands=1,
                                                        model_complexity=a.complexity, min_detection_confidence=0.5,
                                                        min_tracking_confidence=0.5) for name in cams}
            out = {"ok": True}
        elif msg["type"] == "frame":
            if msg.get("rig"):
                cams = camera_matrices(msg["rig"])
            found, score = {}, {}
            for name, path in msg["images"].items():
                img = cv2.cvtColor(cv2.imread(path), cv2.COLOR_BGR2RGB)
                h, w = img.shape[:2]
                r = detectors[name].process(img)
                if r.multi_hand_landmarks:
                    lm = r.multi_hand_landmarks[0].landmark
                    found[name] = np.array([[p.x * w - 0.5, p.y * h - 0.5] for p in lm], float)
                    score[name] = float(r.multi_handedness[0].classification[0].score)
            if not found:
                out = {"lost": "no hand found in any camera"}
            else:
                out = {"keypoints_2d_px": {c: dict(zip(NAMES, uv.tolist())) for c, uv in found.items()},
                       "confidence": dict.fromkeys(NAMES, min(score.values()))}
                if len(found) >= 2:
                    ca, cb = list(found)[:2]
                    out["keypoints_3d_m"] = dict(zip(NAMES, triangulate(cams, found[ca], found[cb], ca, cb).tolist()))
        else:
            break
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
