"""Benchmark: generation of the drop-objects scenario (the first release's demo), written to disk, per backend and quality.

Each configuration runs in its own process (so peak memory is its own) and generates the
demo scenario (640x480, both cameras, RGB + depth + parts + ground truth) into a temporary
folder. Reported: stereo frames per second over the whole job (scene build and renderer
start included, and separately the steady rate of the frame loop), seconds per frame for
each stage, and peak resident memory. All configurations run in the same invocation, so
their figures compare side by side. Writes a Markdown report (BENCHMARKS.md).

Usage: python bench/bench_generate.py [--output BENCHMARKS.md] [--frames 60] [--repeats 2]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SCENARIO = REPO / "scenarios" / "demo" / "drop_objects.yaml"
CONFIGS = [("mujoco", "draft"), ("mujoco", "fast"), ("mujoco", "high"), ("pyrender", "fast"), ("pyrender", "high")]


def child(backend: str, quality: str, frames: int) -> dict:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
    from sim import scenario
    from sim.simulate import generate

    fps = 30
    scn = scenario.load(SCENARIO, overrides=[f"render.backend={backend}", f"render.quality={quality}",
                                             f"duration_s={frames / fps}", "rig.size_px=[640, 480]"])
    tmp = Path(tempfile.mkdtemp(prefix="bench_"))
    stats: dict = {}
    loop = {}

    def progress(done, total):
        if done == 1:
            loop["t_first"] = time.perf_counter()
        if done == total:
            loop["t_last"] = time.perf_counter()

    t0 = time.perf_counter()
    try:
        out = generate(scn, tmp / "seq", progress=progress, log=lambda s: None, stats=stats)
        total = time.perf_counter() - t0
        size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    n = stats["frames"]
    steady = (n - 1) / (loop["t_last"] - loop["t_first"]) if n > 1 else float("nan")
    return {
        "backend": backend, "quality": quality, "frames": n, "total_s": total,
        "fps_total": n / total, "fps_loop": steady,
        "per_frame_ms": {k: 1000 * stats[k] / n for k in ("physics_s", "render_s", "groundtruth_s", "encode_write_s", "write_wait_s")},
        "finish_s": stats["finish_s"], "bytes_per_frame": size / n,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f", {kb / 1024 / 1024:.0f} GiB RAM"
    except (OSError, ValueError, IndexError):
        pass
    return f"{cpu}, {os.cpu_count()} logical cores{mem}, {platform.platform()}, Python {platform.python_version()}"


def gl_renderer() -> str:
    """The OpenGL renderer string (llvmpipe means software rendering on the CPU)."""
    code = ("import os; os.environ.setdefault('MUJOCO_GL','egl'); os.environ.setdefault('PYOPENGL_PLATFORM','egl');"
            "import mujoco; c=mujoco.GLContext(16,16); c.make_current();"
            "from OpenGL import GL; print(GL.glGetString(GL.GL_RENDERER).decode()); c.free()")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    return r.stdout.strip() or "unknown"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--output", default=str(REPO / "BENCHMARKS.md"))
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--repeats", type=int, default=2, help="runs per configuration; the best is reported")
    ap.add_argument("--child", nargs=2, metavar=("BACKEND", "QUALITY"))
    a = ap.parse_args()
    if a.child:
        print(json.dumps(child(*a.child, a.frames)))
        return
    results = []
    for backend, quality in CONFIGS:
        runs = []
        for r in range(a.repeats):
            print(f"bench: {backend} {quality} run {r + 1}/{a.repeats} ...", file=sys.stderr, flush=True)
            p = subprocess.run([sys.executable, __file__, "--frames", str(a.frames), "--child", backend, quality],
                               capture_output=True, text=True, cwd=REPO)
            if p.returncode != 0:
                raise SystemExit(f"bench: {backend} {quality} failed: {p.stderr.strip().splitlines()[-1:]}")
            runs.append(json.loads(p.stdout.strip().splitlines()[-1]))
        best = max(runs, key=lambda x: x["fps_total"])
        best["all_fps_total"] = [x["fps_total"] for x in runs]
        results.append(best)
        print(f"bench: {backend} {quality}: {best['fps_total']:.1f} stereo fps", file=sys.stderr)
    write_report(Path(a.output), results, a.frames, a.repeats)
    print(f"wrote {a.output}")


def write_report(path: Path, results, frames, repeats):
    lines = [
        "# Benchmarks",
        "",
        f"Written by `make bench` (bench/bench_generate.py) on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
        "",
        f"- Machine: {machine()}",
        f"- OpenGL: {gl_renderer()} (MUJOCO_GL={os.environ.get('MUJOCO_GL', 'egl')})",
        "- Job: the scenario `scenarios/demo/drop_objects.yaml` (four objects dropped on the table; the demo of the first release) at 640x480, both cameras, RGB + depth + "
        f"part ids as PNG plus ground truth, written to disk; {frames} stereo frames; best of {repeats} runs per row, "
        "each in a fresh process. The main thread draws and reads back both views and computes the geometric ground truth; with the MuJoCo backend the physics of the next frame runs on a second thread meanwhile (with pyrender the main thread steps it first); two writer threads, at a lower scheduling priority, decode the buffers, apply the lens and noise, compute the image-space ground truth and encode the PNGs.",
        "",
        "## Generation speed (stereo frames per second)",
        "",
        "| backend | quality | whole job | frame loop | all runs (whole job) | peak memory |",
        "|---|---|---:|---:|---|---:|",
    ]
    for r in results:
        runs = ", ".join(f"{x:.1f}" for x in r["all_fps_total"])
        lines.append(f"| {r['backend']} | {r['quality']} | {r['fps_total']:.1f} | {r['fps_loop']:.1f} | {runs} | {r['peak_rss_mb']:.0f} MB |")
    lines += [
        "",
        "'Whole job' divides the frame count by the wall time of `generate()` from scene build to the renamed, "
        "hashed folder; 'frame loop' is the steady rate between the first and the last frame.",
        "",
        "## Time per stereo frame by stage (ms)",
        "",
        "| backend | quality | physics (MuJoCo: waiting for it) | render: GL draw + read-back, 2 views | geometric ground truth | writer threads: develop, noise, image truth, PNG encode, write | main thread waiting for writers | finish (npz, manifest) per job | MB per frame |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        p = r["per_frame_ms"]
        lines.append(f"| {r['backend']} | {r['quality']} | {p['physics_s']:.1f} | {p['render_s']:.1f} | {p['groundtruth_s']:.1f} | "
                     f"{p['encode_write_s']:.1f} | {p['write_wait_s']:.1f} | {r['finish_s'] * 1000:.0f} | {r['bytes_per_frame'] / 1e6:.2f} |")
    goal = next(r for r in results if r["backend"] == "mujoco" and r["quality"] == "fast")
    lines += [
        "",
        "The writer threads work while the main thread renders the next frame, so the stage times of a row add up "
        "to more than its wall time per frame. 'Main thread waiting' is time the renderer sat idle because the "
        "writers were behind: where it is large, the writers, not rendering, limit the rate. The pyrender backend "
        "has no separate read-back step, so its whole rendering counts as 'render'.",
        "",
        f"Goal (issues 2 and 15: with the default quality, anti-aliased since issue 15): at least 15 stereo frames per second with the default MuJoCo backend. "
        + ("Reached" if goal["fps_total"] >= 15 else "NOT reached")
        + f": {goal['fps_total']:.1f} fps for the whole job, {goal['fps_loop']:.1f} fps in the frame loop.",
        "",
    ]
    path.write_text("\n".join(lines))


if __name__ == "__main__":
    main()
