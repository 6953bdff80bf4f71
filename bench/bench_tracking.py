"""Benchmark and experiment: the report's stereo UKF hand tracker (section 3.1.4), filter steps.

1. The experiment: three stereo sequences at 1024x768 (generated once into
   ``output/experiments/`` and reused while they verify and the generator version is the
   same): the hand moving rigidly in 6 DOF before a white background
   (``scenarios/tracking/white_rigid.yaml``, 200 frames), the same motion before
   clutter, and a grasp trial of the study (``scenarios/demo/cup_grasp.yaml`` at 1024x768:
   the fingers move while the tracker holds them fixed); and the white-background sequence with the
   tracker's own quadric hand rendered (``subject.hand_appearance=model``). ``ukf-rigid-hand`` tracks each
   from the true first pose, and the white-background one once more with its hand given a forearm
   (``forearm_m=0.15``, :mod:`trackers.hand.model`); ``ukf-hand`` and ``pf-hand`` (the 26-DOF
   trackers, at their defaults) track both white-background sequences too, for their NEES;
   the scores go into the table.
2. Step times on one core (BLAS threads = 1): the tracker's step (the 18-D UKF with the
   stereo edge observation, everything included but reading the images) and its frame
   rate; the filter alone on a stand-in of the same size (18-D constant-acceleration state,
   a 240-D observation: 60 points on the pose seen by two pinhole cameras) for our UKF and
   FilterPy's ``UnscentedKalmanFilter`` with the same sigma points, as a ratio; an SIR step
   (constant-acceleration propagation, a Gaussian likelihood on the 6-D pose, systematic
   resampling) for 1,000 and 10,000 particles.

Usage: python bench/bench_tracking.py [--append BENCHMARKS.md]
"""

from __future__ import annotations

import benchmd

benchmd.environment(one_core=True)

import argparse  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_tracking -->"
EXPERIMENTS = {
    "white background, rigid 6 DOF": ("scenarios/tracking/white_rigid.yaml", []),
    "clutter, rigid 6 DOF": ("scenarios/tracking/white_rigid.yaml", [
        "scene.background.type=clutter", "scene.background.clutter_count=20", "scene.background.distance_m=0.8",
        "scene.floor_color_rgb=[0.5,0.5,0.5]", "scene.lighting.ambient=0.4"]),
    "grasp trial (fingers move)": ("scenarios/demo/cup_grasp.yaml", ["rig.size_px=[1024,768]", "rig.focal_px=1280"]),
    # the white-background sequence with the tracker's own quadric hand rendered: no model mismatch,
    # so what is left of the overconfidence is the filter's (issue 16's NEES goal)
    "model-appearance hand, white background, rigid 6 DOF": ("scenarios/tracking/white_rigid.yaml",
                                                             ["subject.hand_appearance=model"]),
}
#: tracker parameters per row (default: none); the rows above with a parameter of their own
#: track the same sequence as the row whose label starts the same way
TRACKER_PARAMS = {"white background, rigid 6 DOF, the tracker's hand with a forearm": {"forearm_m": 0.15}}
EXPERIMENTS["white background, rigid 6 DOF, the tracker's hand with a forearm"] = EXPERIMENTS["white background, rigid 6 DOF"]
#: the 26-DOF trackers on the two white-background sequences (issue 16's NEES goal is on the white
#: background), at their defaults: a row per tracker, its label the sequence's and the tracker's
HAND_TRACKERS = ("ukf-hand", "pf-hand")
for _label in ("white background, rigid 6 DOF", "model-appearance hand, white background, rigid 6 DOF"):
    for _t in HAND_TRACKERS:
        EXPERIMENTS[f"{_label}, {_t}"] = EXPERIMENTS[_label]
#: and on the realistic hand with their hand given a forearm, as the rigid tracker's row above: the
#: realistic hand's forearm is skin and in view, the quadric hand is cut at the wrist
for _t in HAND_TRACKERS:
    _label = f"white background, rigid 6 DOF, {_t}, the tracker's hand with a forearm"
    EXPERIMENTS[_label] = EXPERIMENTS["white background, rigid 6 DOF"]
    TRACKER_PARAMS[_label] = {"forearm_m": 0.15}
#: pf-hand is random: its white-background rows again with two more seeds, and the realistic hand with
#: the forearm decided from the first frame (``forearm_auto_m``), so that one run's NEES is seen
#: beside the scatter of others
for _label in ("white background, rigid 6 DOF", "model-appearance hand, white background, rigid 6 DOF"):
    for _seed in (1, 2):
        EXPERIMENTS[f"{_label}, pf-hand, seed {_seed}"] = EXPERIMENTS[_label]
        TRACKER_PARAMS[f"{_label}, pf-hand, seed {_seed}"] = {"seed": _seed}
for _seed in (0, 1, 2):
    _label = f"white background, rigid 6 DOF, pf-hand, the forearm decided from the first frame, seed {_seed}"
    EXPERIMENTS[_label] = EXPERIMENTS["white background, rigid 6 DOF"]
    TRACKER_PARAMS[_label] = {"forearm_auto_m": 0.15, "seed": _seed}


def tracker_of(label: str) -> str:
    """The tracker a row runs: the one its label names after a comma, else the report's rigid UKF."""
    return next((t for t in HAND_TRACKERS if label.endswith(f", {t}") or f", {t}," in label), "ukf-rigid-hand")


def _sequence(label, path, overrides, log):
    from sim import scenario
    from sim.dataset import Sequence
    from sim.simulate import generate

    out = REPO / "output" / "experiments" / label.split(",")[0].split(" (")[0].replace(" ", "_")
    if benchmd.reusable(out):
        return out
    shutil.rmtree(out, ignore_errors=True)  # unfinished, damaged or of an older generator
    log(f"bench_tracking: generating {out.name} ...")
    generate(scenario.load(REPO / path, overrides=overrides), out, log=lambda s: None)
    Sequence(out).close()
    return out


def steady_step_s(results_path) -> float | None:
    """The mean step time (s) of a results file's frames after its first (None without
    frames): the first step of a fresh process compiles the numba kernels (5.7 s for
    ukf-rigid-hand on a fresh checkout, which alone put 29 ms on the mean of 199 frames); the
    score's ``step_time_mean_s`` keeps it. (A tracker's per-sequence work on its first step,
    such as pf-hand's shape calibration, which these rows do not use, would be left out too.)"""
    import json

    steps = [f["step_s"] for f in json.loads(Path(results_path).read_text())["frames"]]
    return float(np.mean(steps[1:] if len(steps) > 1 else steps)) if steps else None


def _filter_timings(log):
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    from trackers.filters import particle as pf
    from trackers.filters.kalman import Gaussian
    from trackers.filters.ukf import merwe_weights, ukf_predict, ukf_update
    from trackers.hand.rigid_ukf import ca_noise, ca_transition, pose_matrix

    rng = np.random.default_rng(0)
    dt = 1 / 30
    F, Q = ca_transition(dt), ca_noise(dt, 2.0, 40.0)
    pts = rng.uniform(-0.05, 0.05, (60, 3))
    K = np.array([[1100.0, 0, 512], [0, 1100, 384], [0, 0, 1]])
    cams = [np.array([[1, 0, 0, -0.1], [0, 1, 0, 0], [0, 0, 1, 0.55]]), np.array([[1, 0, 0, 0.1], [0, 1, 0, 0], [0, 0, 1, 0.55]])]

    def h_batch(X):  # (..., 18) -> (..., 240)
        W = pose_matrix(X[..., :6])
        P = np.einsum("...ij,pj->...pi", W[..., :3, :3], pts) + W[..., None, :3, 3]
        out = []
        for C in cams:
            Pc = P @ C[:, :3].T + C[:, 3]
            uv = (Pc @ K.T)[..., :2] / Pc[..., 2:3]
            out.append(uv.reshape(uv.shape[:-2] + (-1,)))
        return np.concatenate(out, -1)

    x0 = np.zeros(18)
    R = np.eye(240) * 4.0
    z = h_batch(x0) + rng.normal(0, 2, 240)
    w = merwe_weights(18, alpha=0.5, beta=2.0, kappa=0.0)
    g = Gaussian(x0, np.eye(18) * 1e-4)

    def ours():
        gp, _ = ukf_predict(g, lambda X: X @ F.T, Q, w=w)
        return ukf_update(gp, z, h_batch, R=R, w=w)

    ref = UnscentedKalmanFilter(dim_x=18, dim_z=240, dt=dt, hx=lambda x: h_batch(x), fx=lambda x, dt_: F @ x,
                                points=MerweScaledSigmaPoints(18, alpha=0.5, beta=2.0, kappa=0.0))
    ref.Q, ref.R = Q, R

    def theirs():
        ref.x, ref.P = x0.copy(), np.eye(18) * 1e-4
        ref.predict()
        ref.update(z)

    def best(fn, reps):
        fn()
        t = []
        for _ in range(reps):
            t0 = time.perf_counter()
            fn()
            t.append(time.perf_counter() - t0)
        return min(t)

    t_ours, t_fp = best(ours, 30), best(theirs, 30)
    g1 = ours()[0]
    theirs()
    agree = float(np.abs(g1.mean - ref.x).max())
    log(f"bench_tracking: UKF step ours {1e3 * t_ours:.2f} ms, FilterPy {1e3 * t_fp:.2f} ms")
    pf_rows = []
    for n in (1000, 10000):
        parts = rng.normal(0, 0.01, (n, 18))
        logw = np.full(n, -np.log(n))
        zpose = np.zeros(6)

        def step():
            return pf.sir_step(parts, logw, lambda p, r: p @ F.T + r.multivariate_normal(np.zeros(18), Q, len(p)),
                               loglik=lambda p: -0.5 * (((p[:, :6] - zpose) / 0.005) ** 2).sum(1), rng=np.random.default_rng(1),
                               ess_fraction=1.1)  # always resample: the worst case

        pf_rows.append((n, best(step, 10)))
    return t_ours, t_fp, agree, pf_rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--append", default=str(REPO / "BENCHMARKS.md"))
    a = ap.parse_args()
    sys.path.insert(0, str(REPO))
    from sim.harness.scoring import score
    from sim.harness.tracking import track

    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    rows = []
    for label, (path, over) in EXPERIMENTS.items():
        seq = _sequence(label, path, over, log)
        params = TRACKER_PARAMS.get(label, {})
        tracker = tracker_of(label)
        tag = "".join(f"_{k}{v}" for k, v in params.items())
        name = "ukf" if tracker == "ukf-rigid-hand" else tracker
        res = REPO / "output" / "experiments" / f"{seq.name}_{name}{tag}.json"
        log(f"bench_tracking: tracking {seq.name} with {tracker} {params or ''}...")
        track(tracker, seq, res, params=params)
        rows.append((label, path, over, {**score(res), "step_steady_s": steady_step_s(res)}))
    t_ours, t_fp, agree, pf_rows = _filter_timings(log)
    lines = [MARK, "", "## The report's stereo UKF hand tracker (bench/bench_tracking.py)", "",
             "`ukf-rigid-hand` (18-D state of (3.136), edge observations along the model's contour normals in both "
             "cameras, the digits held at their first-frame angles), initialised with the true first pose, on stereo "
             "sequences at 1024x768; one core (BLAS threads = 1). Keypoint error: the 20 joint centres and tips, mean. "
             "Goal on the white background: mean error under 10 mm and no lost track. The first three rows render the "
             "default (realistic) hand, the fourth the tracker's own quadric hand; the last tracks the first row's "
             "sequence with the tracker's hand given a forearm (`--param forearm_m=0.15`: the realistic hand's forearm "
             "is skin and in view). The rows ending `ukf-hand` and `pf-hand` track the two white-background sequences with "
             "the 26-DOF trackers at their defaults (pf-hand: 64 particles x 3 layers), and the realistic one once more "
             "with their hand given the forearm too; their step includes the 20 joint angles. pf-hand is random: its rows "
             "with a seed run it again with that seed, and those with the forearm decided from the first frame "
             "(`--param forearm_auto_m=0.15`) track the realistic hand with a forearm where its first frame shows one. NEES: consistent when its mean over the "
             "frames lies inside the two-sided 95 % interval of that mean (sim/harness/metrics.py), overconfident above it. A "
             "filter's errors are correlated from frame to frame even when it is consistent, so the interval is that of "
             "chi-square variables with the frames' degrees of freedom widened by the NEES series' own integrated "
             "autocorrelation (trackers/filters/consistency.py; counted as independent frames, the interval of the rows that track all 199 frames would be "
             "5.53-6.49 for every row). Its two marginals, the position's and the "
             "rotation's errors against their own blocks of the covariance (3 dof each), show "
             "whether a total inside the interval is one block over and the other under. Step: the mean over the frames after the "
             "first (the first call of a process compiles the numba kernels).", "",
             "| sequence | frames | palm error mean | keypoint error mean | frames under 10 / 20 / 40 mm | lost | "
             "missed lost | NEES mean (6 dof) | its 95 % interval | NEES position / rotation (3 dof each) | NIS / dof | step | tracker fps |",
             "|---|---:|---:|---:|---|---:|---:|---:|---|---|---:|---:|---:|"]
    for label, path, over, s in rows:
        f = lambda v, d=1: "-" if v is None else f"{v:.{d}f}"  # noqa: E731
        lines.append(f"| {label} (`{path}`{', ' + ' '.join(over) if over else ''}) | {s['frames']} | "
                     f"{f(s['palm_error_mean_mm'])} mm | {f(s['keypoint_error_mean_mm'])} mm | "
                     f"{100 * s['share_under_10mm']:.0f} / {100 * s['share_under_20mm']:.0f} / "
                     f"{100 * s['share_under_40mm']:.0f} % | {s['lost_frames']} | {s['missed_lost_frames']} | "
                     f"{f(s['nees_mean'])}{' (' + s['nees_consistency'] + ')' if s.get('nees_consistency') else ''} | "
                     f"{'-' if not s.get('nees_interval') else f(s['nees_interval'][0], 2) + '-' + f(s['nees_interval'][1], 2)} | "
                     f"{f(s.get('nees_position_mean'))} / {f(s.get('nees_rotation_mean'))} | {f(s['nis_per_dof_mean'], 2)} | {f(None if s['step_steady_s'] is None else 1e3 * s['step_steady_s'], 0)} ms | "
                     f"{f(None if not s['step_steady_s'] else 1 / s['step_steady_s'])} |")
    lines += ["", "Filter steps alone (18-D state, 240-D observation stand-in, scaled sigma points alpha 0.5):", "",
              "| filter | step | |", "|---|---:|---|",
              f"| our UKF (vectorised over sigma points) | {1e3 * t_ours:.2f} ms | |",
              f"| FilterPy UnscentedKalmanFilter, same problem and points | {1e3 * t_fp:.2f} ms | FilterPy's time over "
              f"ours: {t_fp / t_ours:.2f}; means agree to {agree:.1e} |"]
    for n, t in pf_rows:
        lines.append(f"| SIR, {n} particles (propagate, weight, systematic resampling) | {1e3 * t:.2f} ms | |")
    white = rows[0][3]
    lines += ["", f"Goal (issue 6): the full 6-DOF tracker at 30 fps on one core: {1 / white['step_steady_s']:.1f} fps "
              + ("(reached)." if 1 / white["step_steady_s"] >= 30 else "(not reached)."),
              f"Filter step faster than FilterPy's: {'yes' if t_ours < t_fp else 'no'}.", ""]
    path = benchmd.replace_section(a.append, MARK, lines)
    print(f"appended to {path}")


if __name__ == "__main__":
    main()
