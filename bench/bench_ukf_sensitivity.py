"""Benchmark: how much the UKF hand trackers' result on the grasp depends on which edge samples
they keep (issue: tracking the grasping hand in all 26 DOF, report section 3.1.5).

The UKFs are deterministic, so the error-against-time curve (bench/bench_hand_trackers.py) gives
them one point each, where pf-hand gets a range over its seeds. This is their range: the same
sequence (the study's cylinder grasp, participant 1, the model's own appearance, grasp-lab rig
640x480, 4 s) tracked from the true first pose by ``ukf-hand`` and ``ukf-rigid-hand`` with
``max_points`` (the edge samples kept per camera; 160 by default for ukf-hand, 120 for
ukf-rigid-hand) at its default and 20, 10 and 5 below and above it: a nuisance parameter,
which should not decide whether a tracker follows the hand.
One core (BLAS/OpenMP on one thread), one run at a time.

Usage: python bench/bench_ukf_sensitivity.py [--append BENCHMARKS.md]
"""

from __future__ import annotations

import benchmd

benchmd.environment(one_core=True)

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_ukf_sensitivity -->"
OUT = REPO / "output" / "ukf_sensitivity"
OFFSETS = (-20, -10, -5, 0, 5, 10, 20)  # max_points about each tracker's default
TRACKERS = ("ukf-hand", "ukf-rigid-hand")
#: the closing-fingers test's bound on ukf-hand (tests/test_hand_ukf.py): mean fingertip error, no lost frame
BOUND_MM = 45.0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--append", default=str(REPO / "BENCHMARKS.md"))
    a = ap.parse_args()
    sys.path.insert(0, str(REPO))
    from sim import scenario
    from sim.dataset import verify
    from sim.harness.scoring import score
    from sim.harness.tracking import track
    from sim.simulate import generate

    seq = OUT / "sequence"
    if not (seq.is_dir() and not verify(seq)):
        generate(scenario.load(REPO / "scenarios/grasp/cylinder_cylindrical.yaml", overrides=["subject.hand_appearance=model"]),
                 seq, log=lambda s: None)
    import inspect

    import trackers.catalog  # noqa: F401  (registers the shipped trackers)
    from trackers.registry import TRACKERS as REGISTERED

    default = {t: inspect.signature(REGISTERED[t].__init__).parameters["max_points"].default for t in TRACKERS}
    rows = {}
    for tracker in TRACKERS:
        for mp in (default[tracker] + o for o in OFFSETS):
            print(f"bench_ukf_sensitivity: {tracker}, max_points={mp} ...", file=sys.stderr, flush=True)
            res = track(tracker, seq, OUT / "results" / f"{tracker}_{mp}.json", params={"max_points": mp})
            s = score(res, OUT / "scores" / f"{tracker}_{mp}")
            rows[tracker, mp] = {"fingertip": s["fingertip_error_mean_mm"], "lost": s["lost_frames"], "frames": s["frames"],
                                 "phases": {k: v["fingertip_error_mean_mm"] for k, v in s["phases"].items()}}
    f = lambda v: "n/a" if v is None else f"{v:.0f}"  # noqa: E731
    lines = [MARK, "", "## The UKFs' sensitivity to their edge samples (bench/bench_ukf_sensitivity.py)", "",
             "The error-against-time curve's sequence (scenarios/grasp/cylinder_cylindrical.yaml, the model's appearance, "
             "119 tracked frames) from the true first pose, with `max_points` (edge samples kept per camera) varied "
             f"about each tracker's default. {benchmd.machine_line()} One core, BLAS/OpenMP on one thread.", "",
             "| max_points, from the default | " + " | ".join(f"{t}: max_points | fingertip (mm) | lost | reach / close / hold (mm)"
                                                         for t in TRACKERS) + " |",
             "|---:|" + "---:|---:|---:|---|" * len(TRACKERS)]
    for o in OFFSETS:
        cells = []
        for t in TRACKERS:
            r = rows[t, default[t] + o]
            ph = r["phases"]
            cells += [f"{default[t] + o}", f(r["fingertip"]), f"{r['lost']} of {r['frames']}",
                      f"{f(ph.get('reach'))} / {f(ph.get('close'))} / {f(ph.get('hold'))}"]
        lines.append(f"| {o:+d}{' (default)' if o == 0 else ''} | " + " | ".join(cells) + " |")
    hand = [rows["ukf-hand", default["ukf-hand"] + o] for o in OFFSETS]
    ok = sum(1 for r in hand if r["lost"] == 0 and r["fingertip"] is not None and r["fingertip"] < BOUND_MM)
    tips = [r["fingertip"] for r in hand if r["fingertip"] is not None]
    spread = (f"its fingertip error from {min(tips):.0f} to {max(tips):.0f} mm, median {np.median(tips):.0f}"
              if tips else "no tracked frame at any setting")
    lines += ["", f"ukf-hand within the closing-fingers test's bound (under {BOUND_MM:.0f} mm, no lost frame) at {ok} of "
              f"{len(OFFSETS)} settings; {spread}."
              + (" The curve's single point for the UKF is one draw from this spread, not a property of the tracker."
                 if ok < len(OFFSETS) else " The result holds over the range."), ""]
    path = benchmd.replace_section(a.append, MARK, lines)
    print(f"appended to {path}")


if __name__ == "__main__":
    main()
