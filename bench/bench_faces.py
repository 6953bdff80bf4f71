"""Benchmark: does a pretrained face detector find the synthetic people's faces?

MediaPipe Face Detection (examples/mediapipe_faces/detect_faces.py, in the MediaPipe example's
own virtual environment) on the left camera of body scenes seen by the robot head: the person
waving (scenarios/body/wave.yaml), the two people (scenarios/blobs/two_people.yaml) and the
five persons of models/humanoid/ (wave.yaml with subject.person 1-5). A face counts as
*frontal* in a frame where its ``face_center`` keypoint is visible (COCO flag 2) and the head
faces the camera within 45 degrees (the angle between the head's forward axis and the direction
to the camera); it counts as *found* where a detected box contains that keypoint's pixel, with
both detector models (0: short range, 1: full range, the better of the two reported per scene).

Usage: python bench/bench_faces.py [--append BENCHMARKS.md]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import benchmd

benchmd.environment(one_core=True)

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_faces -->"
SCENES = {**{f"wave, person {p}": ("scenarios/body/wave.yaml", [f"subject.person={p}", "duration_s=3.0"])
             for p in range(1, 6)},
          "two people": ("scenarios/blobs/two_people.yaml", ["duration_s=3.0"])}
FRONTAL_DEG = 45.0


def frontal_faces(seq_dir) -> dict:
    """frame -> [(u, v)] of the faces that are frontal in the left camera (module docstring)."""
    from sim.dataset import Sequence

    s = Sequence(seq_dir)
    gt = s.groundtruth
    names = [str(n) for n in gt["keypoint_names"]]
    bodies = [str(b) for b in gt["body_names"]]
    out = {}
    for prefix in [str(p) for p in gt["people_prefixes"]]:
        k = names.index(prefix + "face_center")
        hb = bodies.index(prefix + "head")
        for i in range(len(s)):
            if gt["keypoints_visibility"][i, 0, k] != 2:
                continue
            q = gt["body_quat_wxyz"][i, hb]
            w, x, y, z = q
            fwd = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])  # head's x axis
            cam = gt["camera_world_from_cam"][i, 0, :3, 3]
            to_cam = cam - gt["keypoints_world_m"][i, k]
            cosang = fwd @ to_cam / np.linalg.norm(to_cam)
            if cosang >= np.cos(np.radians(FRONTAL_DEG)):
                out.setdefault(i, []).append(tuple(gt["keypoints_uv_px"][i, 0, k]))
    s.close()
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--append", default=str(REPO / "BENCHMARKS.md"))
    a = ap.parse_args()
    sys.path.insert(0, str(REPO))
    sys.path.insert(0, str(REPO / "bench"))
    from bench_external_detector import ensure_venv

    from sim import scenario
    from sim.simulate import generate

    py = ensure_venv()
    tmp = Path(tempfile.mkdtemp(prefix="bench_faces_"))
    rows = []
    try:
        for label, (path, overrides) in SCENES.items():
            print(f"bench_faces: {label} ...", file=sys.stderr, flush=True)
            seq = generate(scenario.load(REPO / path, overrides=overrides), tmp / f"s{len(rows)}", log=lambda s: None)
            truth = frontal_faces(seq)
            best = None
            for model in (0, 1):
                r = subprocess.run([str(py), str(REPO / "examples/mediapipe_faces/detect_faces.py"), str(seq),
                                    "--model", str(model)], capture_output=True, text=True, check=True)
                det = {f["frame"]: f["faces"] for f in json.loads(r.stdout.splitlines()[-1])["frames"]}
                found = sum(1 for i, faces in truth.items() for (u, v) in faces
                            if any(b[0] <= u <= b[2] and b[1] <= v <= b[3] for b in det.get(i, [])))
                total = sum(len(f) for f in truth.values())
                if best is None or found > best[1]:
                    best = (model, found, total)
            rows.append((label, *best))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    found_all, total_all = sum(r[2] for r in rows), sum(r[3] for r in rows)
    lines = [MARK, "", "## A pretrained face detector on the synthetic people (bench/bench_faces.py)", "",
             "MediaPipe Face Detection (0.10.14, in the MediaPipe example's virtual environment) on the left "
             "robot-head camera (640x480) of body scenes, 3 s each at 30 fps. Frontal: the face-centre keypoint is "
             f"visible and the head faces the camera within {FRONTAL_DEG:g} degrees; found: a detected box contains it.", "",
             "| scene | detector model | frontal faces found |", "|---|---:|---:|"]
    for label, model, found, total in rows:
        lines.append(f"| {label} | {model} | {found}/{total} ({100 * found / max(total, 1):.0f} %) |")
    rate = found_all / max(total_all, 1)
    lines += ["", f"All: {found_all}/{total_all} = {100 * rate:.1f} %. Goal (issue 15): at least 90 %. "
              + ("Reached." if rate >= 0.9 else "NOT reached."), ""]
    out = benchmd.replace_section(a.append, MARK, lines)
    print(f"appended to {out}")


if __name__ == "__main__":
    main()
