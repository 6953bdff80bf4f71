"""Benchmark: conditional RBMs for grasp trajectories (issue: cRBMs for grasp trajectories,
report section 3.2). The whole experiment, from an empty output folder, by this one command:

1. The grasp trials by physics alone, with their 240 Hz tracker-sensor streams and no images:
   ``check-grasps scenarios/grasp/study.yaml --trials 8 --sensors`` (the six object and grasp
   cases x five participants x 8 trials = 240 actions; resumable through its CSV).
2. The main split: a cRBM with the report's settings (150 hidden units, order 3, 200 epochs at
   learning rate 1e-3, CD-1) trained on participants 1-3 (``crbm train``); generation from
   real starts at offsets 0..60 frames (``crbm generate``; held-out and training participants);
   classification of participants 4 and 5 (``crbm classify``). Their figures go to
   docs/studies/crbm_*.png.
3. Leave one participant out: for each participant, a cRBM trained on the four others, the
   classifiers tested on the one left out; accuracies per fold and the pooled confusion
   matrices (``-j`` folds at once).
4. The report's first experiment: a cRBM trained on one action alone, then started from that
   action's first three frames (one action per case, participant 1, trial 0).

Speed: seconds per training epoch and generated frames per second, BLAS/OpenMP on one thread
(each of the ``-j`` processes on one core).

Usage: python bench/bench_crbm.py [--append BENCHMARKS.md] [-j 2] [--output DIR] [--trials 8]
"""

from __future__ import annotations

import benchmd

benchmd.environment(one_core=True)

import shutil  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_crbm -->"
DEFAULT_OUT = REPO / "output" / "crbm_bench"
PARTICIPANTS = [1, 2, 3, 4, 5]
TRAIN, TEST = [1, 2, 3], [4, 5]
METHODS = ("crbm", "crbm_softmax", "raw_frames", "raw_trajectory")


def log(s):
    print(s, file=sys.stderr, flush=True)


def _fold(args):
    """Train on every participant but ``held``, classify ``held`` (one process)."""
    sys.path.insert(0, str(REPO))
    from sim.harness import crbm

    sensors, out, held = args
    model = out / f"model_without_p{held}.npz"
    t = crbm.train(sensors, model, participants=set(PARTICIPANTS) - {held}, log=None)
    c = crbm.classify(model, sensors, out / f"classify_p{held}", test=[held])
    return held, t, c


def _single_actions(sensors) -> list[dict]:
    """The report's first experiment (docstring, step 4)."""
    from sim.harness.crbm import load_actions
    from trackers.motion_models.crbm import CRBM
    from trackers.motion_models.trajectories import Normaliser

    rows = []
    acts = [a for a in load_actions(sensors, {1}) if a["trial"] == 0]
    for a in sorted(acts, key=lambda a: a["case"]):
        norm = Normaliser.fit([a["frames"]])
        rng = np.random.default_rng(0)
        m = CRBM.new(12, 150, 3, rng)
        m.train([norm.apply(a["frames"])], epochs=200, rate=1e-3, momentum=0.9, weight_decay=2e-4, rng=rng)
        g = norm.invert(m.generate(norm.apply(a["frames"][:3]), len(a["frames"]) - 3, rng=rng))
        d = 1000 * np.linalg.norm((g - a["frames"][3:]).reshape(-1, 4, 3), axis=2).mean(1)
        rows.append({"name": a["name"], "case": a["case"], "error_mm": float(d.mean()), "end_error_mm": float(d[-1])})
    return rows


def run(a) -> dict:
    from sim.harness import crbm
    from sim.studyset import check_grasps

    out = Path(a.output)
    sensors = out / "sensors"
    t0 = time.perf_counter()
    table = check_grasps(REPO / "scenarios" / "grasp" / "study.yaml", out / "trials.csv", jobs=a.jobs,
                         trials=a.trials, log=log, sensors_dir=sensors)
    data_s = time.perf_counter() - t0
    log("bench_crbm: the main split ...")
    model = out / "model_p123.npz"
    tr = crbm.train(sensors, model, participants=set(TRAIN), log=log)
    gen = crbm.generate(model, sensors, out / "generate", log=log)
    cls = crbm.classify(model, sensors, out / "classify", test=TEST, log=log)
    figs = REPO / "docs" / "studies"
    figs.mkdir(parents=True, exist_ok=True)
    for src, name in ((out / "generate" / "trajectories.png", "crbm_trajectories.png"),
                      (out / "generate" / "offsets.png", "crbm_offsets.png"),
                      (out / "generate" / "offset_error.png", "crbm_offset_error.png"),
                      (out / "classify" / "activations.png", "crbm_activations.png"),
                      (out / "classify" / "classes.png", "crbm_classes.png"),
                      (out / "classify" / "early.png", "crbm_early.png")):
        shutil.copyfile(src, figs / name)
    log("bench_crbm: leave one participant out ...")
    folds = {}
    with ProcessPoolExecutor(max_workers=max(1, a.jobs)) as pool:
        for held, t, c in pool.map(_fold, [(sensors, out / "lopo", p) for p in PARTICIPANTS]):
            folds[held] = {"train_s": t["train_s"], "epoch_s": t["epoch_s"], "targets": {
                tg: {"classes": d["classes"], "results": {k: {"accuracy": r["accuracy"], "confusion": r["confusion"],
                                                               "early_accuracy": r["early_accuracy"]}
                                                           for k, r in d["results"].items()}}
                for tg, d in c["targets"].items()}}
            log(f"bench_crbm: participant {held} held out: grasp type "
                f"{100 * c['targets']['grasp_type']['results']['crbm']['accuracy']:.0f} %")
    log("bench_crbm: one action per model ...")
    single = _single_actions(sensors)
    cases = [v for v in table.values() if isinstance(v, dict) and "trials" in v]
    return {"trials": a.trials, "data_s": data_s, "grasps_succeeded": sum(v["succeeded"] for v in cases),
            "grasps": sum(v["trials"] for v in cases), "train": tr, "generate": {k: gen[k] for k in (
                "offsets", "error_mm", "end_error_mm", "baselines", "frames_per_s", "gibbs")},
            "classify": {"test_participants": cls["test_participants"], "test_actions": cls["test_actions"],
                         "activation_percentiles": cls["activation_percentiles"],
                         "early_fractions": cls["early_fractions"],
                         "targets": {tg: {"classes": d["classes"], "results": {
                             k: {"accuracy": r["accuracy"], "confusion": r["confusion"],
                                 "early_accuracy": r["early_accuracy"]} for k, r in d["results"].items()}}
                             for tg, d in cls["targets"].items()}},
            "lopo": {str(k): v for k, v in sorted(folds.items())}, "single": single,
            "actions": len(gen["actions"])}


def _pct(x):
    return f"{100 * x:.1f} %"


def render(doc, a) -> list[str]:
    g, c, tr = doc["generate"], doc["classify"], doc["train"]
    lines = [MARK, "## Conditional RBMs for grasp trajectories (report 3.2)", "",
             f"{benchmd.machine_line()} Run `python bench/bench_crbm.py` from an empty output folder: "
             f"{doc['wall_s'] / 60:.1f} min with -j {doc.get('jobs', a.jobs)} (the trials by physics "
             f"{doc['data_s'] / 60:.1f} min), BLAS/OpenMP on one thread per process.", "",
             f"Data: `check-grasps scenarios/grasp/study.yaml --trials {doc['trials']} --sensors`, {doc['actions']} "
             f"actions (6 object and grasp cases x 5 participants; {doc['grasps_succeeded']} of the {doc['grasps']} "
             "grasps held the object, the failed ones are kept: an attempt is an action too); each the measured (noisy) thumb, index and "
             "middle tips and palm, 12-D, the window found from the stream, resampled to 100 frames "
             "(trackers/motion_models/trajectories.py). The cRBM has the report's settings: 150 hidden units, "
             "order 3, 200 epochs at learning rate 1e-3, CD-1; momentum 0.9 and weight decay 2e-4 (Taylor et "
             "al.'s code; the report does not state them).", "",
             f"Speed: training {tr['epoch_s']:.3f} s per epoch ({tr['actions']} actions, {tr['actions'] * 97} "
             f"frames with their pasts; {tr['train_s']:.0f} s for 200 epochs); generation "
             f"{g['frames_per_s']:.0f} frames/s with {g['gibbs']} Gibbs iterations a frame (the actions "
             "generated side by side).", "",
             "**Generation from real starts** (the model of participants 1-3; error: mean distance over the four "
             "sensors and the generated frames, mm):", "",
             "| start frame | " + " | ".join(str(k) for k in g["offsets"]) + " |",
             "|---|" + "---|" * len(g["offsets"])]
    for key, label in (("held_out", "held-out participants 4, 5"), ("training", "training participants 1-3")):
        lines.append(f"| {label} | " + " | ".join(f"{v:.1f}" for v in g["error_mm"][key]) + " |")
    lines.append("| held out, at the last frame | " + " | ".join(f"{v:.1f}" for v in g["end_error_mm"]["held_out"]) + " |")
    lines.append("| baseline: the start frame held still | " + " | ".join(f"{v:.1f}" for v in g["baselines"]["still_mm"]) + " |")
    if g["baselines"]["mean_action_mm"]:
        lines.append("| baseline: the training mean action | "
                     + " | ".join(f"{v:.1f}" for v in g["baselines"]["mean_action_mm"]) + " |")
    held, mean_a, still = g["error_mm"]["held_out"], g["baselines"]["mean_action_mm"], g["baselines"]["still_mm"]
    beats_mean = [k for k, e, b in zip(g["offsets"], held, mean_a or []) if e < b]
    beats_still = [k for k, e, b in zip(g["offsets"], held, still) if b < e]
    lines += ["", f"Against the report (\"robust when initialized with frames no further than 30 frames from the "
              f"beginning\"): here the error falls as the start moves later, {held[0]:.1f} mm from frame "
              f"{g['offsets'][0]} to {held[-1]:.1f} mm from frame {g['offsets'][-1]}. Every action of the set starts "
              "from the same resting hand, so its first frames cannot tell which of the six actions follows: from "
              "there the model generates one average-like reach. "
              + (f"From frame {beats_mean[0]} on it beats the training mean action. " if beats_mean else
                 "It never beats the training mean action. ")
              + (f"From frame {beats_still[0]} on, holding the start frame still is better (the hand is near its "
                 "hold)." if beats_still else "")]
    s = doc["single"]
    lines += ["", f"One action per model (the report's first experiment; participant 1, trial 0, started from its "
              f"first 3 frames): mean error {np.mean([r['error_mm'] for r in s]):.1f} mm (" +
              ", ".join(f"{r['case']} {r['error_mm']:.1f}" for r in s) + ").", "",
              "![generated actions](docs/studies/crbm_trajectories.png)", "",
              "![generation error against the start frame](docs/studies/crbm_offset_error.png)", "",
              "**Classification of held-out participants.** The report's network: the hidden units' activation "
              "probabilities per frame into 3 tanh units and one linear output trained to the class number; an "
              "action's class is its mean output rounded. Beside it: the same network with a softmax output, the "
              "same network on the raw 12-D frames, and a logistic regression on the raw trajectory (100 x 12).", ""]
    def pooled(tg, m):
        rs = [f["targets"][tg]["results"][m] for f in doc["lopo"].values()]
        n = [int(np.array(r["confusion"]).sum()) for r in rs]
        return sum(r["accuracy"] * k for r, k in zip(rs, n)) / sum(n)

    for tg in c["targets"]:
        lines += [f"{tg.replace('_', ' ').capitalize()} ({', '.join(c['targets'][tg]['classes'])}):", "",
                  "| classifier | participants 4, 5 | " + " | ".join(f"p{k} left out" for k in doc["lopo"])
                  + " | all folds | from the first 20 % (4, 5) |",
                  "|---|---|" + "---|" * len(doc["lopo"]) + "---|---|"]
        for m in METHODS:
            accs = [f["targets"][tg]["results"][m]["accuracy"] for f in doc["lopo"].values()]
            r = c["targets"][tg]["results"][m]
            lines.append(f"| {m} | {_pct(r['accuracy'])} | " + " | ".join(_pct(x) for x in accs)
                         + f" | {_pct(pooled(tg, m))} | {_pct(r['early_accuracy'][1])} |")
        conf = sum(np.array(f["targets"][tg]["results"]["crbm"]["confusion"]) for f in doc["lopo"].values())
        cls_ = c["targets"][tg]["classes"]
        lines += ["", f"Confusion of the report's network over all folds (rows true, columns predicted: "
                  f"{', '.join(cls_)}): " + "; ".join(f"{cls_[i]} " + " ".join(str(v) for v in row)
                                                       for i, row in enumerate(conf)) + ".", ""]
    if "grasp_type" in c["targets"]:
        got = pooled("grasp_type", "crbm")
        raw = pooled("grasp_type", "raw_trajectory")
        lines += [f"Goal (at least 90 % for the grasp type on held-out participants): the report's network "
                  f"{_pct(got)} over the five folds, {'met' if got >= 0.9 else 'not met'}. The raw-trajectory "
                  f"baseline reaches {_pct(raw)}: the testbed's grasp programs approach each grasp type its own "
                  "way (cylindrical grasps from the side, thumb up; spherical grasps and the pinch from above, "
                  "palm down, the pinch onto the small matchbox), so the "
                  "grasp type is separable without the cRBM, and the report's \"sometimes confused among "
                  "different classes\" shows only for the objects that share a grasp type.", ""]
    pc = c.get("activation_percentiles")
    if pc:
        lines += [f"With the report's training settings the hidden units stay close to 0.5 (1st, 50th and 99th "
                  f"percentiles over the held-out frames: {pc[0]:.3f}, {pc[1]:.3f}, {pc[2]:.3f}): the smooth "
                  "trajectories are predicted by the autoregressive links from the past frames, which leaves the "
                  "undirected weights little to learn; the features are nearly a linear function of the current "
                  "and past frames.", ""]
    lines += ["![hidden activations and class output](docs/studies/crbm_activations.png)", "",
              "![classes](docs/studies/crbm_classes.png)", "",
              "![early recognition](docs/studies/crbm_early.png)", ""]
    return lines


def _arguments(ap):
    ap.add_argument("--trials", type=int, default=8, help="trials per participant and case (default 8)")


def main():
    benchmd.saved_main_in(MARK, DEFAULT_OUT, "crbm.json", run, render, _arguments)


if __name__ == "__main__":
    main()
