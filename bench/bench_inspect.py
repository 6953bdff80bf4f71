"""Benchmark: the inspector's responsiveness (issue: the inspector, report 3.1.1.6).

The page of ``grasp-testbed inspect`` in headless chromium (Debian's, driven by Selenium), the
app on this machine: a finger slider is moved (an ``input`` event, as a drag gives), and the
page measures the time from that event to the redrawn projection (the MuJoCo render at
640x480 decoded and drawn, the quadric outline drawn over it), then the validate-projection
figures that follow it. Series: the exact-model hand and the realistic (skinned) hand, both
at the inspector's default render quality (draft); and a change of participant (a new scene).

Usage: python bench/bench_inspect.py [--append BENCHMARKS.md] [--output DIR] [--moves N]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import benchmd

benchmd.environment(one_core=True)

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_inspect -->"
DEFAULT_OUT = REPO / "output" / "inspect_bench"
GOAL_MS = 100.0


def log(s):
    print(s, file=sys.stderr, flush=True)


def _driver():
    import shutil

    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if not (chromium and driver):
        raise SystemExit("bench_inspect: needs chromium and chromedriver (make test installs them)")
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,1800", "--disable-dev-shm-usage",
                "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"):
        opts.add_argument(arg)
    return webdriver.Chrome(service=Service(driver), options=opts)


def _wait(d, script, timeout=120.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if d.execute_script(script):
            return
        time.sleep(0.01)
    raise RuntimeError(f"timed out: {script} ({d.execute_script('return window.__error')})")


def _series(d, joints, moves, rng):
    """Move one random finger slider ``moves`` times; per move the page's redraw latency, the
    server's stage times and the figures' time."""
    rows = []
    for k in range(moves):
        n = d.execute_script("return window.__frames")
        name = joints[rng.integers(len(joints))]
        lo, hi = (float(d.execute_script(f"return document.getElementById('j-{name}').{x}")) for x in ("min", "max"))
        v = float(rng.uniform(lo, hi))
        d.execute_script(f"const s = document.getElementById('j-{name}'); s.value = {v}; s.dispatchEvent(new Event('input'));")
        _wait(d, f"return window.__frames > {n} && !window.__busy()")
        lat = d.execute_script("return window.__latencies[window.__latencies.length - 1]")
        last = d.execute_script("return window.__last")
        fig = d.execute_script("return window.__figures")
        rows.append({"redraw_ms": lat, "render_ms": last["render"], "outline_ms": last["outline"],
                     "encode_ms": last["encode"], "server_ms": last["total"], "figures_ms": fig["ms"]})
    return rows


def _stats(rows, key):
    v = np.array([r[key] for r in rows], float)
    return {"median": float(np.median(v)), "p90": float(np.percentile(v, 90)), "max": float(v.max()), "n": int(len(v))}


def run(a) -> dict:
    import tempfile

    from sim.harness.inspector.app import App, Server, bind
    from models.hand.spec import JOINT_NAMES

    joints = [j for j in JOINT_NAMES if "flexion" in j or "abduction" in j]
    rng = np.random.default_rng(0)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        srv = Server(App(out_dir=tmp), bind("127.0.0.1", 0)).start()
        d = _driver()
        try:
            d.get(srv.url + "inspect")
            _wait(d, "return window.__frames > 0 && window.__figures !== null && !window.__busy()")
            for appearance in ("model", "realistic"):
                n = d.execute_script("return window.__frames")
                d.execute_script(f"const p = document.getElementById('appearance'); p.value = '{appearance}'; "
                                 "p.dispatchEvent(new Event('change'));")
                _wait(d, f"return window.__frames > {n} && !window.__busy()")
                _series(d, joints, 3, rng)  # warm: the compiled outline code, the skin's first posing
                rows = _series(d, joints, a.moves, rng)
                out[appearance] = {k: _stats(rows, k) for k in rows[0]}
                log(f"bench_inspect: {appearance}: redraw median {out[appearance]['redraw_ms']['median']:.0f} ms, "
                    f"p90 {out[appearance]['redraw_ms']['p90']:.0f} ms")
            # a new participant: a scene is built (and the next change back is kept)
            t = []
            for p in (2, 3, 4):
                n = d.execute_script("return window.__frames")
                t0 = time.perf_counter()
                d.execute_script(f"const p = document.getElementById('participant'); p.value = '{p}'; "
                                 "p.dispatchEvent(new Event('change'));")
                _wait(d, f"return window.__frames > {n} && !window.__busy()")
                t.append(1000 * (time.perf_counter() - t0))
            out["participant_change_ms"] = {"median": float(np.median(t)), "max": float(max(t)), "n": len(t)}
        finally:
            d.quit()
            srv.stop()
    out["moves"] = a.moves
    return out


def render(doc, a) -> list[str]:
    lines = [MARK, "## Inspector responsiveness (report 3.1.1.6)", "",
             f"{benchmd.machine_line()} Run `python bench/bench_inspect.py`: the page of `grasp-testbed inspect` in "
             "headless chromium and the app on the same 2 cores, BLAS/OpenMP on one thread; "
             f"{doc['moves']} moves of a random finger slider per series, at 640x480 (the grasp-lab camera), "
             "the default render quality (draft). Redraw: from the slider's input event to the projection drawn "
             "in the page (the MuJoCo render decoded and the quadric outline drawn over it); the figures "
             "(contour distance, IoU, visibility agreement) follow in a second request.", "",
             "| rendered hand | redraw median | redraw p90 | redraw max | server: render | outline | JPEG | "
             "figures (median) |", "|---|---|---|---|---|---|---|---|"]
    for app in ("model", "realistic"):
        s = doc[app]
        lines.append(f"| {app} | {s['redraw_ms']['median']:.0f} ms | {s['redraw_ms']['p90']:.0f} ms | "
                     f"{s['redraw_ms']['max']:.0f} ms | {s['render_ms']['median']:.0f} ms | "
                     f"{s['outline_ms']['median']:.1f} ms | {s['encode_ms']['median']:.1f} ms | "
                     f"{s['figures_ms']['median']:.0f} ms |")
    ok = all(doc[x]["redraw_ms"]["median"] < GOAL_MS for x in ("model", "realistic"))
    pc = doc["participant_change_ms"]
    lines += ["", f"Goal: redraw under {GOAL_MS:.0f} ms: {'met' if ok else 'missed'} (median). A change of "
              f"participant builds a new scene: {pc['median']:.0f} ms median, {pc['max']:.0f} ms at most "
              f"({pc['n']} changes, scene and first render).", ""]
    return lines


def main():
    def args(ap):
        ap.add_argument("--moves", type=int, default=40, help="slider moves per series (default 40)")

    benchmd.saved_main_in(MARK, DEFAULT_OUT, "inspect.json", run, render, args)


if __name__ == "__main__":
    main()
