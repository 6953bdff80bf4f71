"""Benchmark: the same study on the local process pool and on a two-worker Dask LocalCluster,
side by side in one run, and the per-task overhead of each executor.

The study: ``ukf-rigid-hand`` over ``--sequences`` seeds of the white-background tracking scene
(320x240 stereo, 1 s = 30 frames each): generate, track and score every sequence, once with
``--executor local -j 2`` and once with ``--executor dask`` on a ``distributed.LocalCluster`` of
two single-threaded worker processes (started before the clock runs: a cluster is usually
already up). The two study.csv and aggregate.csv files are compared byte for byte. The
overhead: ``--noop`` empty tasks through each executor, minus one, over the count; and the
start-up (pool or client) of an empty run. Tracking runs with BLAS on one thread per worker.

Usage: python bench/bench_executor.py [--append BENCHMARKS.md] [--sequences 8] [--noop 200]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import benchmd

benchmd.environment(one_core=True)

import yaml  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_executor -->"


def _noop(x):
    return x


def _imports(x):
    """What a study's first task in a fresh worker pays: importing the simulator and the harness."""
    import sim.harness.study  # noqa: F401
    import sim.simulate  # noqa: F401

    return x


def _timed_noops(n, fn=_noop, **kw):
    from sim.executor import run_tasks

    t0 = time.perf_counter()
    for _ in run_tasks(fn, range(n), **kw):
        pass
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--append", default=str(REPO / "BENCHMARKS.md"))
    ap.add_argument("--sequences", type=int, default=8)
    ap.add_argument("--noop", type=int, default=200)
    a = ap.parse_args()
    sys.path.insert(0, str(REPO))
    import distributed

    from sim.harness.study import run_study

    tmp = Path(tempfile.mkdtemp(prefix="bench_executor_"))
    base = yaml.safe_load((REPO / "scenarios/tracking/white_rigid.yaml").read_text())
    base.update(duration_s=1.0)
    base["rig"].update(size_px=[320, 240], focal_px=340)
    (tmp / "base.yaml").write_text(yaml.safe_dump(base))
    doc = {"schema_version": 1, "kind": "set", "name": "bench", "base": "base.yaml", "cases": [{"name": "w", "set": {}}],
           "grid": {"seed": list(range(a.sequences))}}
    (tmp / "set.yaml").write_text(yaml.safe_dump(doc))
    runs, overhead = {}, {}
    try:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                      silence_logs=40) as cluster:
            kinds = {"local -j 2": {"executor": "local", "jobs": 2},
                     "dask, LocalCluster of 2": {"executor": "dask", "scheduler": cluster.scheduler_address}}
            for label, kw in kinds.items():
                print(f"bench_executor: study on {label} ...", file=sys.stderr, flush=True)
                t0 = time.perf_counter()
                out = run_study("ukf-rigid-hand", tmp / "set.yaml", tmp / label.split()[0], log=lambda s: None,
                                jobs=kw.get("jobs", 2), executor=kw["executor"], scheduler=kw.get("scheduler"))
                runs[label] = {"wall_s": time.perf_counter() - t0,
                               "files": {n: (out / n).read_bytes() for n in ("study.csv", "aggregate.csv")}}
                opts = {k: v for k, v in kw.items() if k != "jobs"}
                one = _timed_noops(1, jobs=2, **opts)
                many = _timed_noops(a.noop + 1, jobs=2, **opts)
                overhead[label] = {"startup_s": _timed_noops(2, _imports, jobs=2, **opts),
                                   "per_task_ms": 1000 * (many - one) / a.noop}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    labels = list(runs)
    same = runs[labels[0]]["files"] == runs[labels[1]]["files"]
    lines = [MARK, "", "## Studies on the local pool and on Dask (bench/bench_executor.py)", "",
             f"`ukf-rigid-hand` over {a.sequences} seeds of the white-background tracking scene (320x240 stereo, "
             "30 frames each): generation, tracking and scoring of every sequence, on each executor in the same run "
             f"(on {os.cpu_count()} cores, the machine at the top of this file). "
             "BLAS on one thread per worker; the Dask cluster was started before the clock.", "",
             "| executor | wall time | sequences per hour | start-up: two tasks that import the testbed | overhead per task |",
             "|---|---:|---:|---:|---:|"]
    for label in labels:
        r, o = runs[label], overhead[label]
        lines.append(f"| {label} | {r['wall_s']:.1f} s | {3600 * a.sequences / r['wall_s']:.0f} | "
                     f"{o['startup_s']:.2f} s | {o['per_task_ms']:.2f} ms |")
    lines += ["", "study.csv and aggregate.csv of the two runs: " + ("byte-identical." if same else "DIFFERENT."),
              f"The overhead per task is measured on {a.noop} empty tasks. The start-up is two tasks that import "
              "the simulator and the harness: the local pool spawns fresh interpreters for every run (a study pays "
              "it twice, for generation and for tracking), while a running Dask cluster's workers have the modules "
              "imported already after their first task.", ""]
    path = benchmd.replace_section(a.append, MARK, lines)
    print(f"appended to {path}")


if __name__ == "__main__":
    main()
