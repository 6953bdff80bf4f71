"""Benchmark: study-set generation throughput with one and two worker processes, and the
grasp success rate per case.

Runs a reduced grasp study (every case of scenarios/grasp/study.yaml, participants 1 and 2,
one trial each: 12 sequences of 4 s, 640x480 stereo) twice in one invocation, with -j 1 and
-j 2, into fresh temporary folders; then checks the grasp success of the whole default study
(20 trials x 5 participants per case, or ``--check-trials N``) by physics alone
(``grasp-testbed check-grasps``, -j 2). Appends a section to BENCHMARKS.md: sequences per
hour, stereo frames per second, and the success rate per object and grasp type.

Usage: python bench/bench_study.py [--append BENCHMARKS.md] [--participants 1 2] [--check-trials N]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import yaml

import benchmd

REPO = Path(__file__).resolve().parent.parent
STUDY = REPO / "scenarios" / "grasp" / "study.yaml"
MARK = "<!-- bench_study -->"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--append", default=str(REPO / "BENCHMARKS.md"))
    ap.add_argument("--participants", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--check-trials", type=int, help="trials per participant in the success check (default: the set's 20)")
    a = ap.parse_args()
    sys.path.insert(0, str(REPO))
    from sim.studyset import check_grasps, generate_set

    doc = yaml.safe_load(STUDY.read_text())
    doc["base"] = str(STUDY.parent / doc["base"])
    doc["grid"] = {"subject.participant": a.participants, "subject.grasp.trial": {"range": 1}}
    tmp = Path(tempfile.mkdtemp(prefix="bench_study_"))
    set_file = tmp / "set.yaml"
    set_file.write_text(yaml.safe_dump(doc))
    runs = {}
    try:
        for jobs in (1, 2):
            out = tmp / f"j{jobs}"
            print(f"bench_study: -j {jobs} ...", file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            generate_set(set_file, out, jobs=jobs, log=lambda s: None)
            wall = time.perf_counter() - t0
            s = json.loads((out / "set.json").read_text())
            frames = sum(x["frames"] for x in s["sequences"])
            runs[jobs] = {"wall_s": wall, "sequences": len(s["sequences"]), "frames": frames, "success": s["success"]}
            shutil.rmtree(out)
        print("bench_study: check-grasps on the default study ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        check = check_grasps(STUDY, tmp / "check.csv", jobs=2, trials=a.check_trials, log=lambda s: None)
        check_s = time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    lines = [MARK, "", "## Grasp study-set generation (bench/bench_study.py)", "",
             f"Reduced study: every case of `scenarios/grasp/study.yaml`, participants {a.participants}, one trial "
             f"each ({runs[1]['sequences']} sequences of 4 s, 640x480 stereo, RGB + depth + parts + ground truth "
             "+ 240 Hz sensors), generated with `generate-set -j 1` and `-j 2` in the same run.", "",
             "| workers | wall time | sequences per hour | stereo frames per second |", "|---:|---:|---:|---:|"]
    for jobs, r in runs.items():
        lines.append(f"| {jobs} | {r['wall_s']:.0f} s | {3600 * r['sequences'] / r['wall_s']:.0f} | {r['frames'] / r['wall_s']:.1f} |")
    same = runs[1]["success"] == runs[2]["success"]
    lines += ["", f"Two workers against one: {runs[1]['wall_s'] / runs[2]['wall_s']:.2f}x. A single worker already keeps "
              "both cores busy (llvmpipe renders on two threads, PNG encoding runs on two writer threads), so a "
              "second worker adds little.", "",
              "Grasp success in this run " + ("(identical with one and with two workers):" if same else
                                              "(THE TWO RUNS DIFFER; the -j 2 run is shown):"), "",
              "| case | succeeded |", "|---|---:|"]
    for case, s in sorted(runs[2]["success"].items()):
        lines.append(f"| {case} | {s['succeeded']}/{s['trials']} |")
    n_check = sum(t["trials"] for t in check.values())
    ok = sum(t["succeeded"] for t in check.values())
    lines += ["", "### Grasp success of the default study (physics alone)", "",
              f"`grasp-testbed check-grasps scenarios/grasp/study.yaml -j 2`"
              + (f" `--trials {a.check_trials}`" if a.check_trials else "")
              + f": {n_check} trials (every case x participants 1-5 x trials) in {check_s:.0f} s "
              f"({3600 * n_check / check_s:.0f} trials per hour). Same physics as the generated sequences, no images.", "",
              "| case | succeeded | rate | deepest hand-object or digit-digit penetration |", "|---|---:|---:|---:|"]
    for case, t in sorted(check.items()):
        lines.append(f"| {case} | {t['succeeded']}/{t['trials']} | {100 * t['rate']:.0f} % | {1000 * t['max_penetration_m']:.1f} mm |")
    rate = ok / max(n_check, 1)
    lines += ["", f"All cases: {ok}/{n_check} = {100 * rate:.1f} %. Goal (issue 3): at least 95 %. "
              + ("Reached." if rate >= 0.95 else "NOT reached."), ""]
    path = benchmd.replace_section(a.append, MARK, lines)
    print(f"appended to {path}")


if __name__ == "__main__":
    main()
