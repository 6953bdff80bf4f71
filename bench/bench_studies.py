"""Benchmark: where do the shipped trackers break? Six studies through ``run_study`` (the
``grasp-testbed study`` command), each writing its curves, breakdown point and report.html.

- ``ukf-rigid-hand`` over out-of-plane rotation, pixel noise and clutter
  (scenarios/studies/hand_out_of_plane.yaml, hand_noise.yaml, hand_clutter.yaml); breakdown:
  fewer than 80 % of the frames within 20 mm (``share_under_20mm<0.8``; lost frames count as
  failures). Not the mean error: a filter that diverges by metres while claiming to track
  makes a mean over seeds meaningless, and a lost frame has no error at all;
- ``skin-blobs`` over arm speed, camera motion and the two-people distance
  (scenarios/studies/arm_speed.yaml, camera_motion.yaml, two_people_distance.yaml), its skin
  model learned from a training sequence of the same base scene with seed 7 (3 s); breakdown:
  MOTA below 0.8.

The studies go to ``output/studies/NAME/`` (resumable: a rerun reuses what is there; with
``--only`` the other studies' figures are those their last run left there); the plot
of each swept variable is copied to ``docs/studies/`` for BENCHMARKS.md. BLAS on one thread per
tracking task, ``-j 2`` workers.

Usage: python bench/bench_studies.py [--append BENCHMARKS.md] [--only NAME ...]
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import sys
import time
from pathlib import Path

import benchmd

benchmd.environment(one_core=True)

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_studies -->"
HAND = ("share_under_20mm", "keypoint_error_mean_mm", "lost_frames", "missed_lost_frames")
BLOBS = ("mota", "idf1", "id_switches")
#: name -> (tracker, set file, training scene or None, breakdown rule, metrics shown)
STUDIES = {
    "hand_out_of_plane": ("ukf-rigid-hand", "hand_out_of_plane.yaml", None, "share_under_20mm<0.8", HAND),
    "hand_noise": ("ukf-rigid-hand", "hand_noise.yaml", None, "share_under_20mm<0.8", HAND),
    "hand_clutter": ("ukf-rigid-hand", "hand_clutter.yaml", None, "share_under_20mm<0.8", HAND),
    "arm_speed": ("skin-blobs", "arm_speed.yaml", "scenarios/body/wave.yaml", "mota<0.8", BLOBS),
    "camera_motion": ("skin-blobs", "camera_motion.yaml", "scenarios/body/wave.yaml", "mota<0.8", BLOBS),
    "two_people_distance": ("skin-blobs", "two_people_distance.yaml", "scenarios/blobs/two_people.yaml", "mota<0.8",
                            BLOBS),
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--append", default=str(REPO / "BENCHMARKS.md"))
    ap.add_argument("--only", nargs="+", choices=sorted(STUDIES))
    ap.add_argument("-j", "--jobs", type=int, default=2)
    a = ap.parse_args()
    sys.path.insert(0, str(REPO))
    from sim import scenario
    from sim.dataset import verify
    from sim.harness.study import run_study
    from sim.simulate import generate

    root = REPO / "output" / "studies"
    figs = REPO / "docs" / "studies"
    figs.mkdir(parents=True, exist_ok=True)
    done = {}
    for name in STUDIES:
        if a.only and name not in a.only:  # not run now: its figures as the last run left them, if any
            out = root / name
            if (out / "study.json").is_file() and (out / "bench_wall.json").is_file():
                tracker, set_file, train_scene, rule, shown = STUDIES[name]
                study = json.loads((out / "study.json").read_text())
                agg = list(csv.DictReader(open(out / "aggregate.csv", newline="")))
                plots = [f"{study['set']['name']}_{ax.split('.')[-1]}.png" for ax in study["variables"]]
                done[name] = {"tracker": tracker, "set": set_file, "rule": rule, "shown": shown, "study": study,
                              "agg": agg, "plots": [p for p in plots if (figs / p).is_file()],
                              "wall_s": json.loads((out / "bench_wall.json").read_text())["wall_s"], "train": train_scene}
            continue
        tracker, set_file, train_scene, rule, shown = STUDIES[name]
        train = None
        if train_scene:
            train = root / f"{Path(train_scene).stem}_train"
            if not (train.is_dir() and not verify(train)):
                generate(scenario.load(REPO / train_scene, overrides=["duration_s=3.0"], seed=7), train, log=lambda s: None)
        print(f"bench_studies: {name} ({tracker}) ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        out = run_study(tracker, REPO / "scenarios" / "studies" / set_file, root / name, jobs=a.jobs, train=train,
                        breakdown=rule, log=lambda s: print("  " + s, file=sys.stderr, flush=True))
        wall = time.perf_counter() - t0
        (out / "bench_wall.json").write_text(json.dumps({"wall_s": wall}))
        study = json.loads((out / "study.json").read_text())
        agg = list(csv.DictReader(open(out / "aggregate.csv", newline="")))
        plots = []
        for axis in study["variables"]:
            png = out / f"{study['set']['name']}_{axis.split('.')[-1]}.png"
            if png.is_file():
                shutil.copyfile(png, figs / png.name)
                plots.append(png.name)
        done[name] = {"tracker": tracker, "set": set_file, "rule": rule, "shown": shown, "study": study, "agg": agg,
                      "plots": plots, "wall_s": wall, "train": train_scene}
    lines = [MARK, "", "## Where the trackers break: six studies (bench/bench_studies.py)", "",
             "Each study is one `grasp-testbed study` run (`-j 2`, BLAS on one thread per task): the set is generated, "
             "the tracker runs on every sequence and is scored, and every metric is aggregated against each swept "
             "variable (mean, and the 95 % interval of the mean over seeds where a value has several sequences). "
             "The breakdown point is the first value, in the set's order, where the stated rule holds. Each study's "
             "report.html (curves, every sequence's page with its worst frames and failure strips) is in "
             "`output/studies/NAME/`; the curves are copied to `docs/studies/`.", ""]
    for name, d in done.items():
        study = d["study"]
        lines += [f"### {name}: `{d['tracker']}` over `scenarios/studies/{d['set']}`", "",
                  f"{study['set'].get('description', '')} {len(study['sequences'])} sequences; {d['wall_s']:.0f} s in "
                  "this run for generation, tracking and scoring (work finished by an earlier run is reused)."
                  + (f" Skin model trained on `{d['train']}` with seed 7 (3 s)." if d["train"] else ""), ""]
        for axis in study["variables"]:
            if axis == "seed":
                continue
            values = [r["value"] for r in d["agg"] if r["variable"] == axis and r["metric"] == d["shown"][0]]
            lines += [f"| {axis} | " + " | ".join(d["shown"]) + " |", "|---|" + "---:|" * len(d["shown"])]
            for v in values:
                cells = []
                for m in d["shown"]:
                    r = next((r for r in d["agg"] if r["variable"] == axis and r["value"] == v and r["metric"] == m), None)
                    if r is None or r["mean"] in ("", "nan"):
                        cells.append("n/a")
                    else:
                        cells.append(f"{float(r['mean']):.3g}" + (f" ± {float(r['ci95']):.2g}" if r["ci95"] else "")
                                     + (f" (n={r['n']})" if r["n"] != "1" else ""))
                lines.append(f"| {v.strip(chr(34))} | " + " | ".join(cells) + " |")
            b = study["breakdown"].get(axis)
            if b:
                at = "not reached over this range" if b["value"] is None else f"at **{b['value']}**"
                lines += ["", f"Breakdown ({b['metric']} {b['op']} {b['threshold']:g}): {at}."]
            png = f"{study['set']['name']}_{axis.split('.')[-1]}.png"
            if png in d["plots"]:
                lines += ["", f"![{name} against {axis}](docs/studies/{png})"]
            lines.append("")
    path = benchmd.replace_section(a.append, MARK, lines)
    print(f"appended to {path}")


if __name__ == "__main__":
    main()
