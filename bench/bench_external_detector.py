"""Benchmark: a real, pretrained hand-landmark detector from a registry package, run as an
external program in its own virtual environment through ``track --tracker-cmd`` and scored as
keypoints (MPJPE, PCK and AUC in 3D and 2D, per keypoint).

The detector is examples/mediapipe_hands/detect.py (MediaPipe Hands 0.10.14, which needs NumPy
< 2: its own environment, ``examples/mediapipe_hands/.venv``, made here from its
requirements.txt when it is missing). The sequences: the report's rigid-motion scene before a
white background in three postures and the grasp study's six grasps from two cameras, all
640x480 stereo (``scenes``); each is generated fresh into a temporary folder. Each score's report.html is kept under ``output/bench_external_detector/``.

Usage: python bench/bench_external_detector.py [--append BENCHMARKS.md]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import benchmd

benchmd.environment(one_core=True)

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_external_detector -->"
EXAMPLE = REPO / "examples" / "mediapipe_hands"
#: label -> (scenario, overrides, hand appearances, counted in the detection goal): the rigid scene
#: scaled from 1024x768 to 640x480 with its field of view kept, 2 s, in three postures; then every
#: grasp of the study (scenarios/grasp/study.yaml, trial 0, participant 1, 4 s) seen by a camera
#: 0.5 m from the hand and by the grasp lab's camera as shipped. The model's quadric hand (before
#: issue 15) is rendered beside the realistic one on the rigid scenes and the cylinder grasp.
#: The detection goal counts the rigid and the 0.5 m rows, the issue's "closer camera where
#: needed": from the grasp lab's camera, about 1.1 m away, the hand spans about a quarter of
#: the image's width, and the detector's palm stage (run on the whole image scaled to 192 px) is at
#: the edge of its reach there (the table's last lines give both cameras' rates side by side).
RIGID = ["rig.size_px=[640,480]", "rig.focal_px=687.5", "duration_s=2.0"]
NEAR = ["rig.position_m=[0.45, -0.25, 1.05]"]
GRASP_STUDY = "scenarios/grasp/study.yaml"
APPEARANCES = ("model", "realistic")


def scenes() -> dict:
    """The benchmark's sequences (see above), the grasps read from the study's cases."""
    import yaml

    out = {"relaxed hand, rigid motion, white background": ("scenarios/tracking/white_rigid.yaml", RIGID, APPEARANCES, True),
           "open hand, rigid motion, white background": ("scenarios/tracking/white_rigid.yaml",
                                                         RIGID + ["subject.posture=open"], APPEARANCES, True),
           "pointing hand, rigid motion, white background": ("scenarios/tracking/white_rigid.yaml",
                                                             RIGID + ["subject.posture=point"], APPEARANCES, True)}
    study = yaml.safe_load((REPO / GRASP_STUDY).read_text())
    base = str(Path(GRASP_STUDY).parent / study["base"])
    for camera, cam_over, goal in (("camera 0.5 m away", NEAR, True), ("grasp-lab camera", [], False)):
        for case in study["cases"]:
            over = [f"{k}={v}" for k, v in case["set"].items()] + cam_over
            looks = APPEARANCES if case["name"] == "cylinder_cylindrical" else ("realistic",)
            out[f"{case['name'].replace('_', ' ')} grasp, {camera}"] = (base, over, looks, goal)
    return out


DIGITS = ("thumb", "index", "middle", "ring", "little")
CHAIN = ("base", "joint1", "joint2", "tip_end")  # a digit's landmarks, from the hand outwards
#: the detector's 21 landmarks (its tips are the fingertips' ends)
LANDMARKS = ["hand/wrist"] + [f"hand/{d}_{p}" for d in DIGITS for p in CHAIN]
MIN_BOX_PX = 120


def unoccluded_frames(seq_dir, camera: int = 0) -> set:
    """Frames where the hand is unoccluded in a camera and at least MIN_BOX_PX across: all 21
    landmarks inside the image, none hidden by anything but the hand itself (a landmark that is
    hidden, COCO flag 1, must have a hand part at its pixel: self-occlusion is the posture's,
    which a detector has to handle; an object or the image border in front of it is not), and
    the landmarks' box at least MIN_BOX_PX in width or height. Frame 0 is left out: the harness
    gives it to a tracker as its initialisation, and a tracker reports from frame 1 on."""
    from sim.dataset import Sequence

    s = Sequence(seq_dir)
    gt = s.groundtruth
    names = [str(n) for n in gt["keypoint_names"]]
    parts = [str(p) for p in gt["part_names"]]
    hand_part = np.array([p.startswith("hand/") for p in parts])
    sel = [names.index(n) for n in LANDMARKS]
    cam = s.camera_names[camera]
    out = set()
    for i in range(1, len(s)):
        flags = gt["keypoints_visibility"][i, camera, sel]
        uv = gt["keypoints_uv_px"][i, camera, sel]
        if (flags == 0).any() or (uv.max(0) - uv.min(0)).max() < MIN_BOX_PX:
            continue
        hidden = flags == 1
        if hidden.any():
            img = s.image(cam, "parts", i)
            px = np.rint(uv[hidden]).astype(int)
            px[:, 0] = np.clip(px[:, 0], 0, img.shape[1] - 1)
            px[:, 1] = np.clip(px[:, 1], 0, img.shape[0] - 1)
            if not hand_part[img[px[:, 1], px[:, 0]]].all():
                continue
        out.add(i)
    s.close()
    return out


def hand_box_px(seq_dir, frames: set, camera: int = 0) -> float | None:
    """Median over ``frames`` of the landmarks' box size in a camera (px, its larger side)."""
    from sim.dataset import Sequence

    s = Sequence(seq_dir)
    gt = s.groundtruth
    names = [str(n) for n in gt["keypoint_names"]]
    sel = [names.index(n) for n in LANDMARKS]
    sizes = [float((gt["keypoints_uv_px"][i, camera, sel].max(0) - gt["keypoints_uv_px"][i, camera, sel].min(0)).max())
             for i in sorted(frames)]
    s.close()
    return float(np.median(sizes)) if sizes else None


def digit_errors(results_path, seq_dir, frames: set, camera: int = 0) -> dict:
    """Mean 2D error (px) per digit in one camera over ``frames`` where the detector found the
    hand there (the wrist on its own; a digit's four landmarks averaged)."""
    from sim.dataset import Sequence

    doc = json.loads(Path(results_path).read_text())
    s = Sequence(seq_dir)
    gt = s.groundtruth
    names = [str(n) for n in gt["keypoint_names"]]
    cam = s.camera_names[camera]
    err = {d: [] for d in ("wrist", "thumb", "index", "middle", "ring", "little")}
    for fr in doc["frames"]:
        est = (fr.get("keypoints_2d_px") or {}).get(cam)
        if fr["frame"] not in frames or not est:
            continue
        for n in LANDMARKS:
            if n in est:
                e = float(np.linalg.norm(np.subtract(est[n], gt["keypoints_uv_px"][fr["frame"], camera, names.index(n)])))
                err[n.split("/")[1].split("_")[0]].append(e)
    s.close()
    return {d: (float(np.mean(v)) if v else None) for d, v in err.items()}


def seen_lengths(results_path, seq_dir, frames: set, camera: int = 0) -> dict:
    """How long the detector draws each digit in one camera, against the truth: per digit the
    median over ``frames`` (where it found the hand there) of the ratio of its landmarks'
    chain length (base, two joints, tip end; px) to the true landmarks' chain length. 1 is a
    digit drawn as long as it is; a ratio well below the fingers' says the detector sees the
    digit shorter than the others, not only displaced (the thumb's error on the grasps)."""
    from sim.dataset import Sequence

    doc = json.loads(Path(results_path).read_text())
    s = Sequence(seq_dir)
    gt = s.groundtruth
    names = [str(n) for n in gt["keypoint_names"]]
    cam = s.camera_names[camera]
    ratios = {d: [] for d in DIGITS}
    for fr in doc["frames"]:
        est = (fr.get("keypoints_2d_px") or {}).get(cam)
        if fr["frame"] not in frames or not est:
            continue
        for d in DIGITS:
            chain = [f"hand/{d}_{p}" for p in CHAIN]
            if not all(n in est for n in chain):
                continue
            true = gt["keypoints_uv_px"][fr["frame"], camera, [names.index(n) for n in chain]]
            seen = np.array([est[n] for n in chain], dtype=float)
            length = float(np.linalg.norm(np.diff(true, axis=0), axis=1).sum())
            if length > 0:
                ratios[d].append(float(np.linalg.norm(np.diff(seen, axis=0), axis=1).sum()) / length)
    s.close()
    return {d: (float(np.median(v)) if v else None) for d, v in ratios.items()}


def ensure_venv() -> Path:
    py = EXAMPLE / ".venv" / "bin" / "python"
    if not py.exists():
        print("bench_external_detector: making examples/mediapipe_hands/.venv ...", file=sys.stderr, flush=True)
        subprocess.run([sys.executable, "-m", "venv", str(EXAMPLE / ".venv")], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "-r", str(EXAMPLE / "requirements.txt")], check=True)
    return py


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--append", default=str(REPO / "BENCHMARKS.md"))
    ap.add_argument("--only", default="", help="run only the sequences whose label contains this (a trial run)")
    ap.add_argument("--looks", default=",".join(APPEARANCES), help="comma-separated hand appearances to render "
                    "(each sequence in those of its own it names)")
    a = ap.parse_args()
    sys.path.insert(0, str(REPO))
    from sim import scenario
    from sim.harness.scoring import score
    from sim.harness.tracking import track
    from sim.dataset import Sequence
    from sim.simulate import generate

    py = ensure_venv()
    version = subprocess.run([str(py), "-c", "import mediapipe, numpy; print(mediapipe.__version__, numpy.__version__)"],
                             capture_output=True, text=True, check=True).stdout.split()
    cmd = f"{py} {EXAMPLE / 'detect.py'}"
    keep = REPO / "output" / "bench_external_detector"
    keep.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="bench_extdet_"))
    rows = []
    try:
        for label, (path, extra, looks, goal) in scenes().items():
            if a.only not in label:
                continue
            for look in [x for x in looks if x in a.looks.split(",")]:
                print(f"bench_external_detector: {label}, {look} hand ...", file=sys.stderr, flush=True)
                scn = scenario.load(REPO / path, overrides=[*extra, f"subject.hand_appearance={look}"])
                name = re.sub(r"[^a-z0-9]+", "_", label.lower()).strip("_") + f"_{look}"  # e.g. cup_spherical_grasp_camera_0_5_m_away_realistic
                seq = generate(scn, tmp / name, log=lambda s: None)
                res = tmp / f"{name}.json"
                t0 = time.perf_counter()
                track(None, seq, res, tracker_cmd=cmd)
                wall = time.perf_counter() - t0
                out = keep / name
                s = score(res, out)
                doc = json.loads(res.read_text())
                n = len(doc["frames"])
                both = sum(1 for f in doc["frames"] if "keypoints_3d_m" in f)
                big = unoccluded_frames(seq)
                left = Sequence(seq).camera_names[0]
                found_big = sum(1 for f in doc["frames"] if f["frame"] in big and left in (f.get("keypoints_2d_px") or {}))
                rows.append({"label": f"{label}, {look}", "goal": goal, "frames": n, "found": n - s["lost_frames"], "both": both,
                             "big": len(big), "found_big": found_big, "wall_s": wall, "summary": s,
                             "digits_big": digit_errors(res, seq, big), "seen": seen_lengths(res, seq, big),
                             "box_px": hand_box_px(seq, big), "report": out / "report.html"})
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    lines = [MARK, "", "## An external keypoint detector through the frame protocol (bench/bench_external_detector.py)", "",
             f"MediaPipe Hands {version[0]} (pretrained on photographs; NumPy {version[1]} in its own virtual "
             "environment, `examples/mediapipe_hands/`), run by `grasp-testbed track --tracker-cmd` over 640x480 "
             "stereo hand sequences (2 s of rigid motion of a relaxed, an open and a pointing hand; each of the grasp study's six "
             "grasps, trial 0, participant 1, 4 s, with a camera 0.5 m from the hand and with the grasp lab's camera at 1.1 m), "
             "rendered with the realistic hand and, on the rigid scenes and the cylinder grasp, also with the model's quadric "
             "hand (`subject.hand_appearance: model`, before issue 15), and scored as keypoints "
             "against the testbed's 21 hand keypoints (its tips against the fingertips' ends). 3D points are its 2D landmarks triangulated from the two views (frames where both "
             "cameras found the hand). PCK2D and the 2D error are over the first camera and the second together.", "",
             "| sequence, rendered hand | frames with a hand (either camera) | of the frames where the hand is unoccluded "
             "and at least 120 px across (left camera) | both cameras | 2D error | PCK2D@10px | AUC 0-30 px "
             "| MPJPE | PCK3D@20mm | AUC 20-50 mm | time per stereo frame |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]

    def f(x, fmt, unit=""):
        return "n/a" if x is None else format(x, fmt) + unit

    for r in rows:
        s = r["summary"]
        lines.append(f"| {r['label']} | {r['found']}/{r['frames']} | {r['found_big']}/{r['big']} | {r['both']}/{r['frames']} | "
                     f"{f(s.get('error2d_mean_px'), '.1f', ' px')} | {f(s.get('pck2d_10px'), '.2f')} | "
                     f"{f(s.get('pck2d_auc_0_30px'), '.2f')} | {f(s.get('mpjpe_mm'), '.0f', ' mm')} | "
                     f"{f(s.get('pck3d_20mm'), '.2f')} | {f(s.get('pck3d_auc_20_50mm'), '.2f')} | "
                     f"{1000 * r['wall_s'] / r['frames']:.0f} ms |")
    lines += ["", f"Mean 2D error per digit (px, left camera) over the frames where the hand is unoccluded and at least "
              f"{MIN_BOX_PX} px across and the detector found it there (a digit's four landmarks averaged):", "",
              "| sequence, rendered hand | frames | wrist | thumb | index | middle | ring | little | thumb / other fingers "
              "| thumb drawn / true length (fingers') |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        means = r["digits_big"]
        cells = [f"{means[d]:.1f}" if means[d] is not None else "n/a"
                 for d in ("wrist", "thumb", "index", "middle", "ring", "little")]
        others = [means[d] for d in ("index", "middle", "ring", "little") if means[d] is not None]
        ratio = f"{means['thumb'] / (sum(others) / len(others)):.2f}" if means["thumb"] and others else "n/a"
        seen = r["seen"]
        fingers = [seen[d] for d in DIGITS[1:] if seen[d] is not None]
        drawn = f"{seen['thumb']:.2f} ({np.median(fingers):.2f})" if seen["thumb"] is not None and fingers else "n/a"
        lines.append(f"| {r['label']} | {r['found_big']} | " + " | ".join(cells) + f" | {ratio} | {drawn} |")
    ratios = []
    for r in rows:
        m = r["digits_big"]
        others = [m[d] for d in ("index", "middle", "ring", "little") if m[d] is not None]
        if r["label"].endswith("realistic") and m["thumb"] is not None and others:
            ratios.append((m["thumb"] / (sum(others) / len(others)), r["label"]))
    if ratios:
        worst, above = max(ratios), sum(x > 2 for x, _ in ratios)
        verdict = "reached in every realistic row" if not above else f"NOT reached in {above} of {len(ratios)} realistic rows"
        lines += ["", f"Goal (issue 15): on the realistic hand, the thumb's error no worse than twice the other fingers' "
                  f"(the thumb / other fingers column): {verdict}; the largest ratio {worst[0]:.2f} ({worst[1]})."]
    realistic = [r for r in rows if r["label"].endswith("realistic")]
    for goal in (True, False):
        sel = [r for r in realistic if r["goal"] == goal and r["big"]]
        n_big, n_found = sum(r["big"] for r in sel), sum(r["found_big"] for r in sel)
        if not n_big:
            continue
        rates = [(r["found_big"] / r["big"], r["label"]) for r in sel]
        lo, hi = min(rates), max(rates)
        box = np.median([r["box_px"] for r in sel])
        rate = f"{n_found}/{n_big} = {100 * n_found / n_big:.0f} %"
        spread = f"per sequence from {100 * lo[0]:.0f} % ({lo[1]}) to {100 * hi[0]:.0f} %; the hand's box {box:.0f} px (median over the sequences' medians)"
        if goal:
            lines += ["", f"Goal (issue 15): the realistic hand detected in at least 90 % of the frames where it is unoccluded "
                      f"and at least {MIN_BOX_PX} px across, on the rigid scenes and with the camera 0.5 m from the grasping hand: "
                      f"{rate} ({'reached' if n_found >= 0.9 * n_big else 'NOT reached'}); {spread}."]
        else:
            lines += ["", f"Not in the goal, the same grasps from the grasp lab's camera, 1.1 m from the hand: {rate}; {spread}. "
                      "There the hand spans about a quarter of the image's width, and the detector's palm stage, which "
                      "scales the whole image to 192 px, is at the edge of its reach; in video mode the detector tracks a "
                      "hand once it has found one, so whether a reaching hand is found there depends on the frames before. "
                      "The goal counts the issue's closer camera instead."]
    lines += ["", "Drawn / true length: the median over those frames of the detector's landmark chain per digit "
              "(base, two joints, tip end; px) over the true chain's, the fingers' in brackets (their median). A thumb "
              "drawn much shorter than the fingers is a thumb the detector compresses towards its base, not one it "
              "misplaces."]
    lines += ["", "n/a: not measured (3D only where both cameras found the hand in some frame). "
              "Misses count as failures at every threshold (FORMAT.md). Unoccluded: every landmark inside the left "
              "image and none hidden by anything but the hand itself (self-occlusion is the posture's, which a "
              "detector must handle; an object in front of the hand is not). The model rows render the tracker's "
              "quadric hand, the realistic rows the default hand. The report.html pages (worst frames with the "
              f"estimate over the image) are written to `{keep.relative_to(REPO)}/`.", ""]
    path = benchmd.replace_section(a.append, MARK, lines)
    print(f"appended to {path}")


if __name__ == "__main__":
    main()
