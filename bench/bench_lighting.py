"""Benchmark: pf-hand's skin model under lighting that changes during the trial (issue: the
hand tracker without help; report section 3.1.5, an adaptive skin model).

``grasp-testbed study pf-hand scenarios/studies/hand_lighting.yaml`` twice over one shared set
(the cylinder grasp, participant 1's realistic hand, the lights turning warmer, much warmer or
cooler over 4 s): the report's fixed skin model (``skin_forgetting=1``) and the adaptive one
(``skin_forgetting=0.9``). Reported per lighting: the skin segmentation's IoU with the true hand
(the scores' ``skin_iou_mean``, first camera, over the tracked frames), the fingertip error and
the lost frames. One core per job (BLAS/OpenMP on one thread).

Usage: python bench/bench_lighting.py [--append BENCHMARKS.md] [-j 2]
"""

from __future__ import annotations

import benchmd

benchmd.environment(one_core=True)

import csv  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_lighting -->"
OUT = REPO / "output" / "lighting_bench"
SET = REPO / "scenarios" / "studies" / "hand_lighting.yaml"
SETTINGS = {"fixed (skin_forgetting=1)": 1.0, "adaptive (skin_forgetting=0.9)": 0.9}
LIGHT = {"[1.0, 1.0, 1.0]": "steady white", "[1.0, 0.85, 0.7]": "to warm", "[1.0, 0.7, 0.45]": "to much warmer",
         "[0.7, 0.85, 1.0]": "to cool"}


def run(a) -> dict:
    from sim.harness.study import run_study

    out = {}
    for label, lam in SETTINGS.items():
        print(f"bench_lighting: pf-hand, {label} ...", file=sys.stderr, flush=True)
        d = run_study("pf-hand", SET, OUT / f"forgetting_{lam}", jobs=a.jobs, params={"skin_forgetting": lam},
                      sequences=OUT / "sequences", log=lambda s: print(s, file=sys.stderr, flush=True))
        out[label] = [{"light": r["scene.lighting.end_tint_rgb"], "skin_iou": float(r["skin_iou_mean"]),
                       "fingertip_mm": float(r["fingertip_error_mean_mm"]), "lost": int(float(r["lost_frames"]))}
                      for r in csv.DictReader(open(d / "study.csv", newline=""))]
    return out


def render(doc, a) -> list[str]:
    lines = [MARK, "## Skin colour under changing light (pf-hand, fixed against adaptive)", "",
             f"{benchmd.machine_line()} "
             f"Run `python bench/bench_lighting.py` ({doc['wall_s'] / 60:.0f} min with -j {doc.get('jobs', a.jobs)}).", "",
             "scenarios/studies/hand_lighting.yaml: the cylinder grasp, participant 1's realistic hand, grasp-lab rig "
             "640x480, the overhead lights' colour changing linearly from white to the end tint over the 4 s. "
             "Skin IoU: the first camera's pixels the tracker's two colour Gaussians call skin against the true hand "
             "and forearm, mean over the tracked frames. Goal: the adaptive model's IoU above the fixed one's.", "",
             "| lighting | skin IoU, fixed | skin IoU, adaptive | fingertip error fixed / adaptive (mm) | "
             "lost frames fixed / adaptive |", "|---|---|---|---|---|"]
    fixed, adapt = (doc[k] for k in SETTINGS)
    for f, r in zip(fixed, adapt):
        lines.append(f"| {LIGHT.get(f['light'], f['light'])} | {f['skin_iou']:.3f} | {r['skin_iou']:.3f} | "
                     f"{f['fingertip_mm']:.1f} / {r['fingertip_mm']:.1f} | {f['lost']} / {r['lost']} |")
    lines.append("")
    return lines


def main():
    benchmd.saved_main(MARK, OUT / "lighting.json", run, render)


if __name__ == "__main__":
    main()
