"""Benchmark: elastic, partial, scale-invariant contour matching (issue: contour matching,
report section 2.2). The whole evaluation by one command:

1. ``grasp-testbed shapes build-set``: the hand postures (8 x 5 participants x 3 views) and the
   body postures (9 x 5 persons x 3 ways of facing) rendered and cut into silhouettes
   (resumable: a kept set is not rendered again).
2. ``grasp-testbed shapes evaluate``: the bull's-eye score of the report's matcher and the three
   baselines (Hu moments, OpenCV's shape context, inner-distance shape context), the open
   prototypes with joint transfer, and the noise, occlusion and scale sweeps; matches per
   second on one core (BLAS/OpenMP on one thread, ``-j`` processes).

Figures go to docs/studies/shapes_*.png.

Usage: python bench/bench_shapes.py [--append BENCHMARKS.md] [-j 2] [--output DIR]
"""

from __future__ import annotations

import benchmd

benchmd.environment(one_core=True)

import shutil  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_shapes -->"
DEFAULT_OUT = REPO / "output" / "shapes_bench"
BASELINES = ("idsc", "hu", "shape_context")
LABELS = {"elastic": "elastic DP (the report's method, here)",
          "elastic_uniform": "elastic DP, evenly spaced samples (ablation)",
          "elastic_local": "elastic DP without the geometry term (ablation)", "idsc": "inner-distance shape context",
          "hu": "Hu moments (OpenCV matchShapes)", "shape_context": "shape context (OpenCV)"}


def log(s):
    print(s, file=sys.stderr, flush=True)


def run(a) -> dict:
    from sim.harness import shapes

    out = Path(a.output)
    t0 = time.perf_counter()
    shapes.build_set(out / "set", jobs=a.jobs, log=log)
    build_s = time.perf_counter() - t0
    doc = shapes.evaluate(out / "set", out / "eval", jobs=a.jobs, log=log)
    figs = REPO / "docs" / "studies"
    figs.mkdir(parents=True, exist_ok=True)
    for kind in doc["kinds"]:
        for what in ("retrieval", "open", "sweeps"):
            src = out / "eval" / f"{kind}_{what}.png"
            if src.is_file():
                shutil.copyfile(src, figs / f"shapes_{kind}_{what}.png")
    for k in doc["kinds"].values():
        k["open"].pop("examples", None)
    return {"build_s": build_s, "eval": doc}


def render(doc, a) -> list[str]:
    ev = doc["eval"]
    methods = ev["methods"]
    lines = [MARK, "## Contour matching (report 2.2)", "",
             f"{benchmd.machine_line()} Run `python bench/bench_shapes.py`: {doc['wall_s'] / 60:.1f} min with -j "
             f"{doc.get('jobs', a.jobs)} (rendering the sets {doc['build_s'] / 60:.1f} min of it; a kept set is not "
             "rendered again), BLAS/OpenMP on one thread per process.", "",
             "Sets (`grasp-testbed shapes build-set`): " + "; ".join(
                 f"{kind}, {k['shapes']} silhouettes of {len(k['classes'])} postures" for kind, k in ev["kinds"].items())
             + " (5 subjects x 3 views each). Bull's-eye: for each silhouette as the query, the share of its "
             "posture among its 2 x class-size nearest (itself included, as the MPEG-7 protocol).", "",
             "| method | " + " | ".join(f"{kind} bull's-eye" for kind in ev["kinds"]) + " | matches/s (one core) |",
             "|---|" + "---|" * len(ev["kinds"]) + "---|"]
    for m in methods:
        rates = [k["retrieval"][m]["matches_per_s"] for k in ev["kinds"].values()]
        lines.append(f"| {LABELS.get(m, m)} | " + " | ".join(f"{100 * k['retrieval'][m]['bullseye']:.1f} %"
                                                          for k in ev["kinds"].values())
                     + f" | {sum(rates) / len(rates):.0f} |")
    lines += [""]
    for kind, k in ev["kinds"].items():
        best = max(methods, key=lambda m: k["retrieval"][m]["bullseye"])
        ahead = all(k["retrieval"]["elastic"]["bullseye"] > k["retrieval"][m]["bullseye"] for m in methods
                    if m in BASELINES)
        o = k["open"]
        lines += [f"**{kind.capitalize()}**: the best is {LABELS.get(best, best)}; the report's method is "
                  f"{'ahead of' if ahead else 'not ahead of'} every baseline (goal: ahead). Open prototypes "
                  f"({', '.join(o['prototype_names'])}, cut from subject 1's first view of each posture) matched on "
                  f"the other {o['queries']} silhouettes: the posture whose prototypes fit best is right for "
                  f"{100 * o['accuracy_all_prototypes']:.1f} % (" + ", ".join(
                      f"{p} alone {100 * v:.1f} %" for p, v in o["accuracy"].items())
                  + f"); the joints on the outline carried over by the correspondences are "
                  f"{o['joint_error_px']['median']:.1f} px from the truth (median; mean {o['joint_error_px']['mean']:.1f}, "
                  f"90th percentile {o['joint_error_px']['p90']:.1f}; {o['joint_error_px']['count']} joints), "
                  f"{o['matches_per_s']:.0f} open matches/s.", ""]
        if "sweeps" in k:
            lines += ["| degradation | level | " + " | ".join(k["sweeps"]["noise_px"]["bullseye"]) + " |",
                      "|---|---|" + "---|" * len(k["sweeps"]["noise_px"]["bullseye"])]
            for var, s in k["sweeps"].items():
                for i, lev in enumerate(s["levels"]):
                    lines.append(f"| {var} | {lev:g} | " + " | ".join(f"{100 * v[i]:.1f} %" for v in s["bullseye"].values())
                                 + " |")
            lines += ["", "(every third silhouette degraded, as the query, against the clean set without its own "
                      "clean copy)", "", f"![{kind} retrievals](docs/studies/shapes_{kind}_retrieval.png)", "",
                      f"![{kind} open prototypes](docs/studies/shapes_{kind}_open.png)", "",
                      f"![{kind} sweeps](docs/studies/shapes_{kind}_sweeps.png)", ""]
    return lines


def main():
    benchmd.saved_main_in(MARK, DEFAULT_OUT, "shapes.json", run, render)


if __name__ == "__main__":
    main()
