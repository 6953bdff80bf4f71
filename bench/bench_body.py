"""Benchmark: generation of the body scenes at 640x480, appended to BENCHMARKS.md.

The robot-head body scene (scenarios/body/wave.yaml, a person 2.5 m away waving, reaching
and folding the arms, in an office), the skin-blob scene (scenarios/blobs/face_hands.yaml, a
person at 1.3 m whose face and hands cross and overlap) and the external subject
(scenarios/body/external_cmu.yaml: dm_control's CMU humanoid with the motions retargeted
onto it; skipped without dm-control), each generated in full with the default MuJoCo
renderer (fast), best of two runs in the same invocation, written to a temporary folder.

Usage: python bench/bench_body.py [--append BENCHMARKS.md]
"""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import sys
import tempfile
import time
from pathlib import Path

import benchmd

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_body -->"
SCENES = {"robot-head body scene": "scenarios/body/wave.yaml", "skin-blob scene": "scenarios/blobs/face_hands.yaml",
          "external subject (dm_control CMU humanoid, retargeted)": "scenarios/body/external_cmu.yaml"}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--append", default=str(REPO / "BENCHMARKS.md"))
    a = ap.parse_args()
    benchmd.environment()
    sys.path.insert(0, str(REPO))
    from sim import scenario
    from sim.simulate import generate

    rows = []
    for label, path in SCENES.items():
        if "external" in path and importlib.util.find_spec("dm_control") is None:
            print(f"bench_body: {label} skipped (dm-control is not installed)", file=sys.stderr)
            continue
        runs = []  # (seconds, stage stats)
        for _ in range(2):
            scn = scenario.load(REPO / path)
            tmp = Path(tempfile.mkdtemp(prefix="bench_body_"))
            print(f"bench_body: {label} ...", file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            try:
                st: dict = {}
                generate(scn, tmp / "seq", log=lambda s: None, stats=st)
                runs.append((time.perf_counter() - t0, st))
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
        best, stats = min(runs, key=lambda r: r[0])
        n = stats["frames"]
        rows.append((label, path, n, n / best, [n / r for r, _ in runs],
                     {k: 1000 * stats[k] / n for k in ("physics_s", "render_s", "groundtruth_s", "encode_write_s")}))
    lines = [MARK, "", "## Body scenes (bench/bench_body.py)", "",
             "Each scene generated in full at 640x480 (robot-head lens, both cameras, RGB + depth + parts + ground "
             "truth), MuJoCo fast renderer, best of two runs.", "",
             "| scene | file | stereo frames | stereo fps | all runs | physics ms | render ms | geometric truth ms | writers ms |",
             "|---|---|---:|---:|---|---:|---:|---:|---:|"]
    for label, path, n, fps, all_fps, ms in rows:
        lines.append(f"| {label} | `{path}` | {n} | {fps:.1f} | {', '.join(f'{x:.1f}' for x in all_fps)} | "
                     f"{ms['physics_s']:.1f} | {ms['render_s']:.1f} | {ms['groundtruth_s']:.1f} | {ms['encode_write_s']:.1f} |")
    lines.append("")
    path = benchmd.replace_section(a.append, MARK, lines)
    print(f"appended to {path}")


if __name__ == "__main__":
    main()
