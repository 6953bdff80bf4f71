"""Benchmark: the three hand trackers side by side (issue: tracking the grasping hand in all
26 DOF, report section 3.1.5).

Three parts, each saving its figures to ``output/hand_bench/PART.json`` (so the section can be
rebuilt from parts run at different times; ``--parts`` chooses what runs now; a part with no
saved figures keeps its text from the file, as it was last measured):

- ``curve``: error against time per frame on the study's cylinder grasp (participant 1, the
  model's own appearance, grasp-lab rig 640x480, 4 s): ``ukf-rigid-hand``, ``ukf-hand`` and
  ``pf-hand`` at several particle counts and annealing layers, one core (BLAS/OpenMP on one
  thread), nothing else running. The plot goes to ``docs/studies/hand_trackers_curve.png``.
- ``families``: ``grasp-testbed study`` of every tracker over the hand failure families
  (out-of-plane rotation, pixel noise, object occlusion, participant, clutter: the rigid
  hand's sets of scenarios/studies at 512x384; the grasp's opening and closing speed:
  scenarios/studies/grasp_speed.yaml), one generated set shared by the three trackers
  (``--sequences``); breakdown: fewer than 80 % of the frames within 20 mm
  (``share_under_20mm<0.8``, lost frames count as failures). Noise and clutter: seed 0 only.
- ``grasps``: the trackers on the grasp study's six cases (scenarios/studies/hand_grasps.yaml):
  participant 1 with the model's appearance and the realistic one (``--trials`` trials per
  case), participants 2-5 realistic (one trial each), and participant 1 realistic before the
  cluttered wall (one trial). Reported per slice: the share of sequences that meet the
  issue's goal (mean fingertip error under 10 mm with the model appearance, 15 mm otherwise,
  and no lost frame), the mean fingertip error and the lost frames.

Usage: python bench/bench_hand_trackers.py [--append BENCHMARKS.md] [--parts curve families grasps]
       [--trials 2] [-j 2] [--rows LABEL ...]

``--rows`` runs those rows alone (by label: ``ukf-hand`` the tracker's defaults, ``"pf-hand,
particles=256, layers=4"`` a variant) and keeps every other row of the parts run as it was last
saved (after a change that moves only some trackers' results).
"""

from __future__ import annotations

import benchmd

benchmd.environment(one_core=True)

import argparse  # noqa: E402
import csv  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_hand_trackers -->"
OUT = REPO / "output" / "hand_bench"
TRACKERS = ("ukf-rigid-hand", "ukf-hand", "pf-hand")
#: pf-hand settings of the curve: (particles, layers, refinement iterations)
PF_SETTINGS = ((16, 1, 0), (32, 2, 0), (64, 3, 0), (128, 3, 0), (16, 1, 6), (32, 2, 6), (32, 3, 6), (64, 3, 6),
               (256, 4, 6))
#: family -> (set file, --only selections)
FAMILIES = {
    "out-of-plane rotation": ("hand_out_of_plane.yaml", []),
    "pixel noise": ("hand_noise.yaml", ["seed=0"]),
    "object occlusion": ("hand_occlusion.yaml", []),
    "participant": ("hand_participant.yaml", []),
    "clutter": ("hand_clutter.yaml", ["seed=0"]),
    "grasp speed": ("grasp_speed.yaml", []),
}
RULE = "share_under_20mm<0.8"
#: grasp slices: name -> (--only selections, trials, the goal's fingertip bound in mm)
SLICES = {
    "participant 1, model appearance": (["subject.participant=1", "scene.background.type=texture",
                                         "subject.hand_appearance=model"], None, 10.0),
    "participant 1, realistic": (["subject.participant=1", "scene.background.type=texture",
                                  "subject.hand_appearance=realistic"], None, 15.0),
    **{f"participant {k}, realistic": ([f"subject.participant={k}", "scene.background.type=texture",
                                         "subject.hand_appearance=realistic"], 1, 15.0) for k in (2, 3, 4, 5)},
    "participant 1, realistic, clutter": (["subject.participant=1", "scene.background.type=clutter",
                                           "subject.hand_appearance=realistic"], 1, 15.0),
    # the goal's own count, 6 cases x 5 trials, for the best settings alone (GOAL_SLICES)
    "participant 1, model appearance, 5 trials": (["subject.participant=1", "scene.background.type=texture",
                                                   "subject.hand_appearance=model"], 5, 10.0),
    "participant 1, realistic, 5 trials": (["subject.participant=1", "scene.background.type=texture",
                                            "subject.hand_appearance=realistic"], 5, 15.0),
}
#: slices on which only the variants run (:data:`VARIANT_SLICES`), not the three trackers' defaults
GOAL_SLICES = {"participant 1, model appearance, 5 trials", "participant 1, realistic, 5 trials"}


def log(s):
    print("  " + s, file=sys.stderr, flush=True)


def part_curve(a) -> dict:
    from sim import scenario
    from sim.dataset import verify
    from sim.harness.scoring import score
    from sim.harness.tracking import track
    from sim.simulate import generate

    seq = OUT / "curve_grasp_model"
    if not (seq.is_dir() and not verify(seq)):
        generate(scenario.load(REPO / "scenarios/grasp/cylinder_cylindrical.yaml",
                               overrides=["subject.hand_appearance=model"]), seq, log=lambda s: None)
    seeds = [int(x) for x in str(a.seeds).split(",")]
    runs = [("ukf-rigid-hand", {}, [None]), ("ukf-hand", {}, [None])] + [
        ("pf-hand", {"particles": n, "layers": m, "refine": k}, seeds) for n, m, k in PF_SETTINGS]
    saved = _saved(a, "curve")
    rows = []
    for tracker, params, run_seeds in runs:
        if not _runs_now(a, tracker):  # kept as last measured (--rows)
            rows += [r for r in saved.get("rows", []) if r["tracker"] == tracker and r["params"] == params]
            continue
        per = []
        for seed in run_seeds:  # the UKFs are deterministic; pf-hand once per seed
            ps = params if seed is None else params | {"seed": seed}
            tag = tracker + "".join(f"_{k}{v}" for k, v in ps.items())
            print(f"bench_hand_trackers: curve {tag} ...", file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            res = track(tracker, seq, OUT / "curve" / f"{tag}.json", params=ps)
            wall = time.perf_counter() - t0
            s = score(res, OUT / "curve" / tag)
            per.append({"step_s": s["step_time_mean_s"], "wall_s": wall, "fingertip_mm": s["fingertip_error_mean_mm"],
                        "palm_mm": s["palm_error_mean_mm"], "keypoint_mm": s["keypoint_error_mean_mm"],
                        "lost": s["lost_frames"], "frames": s["frames"], "nees": s["nees_mean"],
                        "phases": {k: v["fingertip_error_mean_mm"] for k, v in s["phases"].items()}})
        rows.append(_over_seeds(tracker, params, run_seeds, per))
    _plot_curve(rows, REPO / "docs" / "studies" / "hand_trackers_curve.png")
    return {"rows": rows, "sequence": "scenarios/grasp/cylinder_cylindrical.yaml with subject.hand_appearance=model"}


def _over_seeds(tracker, params, seeds, per) -> dict:
    """One row of the curve from a setting's runs (one per seed): means, the fingertip error's
    range, the lost frames summed."""
    def mean(key, src=per):
        v = [r[key] for r in src if r[key] is not None]
        return float(np.mean(v)) if v else None

    tips = [r["fingertip_mm"] for r in per if r["fingertip_mm"] is not None]
    phases = {k: mean(k, [r["phases"] for r in per if k in r["phases"]]) for k in per[0]["phases"]}
    return {"tracker": tracker, "params": params, "seeds": [x for x in seeds if x is not None],
            "step_s": mean("step_s"), "wall_s": sum(r["wall_s"] for r in per), "fingertip_mm": mean("fingertip_mm"),
            "fingertip_range_mm": (min(tips), max(tips)) if tips else None, "palm_mm": mean("palm_mm"),
            "keypoint_mm": mean("keypoint_mm"), "lost": sum(r["lost"] for r in per), "frames": per[0]["frames"],
            "nees": mean("nees"), "phases": phases, "runs": per}


def _plot_curve(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, ax = plt.subplots(figsize=(7, 4.5))
    pf = [r for r in rows if r["tracker"] == "pf-hand"]
    for refine in sorted({r["params"].get("refine", 0) for r in pf}):
        pts = sorted((r["step_s"], r["fingertip_mm"], f"{r['params']['particles']}x{r['params']['layers']}",
                      r.get("fingertip_range_mm")) for r in pf if r["params"].get("refine", 0) == refine)
        label = f"pf-hand, refine={refine}" if refine else "pf-hand, no refinement"
        line, = ax.plot([1000 * p[0] for p in pts], [p[1] for p in pts], "o-" if refine else "o--", label=label)
        for t, e, _, rng in pts:  # the range over the seeds
            if rng is not None:
                ax.plot([1000 * t] * 2, list(rng), "-", color=line.get_color(), lw=1, alpha=0.6)
        for t, e, n, _ in pts:
            ax.annotate(f"{n}", (1000 * t, e), fontsize=7, xytext=(3, 3), textcoords="offset points")
    for r in rows:
        if r["tracker"] != "pf-hand":
            ax.plot(1000 * r["step_s"], r["fingertip_mm"], "s", ms=8, label=f"{r['tracker']} ({r['lost']} lost)")
    ax.axvline(200, color="grey", ls=":", lw=1)
    ax.text(205, ax.get_ylim()[1] * 0.95, "5 fps", fontsize=8, color="grey", va="top")
    ax.axhline(10, color="r", ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):  # plain numbers on the log axes (not 6x10^1)
        axis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        axis.set_minor_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}" if str(int(v))[0] in "235" else ""))
    ax.set_xlabel("time per stereo frame, ms (one core)")
    ax.set_ylabel("mean fingertip error, mm")
    ax.set_title("Cylinder grasp, participant 1, model appearance, 640x480 (particles x layers)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


#: settings other than the default, run on the participant-1 slices beside it: pf-hand's
#: lost-track threshold at 15 px^2, where its own evidence (the table below) separates the
#: failures (it then searches its wider prior and recovers); the defaults before the
#: refinement and the motion noise; four times the particles and one more layer (the
#: accuracy end of the curve, about 1 s a frame); the silhouette weighted five times the
#: default (trackers/hand/likelihood.py: it helps the model's look and hurts the realistic one);
#: the fingers in four synergies (a variant with ``components`` gets the synergies learned by
#: bench_synergies.py, participants 2-5's PCA, learned when missing: tested on participant 1
#: only, whom the synergies never saw); the tracker's hand with a forearm (trackers/hand/model.py:
#: the realistic hand's forearm is skin, in view), alone (its outline every 2 mm, and every 6 mm)
#: and with the synergies at 256 x 4; the
#: best of these with the grasped object's pixels scored as unexplained (``occluded_px2=15``,
#: trackers/hand/likelihood.py), on the look each was best on (the integer 15, as the command
#: line's ``--param occluded_px2=15`` gives it: the study's reuse key tells 15 from 15.0)
VARIANTS = {"pf-hand, lost_chamfer_px2=15": ("pf-hand", {"lost_chamfer_px2": 15.0}),
            "pf-hand, refine=0, motion_noise=0": ("pf-hand", {"refine": 0, "motion_noise": 0.0}),
            "pf-hand, particles=256, layers=4": ("pf-hand", {"particles": 256, "layers": 4}),
            "pf-hand, w_silhouette=0.1": ("pf-hand", {"w_silhouette": 0.1}),
            "pf-hand, synergies=4": ("pf-hand", {"components": 4}),
            "pf-hand, synergies=4, particles=256, layers=4": ("pf-hand", {"components": 4, "particles": 256, "layers": 4}),
            "pf-hand, forearm_m=0.15": ("pf-hand", {"forearm_m": 0.15}),
            "pf-hand, forearm_m=0.15, forearm_spacing_m=0.006": ("pf-hand", {"forearm_m": 0.15, "forearm_spacing_m": 0.006}),
            "pf-hand, forearm_m=0.15, synergies=4, particles=256, layers=4":
                ("pf-hand", {"forearm_m": 0.15, "components": 4, "particles": 256, "layers": 4}),
            "pf-hand, synergies=4, particles=256, layers=4, occluded_px2=15":
                ("pf-hand", {"components": 4, "particles": 256, "layers": 4, "occluded_px2": 15}),
            "pf-hand, forearm_m=0.15, synergies=4, particles=256, layers=4, occluded_px2=15":
                ("pf-hand", {"forearm_m": 0.15, "components": 4, "particles": 256, "layers": 4, "occluded_px2": 15}),
            "pf-hand, synergies=4, particles=256, layers=4, occluded_px2=15, residual_prior=1":
                ("pf-hand", {"components": 4, "particles": 256, "layers": 4, "occluded_px2": 15, "residual_prior": 1}),
            "pf-hand, synergies=4, particles=256, layers=4, occluded_px2=15, residual_prior=1, w_silhouette=0.1":
                ("pf-hand", {"components": 4, "particles": 256, "layers": 4, "occluded_px2": 15, "residual_prior": 1,
                             "w_silhouette": 0.1}),
            "pf-hand, forearm_m=0.15, synergies=4, particles=256, layers=4, occluded_px2=15, residual_prior=1":
                ("pf-hand", {"forearm_m": 0.15, "components": 4, "particles": 256, "layers": 4, "occluded_px2": 15,
                             "residual_prior": 1}),
            "pf-hand, synergies=4, particles=256, layers=4, occluded_px2=15, residual_prior=1, w_silhouette=0.1, sigma_px=2":
                ("pf-hand", {"components": 4, "particles": 256, "layers": 4, "occluded_px2": 15, "residual_prior": 1,
                             "w_silhouette": 0.1, "sigma_px": 2}),
            "pf-hand, synergies=4, particles=512, layers=4, occluded_px2=15, residual_prior=1, w_silhouette=0.1":
                ("pf-hand", {"components": 4, "particles": 512, "layers": 4, "occluded_px2": 15, "residual_prior": 1,
                             "w_silhouette": 0.1}),
            "pf-hand, forearm_m=0.15, synergies=4, particles=256, layers=4, occluded_px2=15, residual_prior=1, "
            "calibrate_shape=true":
                ("pf-hand", {"forearm_m": 0.15, "components": 4, "particles": 256, "layers": 4, "occluded_px2": 15,
                             "residual_prior": 1, "calibrate_shape": True})}
#: the slices a variant runs on (default: participant 1's without clutter). The forearm models
#: what only the realistic look shows, so it runs on every realistic slice; the synergies a slice
#: of participant k is tracked in are learned from the other four participants' training grasps
#: (bench_synergies.pca_model); the best realistic setting runs on every realistic slice
VARIANT_SLICES = {"pf-hand, forearm_m=0.15": lambda sl: "realistic" in sl and sl not in GOAL_SLICES,
                  "pf-hand, forearm_m=0.15, forearm_spacing_m=0.006": lambda sl: "realistic" in sl and sl not in GOAL_SLICES,
                  "pf-hand, forearm_m=0.15, synergies=4, particles=256, layers=4":
                      lambda sl: sl.startswith("participant 1, realistic") and "clutter" not in sl,
                  "pf-hand, synergies=4, particles=256, layers=4, occluded_px2=15":
                      lambda sl: sl == "participant 1, model appearance",
                  "pf-hand, forearm_m=0.15, synergies=4, particles=256, layers=4, occluded_px2=15":
                      lambda sl: sl == "participant 1, realistic",
                  "pf-hand, synergies=4, particles=256, layers=4, occluded_px2=15, residual_prior=1":
                      lambda sl: sl == "participant 1, model appearance, 5 trials",
                  "pf-hand, synergies=4, particles=256, layers=4, occluded_px2=15, residual_prior=1, w_silhouette=0.1":
                      lambda sl: sl == "participant 1, model appearance, 5 trials",
                  "pf-hand, forearm_m=0.15, synergies=4, particles=256, layers=4, occluded_px2=15, residual_prior=1":
                      lambda sl: "realistic" in sl and sl != "participant 1, realistic",
                  "pf-hand, synergies=4, particles=256, layers=4, occluded_px2=15, residual_prior=1, w_silhouette=0.1, sigma_px=2":
                      lambda sl: sl == "participant 1, model appearance, 5 trials",
                  "pf-hand, synergies=4, particles=512, layers=4, occluded_px2=15, residual_prior=1, w_silhouette=0.1":
                      lambda sl: sl == "participant 1, model appearance, 5 trials",
                  "pf-hand, forearm_m=0.15, synergies=4, particles=256, layers=4, occluded_px2=15, residual_prior=1, "
                  "calibrate_shape=true": lambda sl: sl.startswith(("participant 2,", "participant 3,", "participant 4,",
                                                                    "participant 5,"))}


def _variant_runs(sl: str) -> list:
    """(label, tracker, params) of the variants that run on slice ``sl`` (:data:`VARIANT_SLICES`)."""
    default = lambda s: s.startswith("participant 1,") and "clutter" not in s and s not in GOAL_SLICES  # noqa: E731
    return [(label, t, params) for label, (t, params) in VARIANTS.items() if VARIANT_SLICES.get(label, default)(sl)]


def _study(tracker, set_file, out, seqs, only, trials, jobs, params=None):
    from sim.harness.study import run_study

    return run_study(tracker, set_file, out, only=only or None, trials=trials, jobs=jobs, breakdown=RULE, log=log,
                     sequences=seqs, params=params)


def part_families(a) -> dict:
    result = {}
    saved = _saved(a, "families")
    figs = REPO / "docs" / "studies"
    for fam, (set_name, only) in FAMILIES.items():
        set_file = REPO / "scenarios" / "studies" / set_name
        base = OUT / "families" / Path(set_name).stem
        per = {}
        for tracker in TRACKERS:
            if not _runs_now(a, tracker):  # kept as last measured (--rows)
                kept = saved.get(fam, {}).get("trackers", {}).get(tracker)
                if kept is not None:
                    per[tracker] = kept
                continue
            print(f"bench_hand_trackers: {fam} / {tracker} ...", file=sys.stderr, flush=True)
            out = _study(tracker, set_file, base / tracker, base / "sequences", only, None, a.jobs)
            study = json.loads((out / "study.json").read_text())
            agg = list(csv.DictReader(open(out / "aggregate.csv", newline="")))
            axis = next(v for v in study["variables"] if v != "seed")
            vals = []
            for r in agg:
                if r["variable"] == axis and r["metric"] == "share_under_20mm":
                    v = r["value"].strip('"')
                    get = lambda m: next((float(x["mean"]) for x in agg if x["variable"] == axis and x["value"] == r["value"]  # noqa: E731
                                          and x["metric"] == m and x["mean"] not in ("", "nan")), None)
                    vals.append({"value": v, "share_under_20mm": get("share_under_20mm"),
                                 "fingertip_mm": get("fingertip_error_mean_mm"), "lost": get("lost_frames")})
            b = study["breakdown"].get(axis) or {}
            per[tracker] = {"axis": axis, "values": vals, "breakdown": b.get("value"), "failed": len(study.get("failed", []))}
            png = out / f"{study['set']['name']}_{axis.split('.')[-1]}.png"
            if png.is_file():
                shutil.copyfile(png, figs / f"{study['set']['name']}_{axis.split('.')[-1]}_{tracker}.png")
        result[fam] = {"set": set_name, "only": only, "trackers": per}
    return result


def part_grasps(a) -> dict:
    set_file = REPO / "scenarios" / "studies" / "hand_grasps.yaml"
    seqs = OUT / "grasps" / "sequences"
    saved = _saved(a, "grasps")
    result = {}
    for sl, (only, trials, bound) in SLICES.items():
        trials = trials or a.trials
        result[sl] = {"only": only, "trials": trials, "bound_mm": bound, "trackers": {}}
        runs = ([] if sl in GOAL_SLICES else [(t, t, None) for t in TRACKERS]) + _variant_runs(sl)
        for label, tracker, params in runs:
            if not _runs_now(a, label):  # kept as last measured (--rows)
                kept = saved.get(sl, {}).get("trackers", {}).get(label)
                if kept is not None:
                    result[sl]["trackers"][label] = kept
                continue
            if params and "components" in params:
                import bench_synergies

                held_out = int(sl.split(",")[0].split()[-1])  # "participant k, ...": the others' synergies
                params = dict(params, synergies=str(bench_synergies.pca_model(a.jobs, held_out)))
            print(f"bench_hand_trackers: grasps {sl} / {label} ...", file=sys.stderr, flush=True)
            tag = sl.replace(",", "").replace(" ", "_")
            folder = label.replace(", ", "__").replace("=", "")
            out = _study(tracker, set_file, OUT / "grasps" / tag / folder, seqs, only, trials, a.jobs, params)
            rows = list(csv.DictReader(open(out / "study.csv", newline="")))
            tips = [_num(r, "fingertip_error_mean_mm", np.inf) for r in rows]
            seen = [_num(r, "fingertip_seen_error_mean_mm", np.inf) for r in rows]
            lost = [int(float(r["lost_frames"])) for r in rows]
            ok = [t < bound and n == 0 for t, n in zip(tips, lost)]
            ok_seen = [t < bound and n == 0 for t, n in zip(seen, lost)]
            finite = [t for t in tips if np.isfinite(t)]
            result[sl]["trackers"][label] = {
                "sequences": len(rows), "meet_goal": int(sum(ok)), "meet_goal_seen": int(sum(ok_seen)),
                "fingertip_mean_mm": float(np.mean(finite)) if finite else None,
                "fingertip_median_mm": float(np.median(finite)) if finite else None,
                "seen_mean_mm": _mean_of(rows, "fingertip_seen_error_mean_mm"),
                "hidden_mean_mm": _mean_of(rows, "fingertip_hidden_error_mean_mm"),
                "hidden_share": _mean_of(rows, "tips_hidden_share"),
                "lost_mean": float(np.mean(lost)) if lost else None, "frames": int(float(rows[0]["frames"])) if rows else 0,
                "generator": _generator_version()}
    return result


def _generator_version() -> int:
    """The generator version whose sequences a study run now tracks (a study refuses any other)."""
    from sim.simulate import GENERATOR_VERSION

    return int(GENERATOR_VERSION)


#: the generator version of the grasp rows saved before rows recorded it (the sequences of 2026-12-24)
UNRECORDED_GENERATOR = 6


def _runs_now(a, label: str) -> bool:
    """Whether the row ``label`` (a tracker's name for its defaults' rows, a variant's label) runs
    now: every row without ``--rows``."""
    return a.rows is None or label in a.rows


def _saved(a, part: str) -> dict:
    """The part's figures as last saved (``output/hand_bench/PART.json``), where the rows that
    ``--rows`` leaves out are kept from (without ``--rows``: empty). Missing, a one-line exit."""
    if a.rows is None:
        return {}
    path = OUT / f"{part}.json"
    if not path.is_file():  # nothing to keep the other rows from: they would be dropped
        raise SystemExit(f"bench_hand_trackers: --rows keeps the other rows from {path}, which does not exist; "
                         f"run the part {part!r} whole (without --rows)")
    return json.loads(path.read_text())


def _num(row: dict, key: str, missing: float) -> float:
    """A study.csv cell as a float; ``missing`` where it is empty or NaN (a tracker that tracked
    no frame, or a metric the sequence has none of)."""
    v = row.get(key, "")
    return missing if v in ("", "nan") else float(v)


def _mean_of(rows: list[dict], key: str):
    """The mean of a study.csv column over the sequences that have it (None if none has)."""
    v = [x for x in (_num(r, key, np.nan) for r in rows) if np.isfinite(x)]
    return float(np.mean(v)) if v else None


def evidence_table() -> list[str]:
    """pf-hand's own lost-track evidence against its error: over every tracked frame of the
    participant-1 grasp slices, the estimate's chamfer cost (``info.chamfer_px2``, what the
    tracker compares with ``lost_chamfer_px2``) in bins, and the share of those frames whose
    fingertip error exceeds 40 mm (the scores' missed-lost rule)."""
    xs, ys = [], []
    for tag in ("participant_1_model_appearance", "participant_1_realistic"):
        base = OUT / "grasps" / tag / "pf-hand"
        for res in sorted((base / "results").glob("*.json")):
            sc = base / "scores" / res.stem / "scores.json"
            if not sc.is_file():
                continue
            err = {f["frame"]: f.get("fingertip_error_mm") for f in json.loads(sc.read_text())["frames"]}
            for f in json.loads(res.read_text())["frames"]:
                if "info" in f and err.get(f["frame"]) is not None:
                    xs.append(f["info"]["chamfer_px2"])
                    ys.append(err[f["frame"]])
    if not xs:
        return []
    xs, ys = np.asarray(xs), np.asarray(ys)
    lines = ["pf-hand's own evidence against its error (every tracked frame of the participant-1 slices above): "
             "the estimate's mean truncated squared chamfer distance, which the tracker compares with "
             "`lost_chamfer_px2` (default 40) to report Lost.", "",
             "| chamfer at the estimate (px^2) | frames | fingertip error > 40 mm | median fingertip error (mm) |",
             "|---|---:|---:|---:|"]
    for lo, hi in ((0, 5), (5, 10), (10, 15), (15, 20), (20, 30), (30, 40), (40, np.inf)):
        m = (xs >= lo) & (xs < hi)
        if m.any():
            lines.append(f"| {lo}-{hi if np.isfinite(hi) else ''} | {int(m.sum())} | {100 * (ys[m] > 40).mean():.0f} % | "
                         f"{np.median(ys[m]):.1f} |")
    return lines + [""]


def _seen_sentence(grasps: dict) -> str:
    """What the seen tips alone reach on the model-look slice: the default, 256 x 4, and 256 x 4
    in the synergies."""
    tr = grasps.get("participant 1, model appearance", {}).get("trackers", {})
    got = [(label, tr[label]) for label in ("pf-hand", "pf-hand, particles=256, layers=4",
                                            "pf-hand, synergies=4, particles=256, layers=4")
           if label in tr and "meet_goal_seen" in tr[label]]
    if not got:
        return ""
    return " On the seen tips alone, the model-look trials within the goal: " + "; ".join(
        f"{t['meet_goal_seen']} of {t['sequences']} with {label}" for label, t in got) + "."


def _generator_sentence(grasps: dict) -> str:
    """What the ``(a)`` mark of the grasp table says, where some rows carry it."""
    now = _generator_version()
    older = sorted({t.get("generator", UNRECORDED_GENERATOR) for d in grasps.values() if isinstance(d, dict)
                    for t in d["trackers"].values()} - {now})
    if not older:
        return ""
    return (f" Rows marked (a) were measured on the sequences of generator version {', '.join(map(str, older))} "
            f"and kept (`--rows`); the others on version {now}'s. Version 7 changed how the realistic hand's sleeve "
            "is drawn (sim/simulate.py `GENERATOR_VERSION`); the model's look renders the same in both (checked pixel "
            "for pixel on a training sequence), and pf-hand's default rows, rerun on version 7's sequences after the "
            "UKFs' anchored samples (2026-12-25), came out as they had on version 6's, to the digit.")


def grasp_row(sl: str, d: dict, tr: str) -> str:
    """The grasp table's row of tracker (or variant) ``tr`` on slice ``sl`` (``d``: the slice's
    figures of :func:`part_grasps`)."""
    t = d["trackers"][tr]
    f = lambda v: "n/a" if v is None else f"{v:.1f}"  # noqa: E731
    pct = lambda v: "n/a" if v is None else f"{100 * v:.0f} %"  # noqa: E731
    old = t.get("generator", UNRECORDED_GENERATOR) < _generator_version()
    return (f"| {sl} | {d['trials']} | {d['bound_mm']:g} | {tr}{' (a)' if old else ''} | {t['meet_goal']} of {t['sequences']} "
            f"({100 * t['meet_goal'] / max(t['sequences'], 1):.0f} %) | {f(t['fingertip_mean_mm'])} / "
            f"{f(t['fingertip_median_mm'])} | {f(t.get('seen_mean_mm'))} / {f(t.get('hidden_mean_mm'))} | "
            f"{pct(t.get('hidden_share'))} | {t.get('meet_goal_seen', 'n/a')} of {t['sequences']} | "
            f"{f(t['lost_mean'])} of {t['frames']} |")


def render(a) -> list[str]:
    import platform

    parts = {p: json.loads((OUT / f"{p}.json").read_text()) for p in ("curve", "families", "grasps")
             if (OUT / f"{p}.json").is_file()}
    # a part with no saved figures here keeps its text from the file, as it was measured
    previous = benchmd.section_blocks(a.append, MARK)
    lines = [MARK, "", "## The hand trackers side by side (bench/bench_hand_trackers.py)", "",
             "`ukf-rigid-hand` (the report's 6-DOF tracker), `ukf-hand` (its UKF with the 20 joint angles) and `pf-hand` "
             "(annealed, partitioned particle filter over 26 DOF, fused oriented chamfer and skin silhouette), all "
             "started from the true first pose. BLAS/OpenMP on one thread per tracking task. "
             f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}.", ""]
    if "curve" not in parts:
        lines += previous.get("### Error against time per frame", [])
    else:
        c = parts["curve"]
        lines += ["### Error against time per frame", "",
                  f"One sequence ({c['sequence']}, 119 tracked stereo frames), one tracker at a time on one core. "
                  "pf-hand's cost is particles x layers x (the whole hand + five digits) likelihood evaluations per frame. "
                  f"pf-hand runs once per seed ({', '.join(map(str, c['rows'][-1].get('seeds') or [0]))}): its figures are "
                  "the means over the seeds, the fingertip error's range beside it and the lost frames summed (one "
                  "seed's error can be far from another's: read differences between settings against that range; the "
                  "plot draws it as a bar).", "",
                  "| tracker | particles | layers | refine | time per frame (ms) | frames/s | fingertip (mm) | range over the seeds (mm) | palm (mm) | reach / close / hold fingertip (mm) | lost | NEES |",
                  "|---|---:|---:|---:|---:|---:|---:|---|---:|---|---:|---:|"]
        for r in c["rows"]:
            ph = r["phases"]
            f = lambda v: "n/a" if v is None else f"{v:.1f}"  # noqa: E731
            rng = r.get("fingertip_range_mm")
            spread = f"{rng[0]:.1f}-{rng[1]:.1f}" if rng and len(r.get("seeds") or []) > 1 else ""
            lines.append(f"| {r['tracker']} | {r['params'].get('particles', '')} | {r['params'].get('layers', '')} | "
                         f"{r['params'].get('refine', '')} | "
                         f"{1000 * r['step_s']:.0f} | {1 / r['step_s']:.1f} | {f(r['fingertip_mm'])} | {spread} | {f(r['palm_mm'])} | "
                         f"{f(ph.get('reach'))} / {f(ph.get('close'))} / {f(ph.get('hold'))} | {r['lost']} | "
                         f"{f(r['nees'])} |")
        lines += ["", "![error against time](docs/studies/hand_trackers_curve.png)", ""]
    if "families" not in parts:
        lines += previous.get("### Failure families (grasp-testbed study)", [])
    else:
        lines += ["### Failure families (grasp-testbed study)", "",
                  f"Per family and value: share of frames within 20 mm (lost frames count as failures) / mean fingertip "
                  f"error (mm) / lost frames, per tracker. Breakdown: the first value where `{RULE}`. The rigid "
                  "hand's families (all but the grasp speed) are 3 s at 512x384 with the default, realistic hand; "
                  "the grasp speed family is the study's cylinder grasp at 640x480, realistic.", ""]
        for fam, d in parts["families"].items():
            if not isinstance(d, dict):  # wall_s
                continue
            trs = d["trackers"]
            axis = next(iter(trs.values()))["axis"]
            lines += [f"**{fam}** (`scenarios/studies/{d['set']}`" + (f", `--only {' '.join(d['only'])}`" if d["only"] else "")
                      + f", axis `{axis}`)", "", "| value | " + " | ".join(trs) + " |", "|---|" + "---|" * len(trs)]
            values = [v["value"] for v in next(iter(trs.values()))["values"]]
            for k, v in enumerate(values):
                cells = []
                for t in trs.values():
                    x = t["values"][k] if k < len(t["values"]) else {}
                    f = lambda y, fmt: "n/a" if y is None else format(y, fmt)  # noqa: E731
                    cells.append(f"{f(x.get('share_under_20mm'), '.2f')} / {f(x.get('fingertip_mm'), '.1f')} / "
                                 f"{f(x.get('lost'), '.0f')}")
                lines.append(f"| {v} | " + " | ".join(cells) + " |")
            lines.append("| breakdown | " + " | ".join("not reached" if t["breakdown"] is None else f"**{t['breakdown']}**"
                                                        for t in trs.values()) + " |")
            stem = f"{Path(d['set']).stem}_{axis.split('.')[-1]}"
            pngs = [f"[{tr}](docs/studies/{stem}_{tr}.png)" for tr in trs
                    if (REPO / "docs" / "studies" / f"{stem}_{tr}.png").is_file()]
            if pngs:
                lines += ["", "Curves: " + ", ".join(pngs) + "."]
            lines.append("")
    if "grasps" not in parts:
        lines += previous.get("### The grasp study's trials (scenarios/studies/hand_grasps.yaml)", [])
    else:
        lines += ["### The grasp study's trials (scenarios/studies/hand_grasps.yaml)", "",
                  "Goal per sequence: mean fingertip error under the bound and no lost frame. Six cases (cylinder "
                  "cylindrical and spherical, cup cylindrical and spherical, box spherical, matchbox pinch) x trials. "
                  "The cylindrical grasps come from the side; the spherical and pinch grasps from above, the hand "
                  "turning from palm up to palm down during the reach. The clutter slice puts the clutter columns "
                  "on the wall behind the table, of which the grasp-lab camera, looking down at the table, sees "
                  "little. The row `pf-hand, lost_chamfer_px2=15` (participant 1 only) is pf-hand with its lost-track "
                  "threshold at 15 px^2 instead of 40, where its own evidence separates the failures (the table below, "
                  "from the default's runs on the same sequences: a setting chosen on them, not tested apart); while "
                  "lost it searches a wider prior and comes back. The row `pf-hand, refine=0, motion_noise=0` is pf-hand "
                  "without the local refinement of its estimate and without the palm's motion-grown noise "
                  "(trackers/hand/pf_hand.py, steps 1 and 3): the filter as it was before both became its default. "
                  "The row `pf-hand, particles=256, layers=4` is the accuracy end of the curve above (about 1 s a "
                  "frame on one core), to show how much of the error is the search's. The row `pf-hand, "
                  "w_silhouette=0.1` weights the skin silhouette five times the default: on the model's look it "
                  "fills the outline with the hand's own pixels; on the realistic look the forearm is skin too, and "
                  "the filter can lay the fingers back along it (trackers/hand/likelihood.py). The rows `pf-hand, "
                  "synergies=4` search and refine the fingers in four synergies, the PCA of participants 2-5's "
                  "training grasps (bench/bench_synergies.py; participant 1 is not among them), at the default "
                  "particles and at 256 x 4. The rows `pf-hand, forearm_m=0.15` give the tracker's hand a forearm "
                  "rigid with the palm (trackers/hand/model.py; the realistic hand's forearm is skin and in view), on "
                  "every realistic slice (its outline sampled every 2 mm, and with `forearm_spacing_m=0.006` every "
                  "6 mm), and on participant 1's in the synergies at 256 x 4 too. The rows ending "
                  "`occluded_px2=15` are the best setting of each look with the grasped object's pixels (colours "
                  "neither the skin nor the background model explains) scored at a constant instead of the chamfer's "
                  "truncation (trackers/hand/likelihood.py, \"Unmodelled occluders\"). The rows ending "
                  "`residual_prior=1` add the synergies' training Gaussian on the posture's part off the four "
                  "components (trackers/hand/pf_hand.py, \"Synergies\"): without it nothing holds a hidden digit's "
                  "residual; on the model's look also with the silhouette at 0.1; on participant k's slices in the synergies "
                  "of the other four participants' training grasps. The slices `5 trials` are the goal's own count, six cases x five trials (trials 0 and 1 "
                  "are the 2-trial slices' sequences), for the best settings only; on the model's look also with the "
                  "edge term sharpened (`sigma_px=2`, 3 by default: on the six worst trials of the row above it gave "
                  "5 of 6 within the bound, which the 30 did not repeat) and with twice the particles (512 x 4, about "
                  "1 s a frame). The rows ending `calibrate_shape=true` (participants 2-5) are the best realistic "
                  "setting with the tracker's hand fitted to the participant's on the first frame (a global scale and "
                  "the five digits' lengths: trackers/hand/shape.py), their keypoints scored through the fitted hand.", "",
                  "The fingertip error is split by what the cameras show: a tip is *seen* in a frame when its distal "
                  "segment covers at least a fifth of its largest pixel count over the sequence in some camera "
                  "(`tips_seen` in sim/harness/metrics.py, from the rendered part images), *hidden* otherwise. "
                  "`tips hidden` is the share of the tracked frames' tips that are hidden (a tracker that loses "
                  "frames is scored on fewer); `goal on seen tips` applies the goal's bound to the seen tips' mean "
                  "alone. Through the hold of the grasps from above no camera sees the thumb's and the index's "
                  "distal segments (nor the middle finger's, around the cup and the cylinder), in the pinch the "
                  "middle finger's: no image evidence constrains them, and their error is what the filter's prior "
                  "and the joint limits leave." + _seen_sentence(parts["grasps"]) + _generator_sentence(parts["grasps"]), "",
                  "| slice | trials per case | bound (mm) | tracker | meet the goal | fingertip mean / median (mm) | "
                  "seen / hidden tips (mm) | tips hidden | goal on seen tips | lost frames (mean) |",
                  "|---|---:|---:|---|---:|---|---|---:|---:|---:|"]
        for sl, d in parts["grasps"].items():
            if not isinstance(d, dict):  # wall_s
                continue
            lines += [grasp_row(sl, d, tr) for tr in d["trackers"]]
        lines.append("")
        lines += evidence_table()
    return lines


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--append", default=str(REPO / "BENCHMARKS.md"))
    ap.add_argument("--parts", nargs="*", choices=("curve", "families", "grasps"), default=["curve", "families", "grasps"],
                    help="parts to run now (none: rebuild the section from the saved parts)")
    ap.add_argument("--trials", type=int, default=2, help="trials per case of the participant-1 grasp slices")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--rows", nargs="+", default=None,
                    help="rows to run now, by label (a tracker's name: its defaults' rows; a variant's label); the "
                         "others are kept from the saved parts, as last measured")
    ap.add_argument("--seeds", default="0,1,2", help="pf-hand's seeds in the error-against-time curve (comma-separated)")
    a = ap.parse_args()
    sys.path.insert(0, str(REPO))
    OUT.mkdir(parents=True, exist_ok=True)
    for p in a.parts if a.rows is not None else ():  # before anything runs: the rows to keep must exist
        _saved(a, p)
    for p in a.parts:
        t0 = time.perf_counter()
        doc = {"part_curve": part_curve, "part_families": part_families, "part_grasps": part_grasps}[f"part_{p}"](a)
        doc["wall_s"] = time.perf_counter() - t0
        (OUT / f"{p}.json").write_text(json.dumps(doc, indent=1))
    path = benchmd.replace_section(a.append, MARK, render(a))
    print(f"appended to {path}")


if __name__ == "__main__":
    main()
