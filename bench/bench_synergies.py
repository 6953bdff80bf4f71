"""Benchmark: finger synergies (issue: the hand tracker without help, report section 3.1.5,
dimensionality reduction).

1. The training grasps, by physics alone: ``check-grasps scenarios/studies/synergy_training.yaml
   --joints`` (six cases x five participants x four trials; every camera frame a posture).
2. The reconstruction error (RMS degrees over the 20 angles) against the number of components,
   PCA and local PCA (4 clusters), trained on participants 2-5 and measured on participant 1
   (``grasp-testbed synergies evaluate``); the plot goes to docs/studies/synergies.png.
3. ``pf-hand`` in the reduced space (PCA of participants 2-5, ``--param synergies=...``) against
   the full 26-D filter, through ``grasp-testbed study`` on participant 1's six grasps (the
   model's own appearance, trial 0, grasp-lab rig 640x480): mean fingertip error, lost frames
   and frames per second, one core per job (BLAS/OpenMP on one thread), ``-j`` jobs at once.
4. The speed-ups from an interleaved timing (:func:`interleaved_timing`): every setting in turn
   on one of the six sequences, in one process, ``--rounds`` rounds.

Usage: python bench/bench_synergies.py [--append BENCHMARKS.md] [-j 2] [--sequences DIR] [--rounds 3]
"""

from __future__ import annotations

import benchmd

benchmd.environment(one_core=True)

import csv  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_synergies -->"
OUT = REPO / "output" / "synergy_bench"
SETS = REPO / "scenarios" / "studies"
TRAIN, TEST = [2, 3, 4, 5], [1]
#: label -> pf-hand parameters (the synergies file is filled in)
SETTINGS = {
    "full 26-D": {},
    "2 synergies": {"components": 2},
    "4 synergies": {"components": 4},
    "8 synergies": {"components": 8},
    "4 synergies, one partition": {"components": 4, "partitioned": False},
    "4 synergies, 48 particles": {"components": 4, "particles": 48},
    "4 synergies, 32 particles": {"components": 4, "particles": 32},
    "4 synergies, refined in 26-D": {"components": 4, "refine_synergies": False},
}


def log(s):
    print(s, file=sys.stderr, flush=True)


def run(a) -> dict:
    from sim.harness import synergies
    from sim.harness.study import run_study

    training_postures(a.jobs)
    curve = synergies.evaluate(OUT / "joints", OUT / "evaluate", train=TRAIN, test=TEST)
    figs = REPO / "docs" / "studies"
    figs.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(OUT / "evaluate" / "synergies.png", figs / "synergies.png")
    model = pca_model(a.jobs)
    seqs = Path(a.sequences) if a.sequences else OUT / "sequences"
    only = ["subject.hand_appearance=model", "scene.background.type=texture", "subject.participant=1"]
    rows = {}
    for label, params in SETTINGS.items():
        params = dict(params)
        if "components" in params:
            params["synergies"] = str(model)
        log(f"bench_synergies: pf-hand, {label} ...")
        out = run_study("pf-hand", SETS / "hand_grasps.yaml", OUT / "studies" / label.replace(" ", "_").replace(",", ""),
                        only=only, trials=1, jobs=a.jobs, params=params or None, log=log, sequences=seqs)
        r = list(csv.DictReader(open(out / "study.csv", newline="")))
        timing = list(csv.DictReader(open(out / "timing.csv", newline="")))  # the machine's figures
        num = lambda rs, k: [float(x[k]) for x in rs if x.get(k) not in ("", "nan", None)]  # noqa: E731
        rows[label] = {"params": {k: v for k, v in params.items() if k != "synergies"}, "sequences": len(r),
                       "per_case": per_case(r),
                       "fingertip_mean_mm": float(np.mean(num(r, "fingertip_error_mean_mm"))),
                       "lost_mean": float(np.mean(num(r, "lost_frames"))),
                       "step_s": float(np.mean(num(timing, "step_time_mean_s")))}
    timing = interleaved_timing(seqs / TIMING_SEQUENCE, model, a.rounds, OUT / "timing")
    return {"curve": curve, "tracking": rows, "timing": timing}


#: the sequence of the interleaved timing (one of the studies' six)
TIMING_SEQUENCE = "cylinder_cylindrical__hand_appearancemodel__typetexture__p1__t0"


def interleaved_timing(seq, model, rounds: int, out) -> dict:
    """Time per frame of every setting, measured side by side: ``rounds`` rounds, each running
    every setting once over ``seq`` in turn, in this one process on one core with nothing else
    of the benchmark running. Per run the median of the frames' step times (the first frame's
    numba compilation does not count), per setting the median over the rounds. The studies'
    own timings run two jobs at once, each setting after the other: where the machine's speed
    drifts over the quarter of an hour they take (it did, by half, on the shared machine this
    was written on) their ratios carry the drift; these do not."""
    import json

    from sim.harness.tracking import track

    per = {label: [] for label in SETTINGS}
    for r in range(rounds):
        for label, params in SETTINGS.items():
            params = dict(params, **({"synergies": str(model)} if "components" in params else {}))
            res = track("pf-hand", seq, Path(out) / f"{label.replace(' ', '_').replace(',', '')}.json", params=params)
            steps = [f["step_s"] for f in json.loads(res.read_text())["frames"] if f.get("step_s") is not None]
            per[label].append(float(np.median(steps)))
            log(f"bench_synergies: timing round {r + 1}/{rounds}, {label}: {1000 * per[label][-1]:.0f} ms a frame")
    return {"sequence": TIMING_SEQUENCE, "rounds": rounds,
            "step_s": {k: float(np.median(v)) for k, v in per.items()}, "runs_s": per}


def training_postures(jobs: int) -> Path:
    """Step 1: the training grasps' postures (``check-grasps --joints``; resumes: the trials
    already in trials.csv are skipped). Returns the joints folder."""
    from sim.studyset import check_grasps

    check_grasps(SETS / "synergy_training.yaml", OUT / "trials.csv", jobs=jobs, log=log, joints_dir=OUT / "joints")
    return OUT / "joints"


def pca_model(jobs: int = 2, held_out: int = 1) -> Path:
    """The PCA of the training postures of every participant but ``held_out``
    (``output/synergy_bench/pca_p2345.npz`` for participant 1, the TRAIN set), learned from step
    1's postures (made first where missing; an existing file is kept): the model the reduced
    filters of this benchmark, and bench_hand_trackers.py's synergy rows, search in; a slice of
    participant ``k`` is tracked in the synergies of the other four."""
    from sim.harness import synergies

    train = set(TRAIN) if held_out == 1 else ({1} | set(TRAIN)) - {held_out}
    out = OUT / f"pca_p{''.join(map(str, sorted(train)))}.npz"
    if out.is_file():
        return out
    return synergies.learn(training_postures(jobs), out, participants=train)


def per_case(study_rows) -> dict:
    """A study's mean fingertip error (mm) per grasp case, from its study.csv rows."""
    out = {}
    for x in study_rows:
        v = x.get("fingertip_error_mean_mm")
        if v not in ("", "nan", None):
            out[x["case"]] = float(v)
    return out


def render(doc, a) -> list[str]:
    c = doc["curve"]
    lines = [MARK, "## Finger synergies (dimensionality reduction)", "",
             f"{benchmd.machine_line()} "
             f"Run `python bench/bench_synergies.py` ({doc['wall_s'] / 60:.0f} min with -j {doc.get('jobs', a.jobs)}).", "",
             f"Postures: every camera frame of scenarios/studies/synergy_training.yaml's trials (check-grasps "
             f"--joints): trained on participants {c['train_participants']} ({c['train_postures']} postures), "
             f"measured on participant {c['test_participants']} ({c['test_postures']}). Note that the testbed's "
             "grasps are driven by grasp programs, so their postures are lower-dimensional than a person's.", "",
             "| components | 0 | 1 | 2 | 3 | 4 | 6 | 8 | 10 |", "|---|---|---|---|---|---|---|---|---|"]
    pick = [0, 1, 2, 3, 4, 6, 8, 10]
    for key, name in (("pca_error_deg", "PCA, test (deg)"), ("local_pca_error_deg", f"local PCA ({c['clusters']} clusters), test (deg)"),
                      ("pca_train_error_deg", "PCA, training participants (deg)")):
        lines.append(f"| {name} | " + " | ".join(f"{c[key][k]:.2f}" for k in pick) + " |")
    lines.append("| PCA variance explained | " + " | ".join(f"{100 * c['pca_explained'][k]:.0f} %" for k in pick) + " |")
    lines += ["", "![synergies](docs/studies/synergies.png)", "",
              "`pf-hand` (64 particles, 3 layers) on participant 1's six grasps (model appearance, trial 0), the "
              "reduced filters with the PCA of participants 2-5; one core per job, BLAS/OpenMP on one thread. "
              "The reduced filters refine their estimate over the palm and the synergies' coefficients "
              "(`refine_synergies`, trackers/hand/pf_hand.py), the row `refined in 26-D` over all 26 coordinates. "
              "Goal: the reduced filter at least 2x faster than the 26-D one at no more than 20 % higher "
              "fingertip error."]
    t = doc["tracking"]
    full = t["full 26-D"]
    timing = doc.get("timing")
    if timing:  # the speed-ups from the interleaved timing (interleaved_timing)
        speed = dict(timing["step_s"])
        runs = timing["runs_s"]
        # per round, the full filter's time over the setting's (the same minutes of the machine)
        ratios = {k: [f / x for f, x in zip(runs["full 26-D"], v)] for k, v in runs.items()}
        up = {k: float(np.median(v)) for k, v in ratios.items()}
        full_runs = runs["full 26-D"]
        lines += ["", f"Time per frame: the median frame of each setting on {timing['sequence']}, the settings run in "
                  f"turn in one process on one core, {timing['rounds']} rounds; the time is the median over the rounds, "
                  "the speed-up the median over the rounds of the full filter's time over the setting's in the same "
                  f"round (its range beside it). The machine's speed varied between rounds (the full filter: "
                  f"{1000 * min(full_runs):.0f}-{1000 * max(full_runs):.0f} ms a frame). The studies' own mean (two "
                  "jobs at once, one setting after the other) is beside them for the record: the machine's speed "
                  "drifted while they ran, so their ratios are not the speed-up."]
    else:
        speed = {k: r["step_s"] for k, r in t.items()}
        ratios, up = {}, {k: speed["full 26-D"] / v for k, v in speed.items()}
    lines += ["", "| setting | fingertip error, mean (mm) | vs full | lost frames (mean) | time per frame (s) | "
              "frames/s | speed-up | over the rounds | studies' mean time per frame (s) |", "|---|---|---|---|---|---|---|---|---|"]
    for label, r in t.items():
        sp = speed.get(label)
        rr = ratios.get(label)
        cell = (f"{sp:.3f} | {1 / sp:.2f} | {up[label]:.2f}x | " + (f"{min(rr):.2f}-{max(rr):.2f}x" if rr and label != "full 26-D" else "")
                if sp else "n/a | n/a | n/a | ")
        lines.append(f"| {label} | {r['fingertip_mean_mm']:.1f} | {r['fingertip_mean_mm'] / full['fingertip_mean_mm']:.2f}x | "
                     f"{r['lost_mean']:.1f} | {cell} | {r['step_s']:.3f} |")
    lines.append("")
    ok = [label for label, r in t.items() if label != "full 26-D" and label in up
          and up[label] >= 2.0 and r["fingertip_mean_mm"] <= 1.2 * full["fingertip_mean_mm"]]
    if ok:
        low = [f"{label} ({min(ratios[label]):.3f}x)" for label in ok if ratios.get(label) and min(ratios[label]) < 2.0]
        lines.append(f"Goal (issue 17): reached by {'; '.join(ok)} (the median speed-up over the rounds)"
                     + (f"; in its slowest round under 2x: {'; '.join(low)}." if low else "."))
    else:
        within = [(up[label], label) for label, r in t.items()
                  if label != "full 26-D" and label in up and r["fingertip_mean_mm"] <= 1.2 * full["fingertip_mean_mm"]]
        best = max(within) if within else None
        lines.append("Goal (issue 17): NOT reached: no setting is both 2x faster and within 20 % of the full filter's "
                     "error" + (f"; the fastest within the error bound: {best[1]}, {best[0]:.2f}x." if best else "."))
    lines.append("")
    cases = sorted({c for r in t.values() for c in r.get("per_case", {})})
    if cases:
        lines += ["Per case (fingertip error, mm; one run each, pf-hand's seed 0). The means above rest on few "
                  "sequences whose outcome is all or nothing: where a filter loses the hand in a grasp from above its "
                  "error is several times that of a run that follows it, so one sequence more or less lost moves a mean, "
                  "and the verdict with it, by tens of percent.", "",
                  "| setting | " + " | ".join(c.replace("_", " ") for c in cases) + " |", "|---|" + "---:|" * len(cases)]
        for label, r in t.items():
            pc = r.get("per_case", {})
            lines.append(f"| {label} | " + " | ".join(f"{pc[c]:.0f}" if c in pc else "n/a" for c in cases) + " |")
        lines.append("")
    return lines


def _arguments(ap):
    ap.add_argument("--sequences", help="the hand_grasps set's sequence folder to share (default: under output/)")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of the interleaved timing (default 3)")


def main():
    benchmd.saved_main(MARK, OUT / "synergies.json", run, render, _arguments)


if __name__ == "__main__":
    main()
