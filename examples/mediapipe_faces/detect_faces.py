"""A pretrained face detector (MediaPipe Face Detection, short range, trained on photographs) over
a sequence's images: for every frame of one camera, the detected faces' boxes in pixels.

    examples/mediapipe_hands/.venv/bin/python examples/mediapipe_faces/detect_faces.py SEQUENCE [--camera left]

It runs in the MediaPipe example's own environment (examples/mediapipe_hands/requirements.txt)
and prints one JSON object: ``{"frames": [{"frame": i, "faces": [[u0, v0, u1, v1, score], ...]}]}``
(pixel centres at integers, as the testbed's). It reads only the images, never the truth.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("sequence")
    ap.add_argument("--camera", default="left")
    ap.add_argument("--model", type=int, default=0, choices=(0, 1), help="0: faces within 2 m, 1: within 5 m")
    a = ap.parse_args()
    import mediapipe as mp

    frames = []
    with mp.solutions.face_detection.FaceDetection(model_selection=a.model, min_detection_confidence=0.5) as det:
        for path in sorted((Path(a.sequence) / a.camera / "rgb").glob("*.png")):
            img = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
            h, w = img.shape[:2]
            r = det.process(img)
            faces = []
            for d in r.detections or []:
                b = d.location_data.relative_bounding_box
                faces.append([b.xmin * w - 0.5, b.ymin * h - 0.5, (b.xmin + b.width) * w - 0.5,
                              (b.ymin + b.height) * h - 0.5, float(d.score[0])])
            frames.append({"frame": int(path.stem), "faces": faces})
    print(json.dumps({"frames": frames}))


if __name__ == "__main__":
    main()
