"""Benchmark: the skin-blob tracker on a moving robot head and with people at a distance
(report section 2.3; issue: camera motion and scale), through ``run_study`` (the ``grasp-testbed
study`` command).

- ``scenarios/studies/blobs_camera_motion.yaml`` (the default skin-blob scene, the head panning
  20 degrees from 2 s at 0 to 160 deg/s), tracked three ways over the same sequences:
  the report's still-camera tracker (``--param camera_motion=none``), the same with the finer
  colour cells (``--param skin_bins=64``, which alone keeps the uncovered wall out of the skin
  cells), the default with the declared odometry, and the default without it
  (``--no-odometry``: global motion detected, colour alone until the background is learned
  again);
- ``scenarios/studies/two_people_distance.yaml`` (a second person 1.5 to 4 m away), with the
  fixed area filter (``--param scale=fixed``) and the depth-scaled one (``--param scale=depth``),
  each with the default skin model (32 chroma cells a side) and a finer one
  (``--param skin_bins=64``).

Skin models from training sequences of the base scenes with seed 7 (3 s), as bench_studies.
``-j 2`` workers, BLAS on one thread per task; the studies go to ``output/blob_camera/``
(resumable).

Usage: python bench/bench_blob_camera.py [--append BENCHMARKS.md] [-j 2]
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import benchmd

benchmd.environment(one_core=True)

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_blob_camera -->"
#: label -> (set file, training scene, params, odometry, shared sequences folder)
RUNS = {
    "pan: still-camera tracker (camera_motion=none)": ("blobs_camera_motion.yaml", "scenarios/blobs/face_hands.yaml",
                                                        {"camera_motion": "none"}, True, "blobs_camera_motion"),
    "pan: still-camera tracker, finer colour cells (camera_motion=none, skin_bins=64)": (
        "blobs_camera_motion.yaml", "scenarios/blobs/face_hands.yaml", {"camera_motion": "none", "skin_bins": 64}, True,
        "blobs_camera_motion"),
    "pan: odometry (default)": ("blobs_camera_motion.yaml", "scenarios/blobs/face_hands.yaml", {}, True,
                                "blobs_camera_motion"),
    "pan: no odometry (motion detected)": ("blobs_camera_motion.yaml", "scenarios/blobs/face_hands.yaml", {}, False,
                                           "blobs_camera_motion"),
    "distance: fixed area filter (scale=fixed)": ("two_people_distance.yaml", "scenarios/blobs/two_people.yaml",
                                                  {"scale": "fixed"}, True, "two_people_distance"),
    "distance: depth-scaled filter (scale=depth)": ("two_people_distance.yaml", "scenarios/blobs/two_people.yaml",
                                                    {"scale": "depth"}, True, "two_people_distance"),
    "distance: finer colour cells (skin_bins=64)": ("two_people_distance.yaml", "scenarios/blobs/two_people.yaml",
                                                    {"skin_bins": 64}, True, "two_people_distance"),
    "distance: finer colour cells, depth-scaled (skin_bins=64, scale=depth)": (
        "two_people_distance.yaml", "scenarios/blobs/two_people.yaml", {"skin_bins": 64, "scale": "depth"}, True,
        "two_people_distance"),
}
SHOWN = ("mota", "idf1", "id_switches", "false_positives", "misses")


def _slug(label: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in label.split(" (")[0]).strip("_")


SPEED_MODES = {"still-camera tracker (camera_motion=none)": ({"camera_motion": "none"}, True),
               "default, odometry": ({}, True), "default, no odometry": ({}, False),
               "default, odometry, scale=depth": ({"scale": "depth"}, True),
               "default, odometry, skin_bins=64, scale=depth": ({"skin_bins": 64, "scale": "depth"}, True)}


def speed(seq_dirs: dict, train) -> dict:
    """The tracker's own time per frame, one process alone on one core, frames read into memory
    first: sequence label -> mode -> (mean ms, median ms)."""
    import numpy as np

    from sim.dataset import Sequence
    from sim.harness.tracking import train_skin_model
    from trackers.blobs.tracker import SkinBlobTracker

    skins = {}  # chroma cells -> the skin model learned with them
    out = {}
    for label, path in seq_dirs.items():
        seq = Sequence(path)
        frames = {True: [seq.frame(i) for i in range(len(seq))], False: [seq.frame(i, odometry=False) for i in range(len(seq))]}
        out[label] = {}
        for mode, (params, odo) in SPEED_MODES.items():
            times = []
            for _ in range(2):  # the second pass is timed (the first warms the caches)
                t = SkinBlobTracker(**params)
                if t.skin_bins not in skins:
                    skins[t.skin_bins] = train_skin_model(train, bins=t.skin_bins)
                t.reset(seq.rig, {"skin_model": skins[t.skin_bins]})
                times = []
                for f in frames[odo]:
                    t0 = time.perf_counter()
                    t.step(f)
                    times.append(time.perf_counter() - t0)
            out[label][mode] = (1000 * float(np.mean(times)), 1000 * float(np.median(times)))
            print(f"bench_blob_camera: speed {label}, {mode}: {out[label][mode][0]:.1f} ms", file=sys.stderr, flush=True)
        seq.close()
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--append", default=str(REPO / "BENCHMARKS.md"))
    ap.add_argument("-j", "--jobs", type=int, default=2)
    a = ap.parse_args()
    sys.path.insert(0, str(REPO))
    from sim import scenario
    from sim.dataset import verify
    from sim.harness.study import run_study
    from sim.simulate import generate

    root = REPO / "output" / "blob_camera"
    root.mkdir(parents=True, exist_ok=True)
    done = {}
    for label, (set_file, train_scene, params, odometry, shared) in RUNS.items():
        train = root / f"{Path(train_scene).stem}_train"
        if not (train.is_dir() and not verify(train)):
            generate(scenario.load(REPO / train_scene, overrides=["duration_s=3.0"], seed=7), train, log=lambda s: None)
        print(f"bench_blob_camera: {label} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        out = run_study("skin-blobs", REPO / "scenarios" / "studies" / set_file, root / _slug(label), jobs=a.jobs,
                        train=train, params=params, odometry=odometry, sequences=root / shared, breakdown="mota<0.9",
                        log=lambda s: print("  " + s, file=sys.stderr, flush=True))
        study = json.loads((out / "study.json").read_text())
        rows = list(csv.DictReader(open(out / "study.csv", newline="")))
        done[label] = {"study": study, "rows": rows, "wall_s": time.perf_counter() - t0, "params": params,
                       "odometry": odometry, "set": set_file, "out": out}
    seqs = root / "blobs_camera_motion"
    sp = speed({"the default scene (pan rate 0)": seqs / "pan__pan_rate_deg_s0",
                "panning at 20 deg/s": seqs / "pan__pan_rate_deg_s20"}, root / "face_hands_train")
    lines = [MARK, "", "## The skin-blob tracker on a panning head and at a distance (bench/bench_blob_camera.py)", "",
             f"{benchmd.machine_line()} Each row is one `grasp-testbed study skin-blobs` run (`-j 2`, BLAS on one "
             "thread per task) over the set named, 640x480, the skin model trained on the base scene with seed 7 "
             "(3 s). The pan set is the default skin-blob scene with the robot head turning 20 degrees from 2 s on; "
             "the distance set puts the second of two people 1.5 to 4 m from the head. Goals: MOTA and IDF1 at "
             "least 0.9 with odometry and 0.8 without, at 10, 20 and 40 deg/s; MOTA at least 0.9 at every "
             "distance; the still scene unchanged (MOTA 1.0, IDF1 1.0). fps: the tracker's own step time, with "
             "two studies' tasks sharing the 2 cores (the speed on one core alone is the section's last table).", ""]
    for label, d in done.items():
        rows = d["rows"]
        axis = "rig.pan_rate_deg_s" if d["set"].startswith("blobs_camera") else "case"
        opts = " ".join([f"--param {k}={v}" for k, v in d["params"].items()] + ([] if d["odometry"] else ["--no-odometry"]))
        lines += [f"### {label}", "", f"`grasp-testbed study skin-blobs scenarios/studies/{d['set']} {opts}`".replace("  ", " ")
                  + f" ({d['wall_s']:.0f} s in this run; finished work is reused)", "",
                  f"| {axis} | " + " | ".join(SHOWN) + " | fps |", "|---|" + "---:|" * (len(SHOWN) + 1)]
        for r in rows:
            key = r.get(axis, r.get("name", ""))
            cells = []
            for m in SHOWN:
                v = r.get(m, "")
                cells.append("n/a" if v in ("", "nan", None) else (f"{float(v):.3f}" if m in ("mota", "idf1") else f"{float(v):.0f}"))
            res = d["out"] / "results" / f"{r['name']}.json"
            steps = [f["step_s"] for f in json.loads(res.read_text())["frames"]] if res.is_file() else []
            fps = f"{len(steps) / sum(steps):.0f}" if steps and sum(steps) > 0 else "n/a"
            lines.append(f"| {key} | " + " | ".join(cells) + f" | {fps} |")
        b = d["study"]["breakdown"].get(axis)
        if b:
            at = "not reached over this range" if b["value"] is None else f"at **{b['value']}**"
            lines += ["", f"Breakdown ({b['metric']} {b['op']} {b['threshold']:g}): {at}."]
        lines.append("")
    modes = list(SPEED_MODES)
    lines += ["### Speed on one core", "",
              "The tracker's own time per frame at 640x480, one process alone (frames read into memory first; "
              "BLAS on one thread), mean (median). Goal: 60 fps (16.7 ms) on the default scene.", "",
              "| sequence | " + " | ".join(modes) + " |", "|---|" + "---:|" * len(modes)]
    for label, row in sp.items():
        lines.append(f"| {label} | " + " | ".join(f"{row[m][0]:.1f} ms ({row[m][1]:.1f}), {1000 / row[m][0]:.0f} fps"
                                                  for m in modes) + " |")
    lines.append("")
    print(f"appended to {benchmd.replace_section(a.append, MARK, lines)}")


if __name__ == "__main__":
    main()
