"""Benchmark: the hand trackers' automatic initialisation (``--init none``; issue: the hand
tracker without help, report section 3.1.5).

Through ``grasp-testbed study`` on the grasp study's six cases (scenarios/studies/hand_grasps.yaml,
``--trials`` trials each, grasp-lab rig 640x480), per hand appearance (the model's own, the
realistic hand) and participant 1-5:

- the skin-colour histogram of participant k is learned from the *other* participants'
  training sequences (scenarios/studies/hand_skin_training.yaml: trial 4 of one case, same
  appearance and background), linked into one folder per participant, so the tracked skin
  tone is never seen in training;
- ``ukf-hand --init none`` and the same tracker from the true first pose; reported: the share
  of sequences whose first estimate is within 20 mm (palm) and 15 degrees of the truth, the
  median palm and rotation errors of that estimate, the initialisation's time, and the
  fingertip error of the whole trial from either start (the goal: within 20 % of each other);
- ``pf-hand`` the same, participant 1 (its tracking costs half a second a frame);
- the initialiser alone on the trials' start pose (every case of a trial starts from the same
  pose, so the study's six sequences of a participant pose one initialisation problem six
  times): per appearance and participant over the search's seeds ``--seeds`` (0-3), the
  default against two ablations (:data:`VARIANTS`): the nominal hand's size alone (no size
  step, ``sizes=(1.0,)``) and the forward likelihood alone (``symmetric=False``), and with
  the tracker's hand given a forearm (``forearm_m=0.15``).

Each study is resumable (its folder under ``output/autoinit_bench``); one core per job
(BLAS/OpenMP on one thread), ``-j`` jobs.

Usage: python bench/bench_autoinit.py [--append BENCHMARKS.md] [--trials 1] [-j 2] [--sequences DIR]
"""

from __future__ import annotations

import benchmd

benchmd.environment(one_core=True)

import csv  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_autoinit -->"
OUT = REPO / "output" / "autoinit_bench"
SETS = REPO / "scenarios" / "studies"
PARTICIPANTS = (1, 2, 3, 4, 5)
#: slice -> (appearance, background, trackers, participants)
SLICES = {
    "model appearance": ("model", "texture", ("ukf-hand",), PARTICIPANTS),
    "realistic": ("realistic", "texture", ("ukf-hand",), PARTICIPANTS),
    "model appearance, pf-hand": ("model", "texture", ("pf-hand",), (1,)),
    "realistic, pf-hand": ("realistic", "texture", ("pf-hand",), (1,)),
}


def log(s):
    print(s, file=sys.stderr, flush=True)


def training_folder(appearance, background, k) -> Path:
    """A folder of links to the training sequences of every participant but ``k``."""
    src = OUT / "training"
    folder = OUT / "train" / f"{appearance}_{background}_not_p{k}"
    folder.mkdir(parents=True, exist_ok=True)
    for seq in sorted(src.glob(f"*__hand_appearance{appearance}__type{background}__p*")):
        if seq.name.endswith(f"__p{k}"):
            continue
        link = folder / seq.name
        if not link.exists():
            link.symlink_to(seq.resolve(), target_is_directory=True)
    return folder


def _num(r, key):
    v = r.get(key, "")
    return float(v) if v not in ("", "nan", "None") else np.nan


def run(a) -> dict:
    from sim.harness.study import run_study
    from sim.studyset import generate_set

    generate_set(SETS / "hand_skin_training.yaml", OUT / "training", jobs=a.jobs, log=log)
    seqs = Path(a.sequences) if a.sequences else OUT / "sequences"
    result = {}
    # what an earlier run left (the study is resumable): the run's time is then not a fresh run's
    reused = sorted(str(f.parent.relative_to(OUT)) for f in (OUT / "studies").glob("*/*/study.csv"))
    for sl, (appearance, background, trackers, people) in SLICES.items():
        rows = []
        for tracker in trackers:
            for k in people:
                only = [f"subject.hand_appearance={appearance}", f"scene.background.type={background}",
                        f"subject.participant={k}"]
                tag = f"{appearance}_{background}_p{k}"
                log(f"bench_autoinit: {sl} / {tracker} / participant {k} ...")
                none = run_study(tracker, SETS / "hand_grasps.yaml", OUT / "studies" / tracker / f"{tag}_none",
                                 only=only, trials=a.trials, jobs=a.jobs, init="none",
                                 train=training_folder(appearance, background, k), log=log, sequences=seqs)
                truth = run_study(tracker, SETS / "hand_grasps.yaml", OUT / "studies" / tracker / f"{tag}_truth",
                                  only=only, trials=a.trials, jobs=a.jobs, log=log, sequences=seqs)
                by_truth = {r["name"]: r for r in csv.DictReader(open(truth / "study.csv", newline=""))}
                for r in csv.DictReader(open(none / "study.csv", newline="")):
                    t = by_truth.get(r["name"], {})
                    rows.append({"tracker": tracker, "participant": k, "name": r["name"],
                                 "within": _num(r, "init_within_goal"), "palm_mm": _num(r, "init_palm_error_mm"),
                                 "rot_deg": _num(r, "init_rotation_error_deg"), "init_s": _num(r, "init_time_s"),
                                 "init_frame": _num(r, "init_frame"),
                                 "tip_none_mm": _num(r, "fingertip_error_mean_mm"),
                                 "tip_truth_mm": _num(t, "fingertip_error_mean_mm"),
                                 "lost_none": _num(r, "lost_frames"), "lost_truth": _num(t, "lost_frames")})
        result[sl] = {"appearance": appearance, "background": background, "rows": rows}
    return {"slices": result, "trials": a.trials, "start_pose": start_pose(a, seqs), "reused_studies": reused}


#: the start-pose table's initialiser settings: name -> AutoInitialiser keywords
VARIANTS = {"default": {}, "nominal size": {"sizes": (1.0,)}, "forward ranking": {"symmetric": False},
            "forearm": {"forearm_m": 0.15}}
#: what a variant gives the tracker's quadric hand rather than the initialiser
MODEL_KEYS = ("forearm_m",)


def _start_job(job) -> dict:
    """One initialisation of the start pose (module docstring): errors of its best hypothesis."""
    import time

    from sim.dataset import Sequence
    from sim.groundtruth import palm_pose
    from sim.harness.metrics import INIT_GOAL_DEG, INIT_GOAL_MM, rotation_error
    from sim.harness.tracking import train_hand_skin_model
    from trackers.hand.autoinit import AutoInitialiser
    from trackers.hand.likelihood import HandLikelihood
    from trackers.hand.model import QuadricHand

    seq_dir, train, appearance, k, seed, variant = job
    skin = train_hand_skin_model(train)
    s = Sequence(seq_dir)
    images = [s.image(c, "rgb", 0) for c in s.camera_names]
    kw = dict(VARIANTS[variant])
    model = QuadricHand(**{key: kw.pop(key) for key in MODEL_KEYS if key in kw})
    auto = AutoInitialiser(HandLikelihood(model), skin, **kw)
    t0 = time.perf_counter()
    res = auto.init(s.rig, images, np.random.default_rng(seed))
    spent = time.perf_counter() - t0
    Wt, W = palm_pose(s.groundtruth, 0), res.world_from_hand[0]
    s.close()
    palm = 1000 * float(np.linalg.norm(W[:3, 3] - Wt[:3, 3]))
    rot = float(np.degrees(np.linalg.norm(rotation_error(W, Wt))))
    return {"appearance": appearance, "participant": k, "seed": seed, "variant": variant, "palm_mm": palm,
            "rot_deg": rot, "within": palm <= INIT_GOAL_MM and rot <= INIT_GOAL_DEG, "init_s": spent, "scale": res.scale}


def start_pose(a, seqs: Path) -> list[dict]:
    """The initialiser alone on the start pose (module docstring), ``a.jobs`` processes."""
    from multiprocessing import get_context

    jobs = []
    for appearance in ("model", "realistic"):
        for k in PARTICIPANTS:
            seq = seqs / f"cylinder_cylindrical__hand_appearance{appearance}__typetexture__p{k}__t0"
            if not (seq / "meta.json").exists():
                raise FileNotFoundError(f"{seq}: the study's sequence is missing (run the studies first)")
            for seed in range(a.seeds):
                for variant in VARIANTS:
                    jobs.append((seq, training_folder(appearance, "texture", k), appearance, k, seed, variant))
    log(f"bench_autoinit: the start pose, {len(jobs)} initialisations ...")
    with get_context("spawn").Pool(a.jobs) as pool:
        return list(pool.imap(_start_job, jobs))


def _verdict(doc) -> str:
    """The goal's line: the rows (slice, participant) with the first estimate within the goal on
    at least 90 % of the sequences, and those whose fingertip error from it is within 20 % of
    the error from the true first pose (or below it)."""
    init_ok, track_ok, n = [], [], 0
    for sl, part in doc["slices"].items():
        for k in sorted({r["participant"] for r in part["rows"]}):
            rs = [r for r in part["rows"] if r["participant"] == k]
            n += 1
            name = f"{sl} p{k}"
            if np.mean(np.nan_to_num([r["within"] for r in rs])) >= 0.9:
                init_ok.append(name)
            none, truth = np.nanmean([r["tip_none_mm"] for r in rs]), np.nanmean([r["tip_truth_mm"] for r in rs])
            if none <= 1.2 * truth:
                track_ok.append(name)
    reached = len(init_ok) == n and len(track_ok) == n
    return (f"Goal (issue 17): {'reached' if reached else 'NOT reached'}: the first estimate within the goal on at "
            f"least 90 % of the sequences in {len(init_ok)} of the {n} rows; tracking from it within 20 % of tracking "
            f"from the true first pose (or better) in {len(track_ok)} of {n} ({', '.join(track_ok) or 'none'}).")


def _fmt(x, f="{:.0f}"):
    return "-" if x is None or not np.isfinite(x) else f.format(x)


def render(doc, a) -> list[str]:
    lines = [MARK, "## Automatic initialisation of the hand trackers (`--init none`)", "",
             f"{benchmd.machine_line()}  ",
             f"Grasp study, six cases x {doc['trials']} trial(s), grasp-lab rig 640x480, textured wall; the skin "
             "histogram of participant k learned from the other participants' training sequences "
             "(scenarios/studies/hand_skin_training.yaml); one core per job, BLAS/OpenMP on one thread; "
             f"run `python bench/bench_autoinit.py` ({doc['wall_s'] / 60:.0f} min with -j {doc.get('jobs', a.jobs)}"
             + (f", reusing {len(doc['reused_studies'])} of the {2 * sum(len(v[2]) * len(v[3]) for v in SLICES.values())} "
                f"studies from an earlier run, {sum(r.endswith('_truth') for r in doc['reused_studies'])} of them from the "
                "true first pose" if doc.get("reused_studies") else "")
             + "). Goal: the first "
             "estimate within 20 mm (palm) and 15 degrees on at least 90 % of sequences for every participant, "
             "and tracking from it within 20 % of tracking from the true first pose. The init times include numba's first "
             "compilation in each worker, and other work shared the machine part of the time: upper bounds.", "",
             "| slice | tracker | participant | sequences | init within goal | palm error median (mm) | "
             "rotation error median (deg) | init time mean (s) | fingertip, from init none (mm) | "
             "fingertip, from truth (mm) | lost frames none / truth |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for sl, part in doc["slices"].items():
        rows = part["rows"]
        for tracker in sorted({r["tracker"] for r in rows}):
            for k in sorted({r["participant"] for r in rows if r["tracker"] == tracker}):
                rs = [r for r in rows if r["tracker"] == tracker and r["participant"] == k]
                col = lambda key: np.array([r[key] for r in rs], float)  # noqa: E731
                within = np.nan_to_num(col("within"))
                lines.append(
                    f"| {sl} | {tracker} | {k} | {len(rs)} | {within.sum():.0f}/{len(rs)} ({100 * within.mean():.0f} %) | "
                    f"{_fmt(np.nanmedian(col('palm_mm')))} | {_fmt(np.nanmedian(col('rot_deg')))} | "
                    f"{_fmt(np.nanmean(col('init_s')), '{:.1f}')} | {_fmt(np.nanmean(col('tip_none_mm')))} | "
                    f"{_fmt(np.nanmean(col('tip_truth_mm')))} | {_fmt(np.nanmean(col('lost_none')))} / "
                    f"{_fmt(np.nanmean(col('lost_truth')))} |")
    lines += ["", _verdict(doc), ""]
    rows = doc.get("start_pose") or []
    if rows:
        seeds = sorted({r["seed"] for r in rows})
        lines += [f"The initialiser alone on the trials' start pose (the six cases of a trial start from the same pose: the table "
                  f"above counts one initialisation six times), over the search's seeds {seeds[0]}-{seeds[-1]}: the default "
                  "against the nominal hand's size alone (no size step, `sizes=(1.0,)`, trackers/hand/autoinit.py step 8), "
                  "the forward likelihood alone (`symmetric=False`, steps 6 and 8) and the tracker's hand with a forearm "
                  "(`forearm_m=0.15`, trackers/hand/model.py: the realistic hand's forearm is skin and in view). Turned over: "
                  "more than 150 degrees off; size: the found scale's median (the participants': 1.0, 0.92, 1.085, 0.965, "
                  "1.04).", "",
                  "| appearance | participant | within goal | turned over | palm error median (mm) | size found | "
                  + "".join(f"within goal, {v} | turned over | palm error median (mm) | " for v in list(VARIANTS)[1:])
                  + "init time mean (s), default / nominal size |",
                  "|---|---|" + "---|" * (4 + 3 * (len(VARIANTS) - 1) + 1)]
        groups = sorted({(r["appearance"], r["participant"]) for r in rows})
        for look, k in groups + [("all", None)]:
            cells = []
            mine = [r for r in rows if look == "all" or (r["appearance"], r["participant"]) == (look, k)]
            for variant in VARIANTS:
                rs = [r for r in mine if r["variant"] == variant]
                cells += [f"{sum(r['within'] for r in rs)}/{len(rs)}", f"{sum(r['rot_deg'] > 150 for r in rs)}",
                          _fmt(np.median([r["palm_mm"] for r in rs]))]
                if variant == "default":
                    cells.append("" if look == "all" else _fmt(np.median([r["scale"] for r in rs]), "{:.2f}"))
            t = [np.mean([r["init_s"] for r in mine if r["variant"] == v]) for v in ("default", "nominal size")]
            lines.append(f"| {look} | {'' if k is None else k} | " + " | ".join(cells) + f" | {t[0]:.1f} / {t[1]:.1f} |")
        lines.append("")
    return lines


def _arguments(ap):
    ap.add_argument("--trials", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=4, help="the search's seeds of the start-pose table")
    ap.add_argument("--sequences", help="the hand_grasps set's sequence folder to share (default: under output/)")


def main():
    benchmd.saved_main(MARK, OUT / "autoinit.json", run, render, _arguments)


if __name__ == "__main__":
    main()
