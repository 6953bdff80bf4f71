"""Benchmark: full-hand outlines with visibility, poses per second on one core.

The tracker's quadric hand (trackers/hand/outline.py: 38 truncated quadrics, every outline
sample with its normal, depth and visible/occluded flag) for one camera (640x480, f = 600
px, the hand 0.4 m away), vectorised over stacks of 100 and 1000 random poses (joint angles
uniform within the limits, uniformly random palm orientations). BLAS and OpenMP are held
to one thread. Best (and median) of 20 calls of 100 poses and 5 of 1000: the first calls of a
process are slower (caches and the allocator warming up). A UKF over the 26 DOF needs 53
sigma points per camera per frame: real-time stereo tracking at 30 fps needs ~3,200
projections per second.

Usage: python bench/bench_projection.py [--append BENCHMARKS.md]
"""

from __future__ import annotations

import benchmd

benchmd.environment(one_core=True)

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_projection -->"
GOAL = 3200


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--append", default=str(REPO / "BENCHMARKS.md"))
    a = ap.parse_args()
    sys.path.insert(0, str(REPO))
    from scipy.spatial.transform import Rotation

    from models.camera import Camera
    from trackers.hand.model import QuadricHand
    from trackers.hand.outline import hand_outline

    model = QuadricHand()
    K = np.array([[600.0, 0, 319.5], [0, 600, 239.5], [0, 0, 1]])
    cam_from_world = np.eye(4)
    cam_from_world[2, 3] = 0.4
    cam = Camera("c", K, np.zeros(5), np.linalg.inv(cam_from_world), (640, 480))
    rng = np.random.default_rng(0)
    lim = model.spec.limits_rad
    rows = []
    for n, reps in ((100, 20), (1000, 5)):
        q = rng.uniform(lim[:, 0], lim[:, 1], (n, 20))
        W = np.tile(np.eye(4), (n, 1, 1))
        W[:, :3, :3] = Rotation.random(n, random_state=1).as_matrix()
        W[:, :3, 3] = rng.uniform(-0.02, 0.02, (n, 3))
        hand_outline(model, cam, q[:2], world_from_hand=W[:2])  # warm-up
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            o = hand_outline(model, cam, q, world_from_hand=W)
            times.append(time.perf_counter() - t0)
            print(f"bench_projection: {n} poses in {times[-1]:.2f} s", file=sys.stderr, flush=True)
        rows.append((n, o.primitive.size, n / min(times), [n / t for t in times], float(o.visible.mean())))
    # what pf-hand's likelihood evaluates per camera: every 3rd outline sample with occlusion,
    # the oriented chamfer read, and the silhouette at 1/4 resolution (trackers/hand/likelihood.py)
    from trackers.hand.likelihood import HandLikelihood, frame_evidence

    lik = HandLikelihood(model)
    img = np.full((480, 640, 3), 200, np.uint8)
    img[::7] = 40  # edges to read
    ev = frame_evidence([img], [cam], skin=None, background=None)
    ev[0] = ev[0].__class__(ev[0].camera, ev[0].dts, rng.normal(size=ev[0].block_sum.shape), ev[0].block_rays, 4)
    lrows = []
    for part, label in ((None, "whole hand"), (1, "one digit (the thumb)")):
        for n, reps in ((100, 20), (1000, 5)):
            q = rng.uniform(lim[:, 0], lim[:, 1], (n, 20))
            W = np.tile(np.eye(4), (n, 1, 1))
            W[:, :3, :3] = Rotation.random(n, random_state=2).as_matrix()
            W[:, :3, 3] = rng.uniform(-0.02, 0.02, (n, 3))
            lik.loglik(ev, q[:2], W[:2], part=part)
            times = []
            for _ in range(reps):
                t0 = time.perf_counter()
                lik.loglik(ev, q, W, part=part)
                times.append(time.perf_counter() - t0)
            lrows.append((label, n, n / min(times)))
            print(f"bench_projection: likelihood {label} {n} poses in {min(times):.2f} s", file=sys.stderr, flush=True)
    lines = [MARK, "", "## Quadric hand projection (bench/bench_projection.py)", "",
             "Full-hand outlines with visibility (38 truncated quadrics; every outline sample's pixel, normal, depth and "
             "visible flag) for one 640x480 camera, the hand 0.4 m away, random poses; one core (BLAS/OpenMP threads = 1), "
             f"best of the repetitions. Goal: {GOAL} poses/s (53 UKF sigma points x 2 cameras x 30 fps). "
             "The first calls of a process run slower (caches and the allocator warming up: the first five runs "
             "below), which is why a run of 20 calls is timed; a tracker makes thousands.", "",
             "| poses per call | samples per pose | poses per second (best) | median of the runs | runs (poses per second, in order) | visible share |",
             "|---:|---:|---:|---:|---|---:|"]
    for n, p, best, allr, vis in rows:
        lines.append(f"| {n} | {p} | {best:.0f} | {np.median(allr):.0f} | {', '.join(f'{x:.0f}' for x in allr)} | {100 * vis:.0f} % |")
    best = max(r[2] for r in rows)
    med = max(float(np.median(r[3])) for r in rows)
    lines += ["", f"Best: {best:.0f} poses/s, {100 * best / GOAL:.0f} % of the goal"
              + (" (reached)" if best >= GOAL else " (not reached)")
              + f"; the runs' median {med:.0f} poses/s ({100 * med / GOAL:.0f} %: this machine's speed varies from call to call"
              ").", ""]
    lines += ["What pf-hand's likelihood evaluates per camera and pose (trackers/hand/likelihood.py): every 3rd "
              "outline sample with the occlusion test, the oriented chamfer read at each visible one, and the "
              "silhouette by a ray per 4x4 block (the same camera and random poses):", "",
              "| part | poses per call | poses per second |", "|---|---:|---:|"]
    lines += [f"| {label} | {n} | {r:.0f} |" for label, n, r in lrows]
    lbest = max(r for label, n, r in lrows if label == "whole hand")
    small = [r for label, n, r in lrows if label == "whole hand" and n == 100][0]
    lines += ["", f"Whole hand: {lbest:.0f} poses/s, {100 * lbest / GOAL:.0f} % of the goal"
              + (" (reached)" if lbest >= GOAL else " (not reached)")
              + f"; {small:.0f} poses/s ({100 * small / GOAL:.0f} %) in calls of 100 poses (pf-hand's default calls it with 64).", ""]
    path = benchmd.replace_section(a.append, MARK, lines)
    print(f"appended to {path}")


if __name__ == "__main__":
    main()
