"""Benchmark: the ICRA'09 body tracker (``mass-spring-body``, report section 2.1) on the body
scenes, every run started with ``--init none`` (the tracker initialises itself from the
relaxed stance), through ``grasp-testbed study``.

The tracker at its defaults is ours (``limb_stereo`` and ``hand_proposal`` on); the paper's
claims are measured on the paper's tracker, :data:`PAPER` (``--param limb_stereo=false --param
hand_proposal=0``), and the same scenes are run by ours beside it.

1. The wave scene for the five persons (``scenarios/studies/body_persons.yaml``): mean 2D error
   of the 16 points (px, left camera), mean 3D error (mm) split into lateral and depth parts
   in the camera frame, lost limbs; the occlusion model ablated (``--param occlusion=false``)
   beside it; the tracker's seeds 0-2 at the defaults, without the hand proposal, as the paper's
   tracker and as the paper's with ``hand_stereo``.
2. The paper's claims on the paper's tracker: the occlusion model ablated on the motions of
   ``body_motions.yaml`` and on the forearms crossing over with five seeds
   (``body_crossing.yaml``); most of the error in depth; knee bends and a folded calf: the knees'
   flexion against the truth.
3. Turning away (``turn_sideways.yaml``, 0-135 degrees): the breakdown angle where the 2D error
   first exceeds 10 px; legs crossing (``legs_crossing.yaml``): the legs' errors by yaw; both
   by the paper's tracker and by ours. The other body families (arm speed, folding and opening
   the arms, clutter, a panning head, clothing the wall's colour) by ours, with their breakdown
   points.
4. Speed on one core (BLAS and OpenMP on one thread, numba's kernels are single-threaded): the
   tracker stepped over person 1's wave sequence in this process, with the paper's particle
   counts (200 per limb, 100 for the head), and the time split the paper reports; ours and
   the paper's.

Usage: python bench/bench_body_tracker.py [--append BENCHMARKS.md] [-j 2] [--render-only]
"""

from __future__ import annotations

import benchmd

benchmd.environment(one_core=True)

import csv  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_body_tracker -->"
OUT = REPO / "output" / "body_bench"
SETS = REPO / "scenarios" / "studies"
#: the paper's tracker: the single view for the limbs, no hand proposals (the defaults are ours)
PAPER = {"limb_stereo": False, "hand_proposal": 0.0}
#: study folder -> (set file, tracker parameters, folder whose sequences it shares)
STUDIES = {
    "persons": ("body_persons.yaml", {}, None),
    "persons_noocc": ("body_persons.yaml", {"occlusion": False}, "persons"),
    # the tracker's seeds 1 and 2, and the options, on the same sequences
    "persons_seed1": ("body_persons.yaml", {"seed": 1}, "persons"),
    "persons_seed2": ("body_persons.yaml", {"seed": 2}, "persons"),
    "persons_noprop": ("body_persons.yaml", {"hand_proposal": 0.0}, "persons"),
    "persons_noprop_seed1": ("body_persons.yaml", {"hand_proposal": 0.0, "seed": 1}, "persons"),
    "persons_noprop_seed2": ("body_persons.yaml", {"hand_proposal": 0.0, "seed": 2}, "persons"),
    "persons_paper": ("body_persons.yaml", PAPER, "persons"),
    "persons_paper_seed1": ("body_persons.yaml", PAPER | {"seed": 1}, "persons"),
    "persons_paper_seed2": ("body_persons.yaml", PAPER | {"seed": 2}, "persons"),
    "persons_paperstereo": ("body_persons.yaml", PAPER | {"hand_stereo": True}, "persons"),
    "persons_paperstereo_seed1": ("body_persons.yaml", PAPER | {"hand_stereo": True, "seed": 1}, "persons"),
    "persons_paperstereo_seed2": ("body_persons.yaml", PAPER | {"hand_stereo": True, "seed": 2}, "persons"),
    # the paper's claims, on the paper's tracker; and the same scenes by ours
    "motions": ("body_motions.yaml", PAPER, None),
    "motions_noocc": ("body_motions.yaml", PAPER | {"occlusion": False}, "motions"),
    "motions_ours": ("body_motions.yaml", {}, "motions"),
    "crossing": ("body_crossing.yaml", PAPER, None),
    "crossing_noocc": ("body_crossing.yaml", PAPER | {"occlusion": False}, "crossing"),
    "crossing_ours": ("body_crossing.yaml", {}, "crossing"),
    "crossing_ours_noocc": ("body_crossing.yaml", {"occlusion": False}, "crossing"),
    "turn": ("turn_sideways.yaml", PAPER, None),
    "turn_ours": ("turn_sideways.yaml", {}, "turn"),
    "legs": ("legs_crossing.yaml", PAPER, None),
    "legs_ours": ("legs_crossing.yaml", {}, "legs"),
}
#: the other body failure families of scenarios/studies/: study folder -> (set file, swept variable)
FAMILIES = {
    "arm_speed": ("arm_speed.yaml", "subject.motions.1.speed"),
    "fold_open": ("fold_open.yaml", "subject.motions.1.speed"),
    "clutter": ("clutter_level.yaml", "scene.background.clutter_count"),
    "camera_motion": ("camera_motion.yaml", "rig.pan_rate_deg_s"),
    "clothing": ("clothing_colour.yaml", "case"),
}
KEYS = ("body_error2d_mean_px", "body_error3d_mean_mm", "body_lateral_mean_mm", "body_depth_mean_mm",
        "body_depth_share", "body_limbs_lost", "body_init_frame", "body_frames_lost")


def log(s):
    print(s, file=sys.stderr, flush=True)


def _rows(folder: Path) -> list[dict]:
    with open(folder / "study.csv", newline="") as f:
        return list(csv.DictReader(f))


def _num(v):
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if np.isfinite(x) else None


def speed(seq_dir: Path, params: dict | None = None) -> dict:
    from sim.dataset import Sequence
    from trackers.catalog import get_tracker

    seq = Sequence(seq_dir)
    frames = [seq.frame(i, "rgb", odometry=True) for i in range(len(seq))]  # read first: not the tracker's time
    seq.close()
    tr = get_tracker("mass-spring-body", **(params or {}))
    tr.reset(seq.rig, None)
    steps = []
    for f in frames:
        t0 = time.perf_counter()
        tr.step(f)
        steps.append(time.perf_counter() - t0)
    n = tr.tracked_frames
    tracked = np.array(steps[-n:])
    return {"frames": len(frames), "tracked": n, "step_ms": 1000 * float(tracked.mean()),
            "fps": float(1 / tracked.mean()), "split_ms": {k: 1000 * v / n for k, v in tr.timing.items()}}


def run(a) -> dict:
    from sim.harness.study import run_study

    doc = {"studies": {}}
    for name, (set_file, params, share) in STUDIES.items():
        log(f"bench_body_tracker: {name} ...")
        seqs = OUT / (share or name) / "sequences"
        out = run_study("mass-spring-body", SETS / set_file, OUT / name, init="none", params=params or None,
                        jobs=a.jobs, log=log, sequences=seqs,
                        breakdown="body_error2d_mean_px>10" if name.startswith("turn") else None)
        doc["studies"][name] = _rows(out)
        figs = REPO / "docs" / "studies"
        figs.mkdir(parents=True, exist_ok=True)
        for png in sorted(out.glob("*.png")):
            shutil.copyfile(png, figs / f"body_{name}_{png.name}")
    import json

    doc["families"], doc["family_breakdowns"] = {}, {}
    for name, (set_file, _) in FAMILIES.items():
        log(f"bench_body_tracker: {name} ...")
        out = run_study("mass-spring-body", SETS / set_file, OUT / name, init="none", jobs=a.jobs, log=log,
                        breakdown="body_error2d_mean_px>10")
        doc["families"][name] = _rows(out)
        doc["family_breakdowns"][name] = json.loads((out / "study.json").read_text()).get("breakdown")
        for png in sorted(out.glob("*.png")):
            shutil.copyfile(png, REPO / "docs" / "studies" / f"body_{name}_{png.name}")
    log("bench_body_tracker: speed on one core ...")
    doc["speed"] = speed(OUT / "persons" / "sequences" / "wave__person1")
    doc["speed_paper"] = speed(OUT / "persons" / "sequences" / "wave__person1", PAPER)
    doc["turn_breakdown"] = json.loads((OUT / "turn" / "study.json").read_text()).get("breakdown")
    doc["turn_breakdown_ours"] = json.loads((OUT / "turn_ours" / "study.json").read_text()).get("breakdown")
    return doc


def _f(v, fmt="{:.1f}"):
    x = _num(v)
    return "-" if x is None else fmt.format(x)


def render(doc, a) -> list[str]:
    st = doc["studies"]
    sp = doc["speed"]
    lines = [MARK, "", "## The ICRA'09 body tracker (bench/bench_body_tracker.py)", "",
             f"`mass-spring-body` (report section 2.1, [FHD09]) with `--init none` on every sequence, through "
             f"`grasp-testbed study` ({doc['jobs']} jobs); robot-head stereo, 640x480, the person 2.5 m away. "
             "Errors of the 16 mass-spring points from the first tracked frame on; lateral and depth in the "
             "left camera's frame; a limb is lost when its wrist or ankle is more than 30 px off for 15 frames "
             f"in a row (sim/harness/body_metrics.py). {benchmd.machine_line()}", "",
             "### The wave scene, five persons (goal: 2D < 10 px, 3D < 80 mm, no limb lost)", "",
             "The tracker at its defaults (ours: `limb_stereo` and `hand_proposal` on), seed 0; the occlusion "
             "model's ablation beside it.", "",
             "| sequence | person (height, build, top's pattern, sleeves) | init frame | 2D px | 3D mm | lateral mm | "
             "depth mm | depth share of squared error | limbs lost | 3D without occlusion model mm | 2D without px |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    noocc = {r["name"]: r for r in st.get("persons_noocc", [])}
    from models.humanoid.spec import load_spec

    people = load_spec().persons
    for r in st["persons"]:
        o = noocc.get(r["name"], {})
        k = int(_num(r.get("subject.person")) or 0)
        who = (f"{people[k - 1].height_m:.2f} m, {people[k - 1].build:.2f}, {people[k - 1].pattern}, "
               f"{people[k - 1].sleeves}") if 1 <= k <= len(people) else "-"
        lines.append(f"| {r['name']} | {who} | {_f(r.get('body_init_frame'), '{:.0f}')} | {_f(r.get('body_error2d_mean_px'))} | "
                     f"{_f(r.get('body_error3d_mean_mm'), '{:.0f}')} | {_f(r.get('body_lateral_mean_mm'), '{:.0f}')} | "
                     f"{_f(r.get('body_depth_mean_mm'), '{:.0f}')} | {_f(r.get('body_depth_share'), '{:.2f}')} | "
                     f"{_f(r.get('body_limbs_lost'), '{:.0f}')} | {_f(o.get('body_error3d_mean_mm'), '{:.0f}')} | "
                     f"{_f(o.get('body_error2d_mean_px'))} |")
    def avg(rows, k):
        v = [_num(r.get(k)) for r in rows if _num(r.get(k)) is not None]
        return float(np.mean(v)) if v else float("nan")

    P, PN = st["persons"], list(noocc.values())
    lines.append(f"| mean | | | {avg(P, 'body_error2d_mean_px'):.1f} | {avg(P, 'body_error3d_mean_mm'):.0f} | "
                 f"{avg(P, 'body_lateral_mean_mm'):.0f} | {avg(P, 'body_depth_mean_mm'):.0f} | "
                 f"{avg(P, 'body_depth_share'):.2f} | {avg(P, 'body_limbs_lost'):.1f} | "
                 f"{avg(PN, 'body_error3d_mean_mm'):.0f} | {avg(PN, 'body_error2d_mean_px'):.1f} |")
    variants = [("", "persons"), ("no hand_proposal: ", "persons_noprop"), ("paper's: ", "persons_paper"),
                ("paper's + hand_stereo: ", "persons_paperstereo")]
    variants = [(label, key) for label, key in variants
                if all(k in st for k in (key, key + "_seed1", key + "_seed2"))]
    if len(variants) > 1:
        lines += ["", "### The wave scene over the tracker's seeds 0-2: ours, without the hand proposal, the paper's", "",
                  "The same five sequences tracked with the tracker's seeds 0, 1 and 2 (seed 0 is the table above): "
                  "at the defaults; with `--param hand_proposal=0` (no arm hypotheses from the skin blobs, "
                  "`trackers/body/hands.py`); as the paper's tracker (`--param limb_stereo=false --param "
                  "hand_proposal=0`: the limbs seen in one view, `trackers/body/measurement.py`); and as the "
                  "paper's with `--param hand_stereo=true` (each hand's depth against the stereo depth of the "
                  "skin around it, `trackers/body/limbs.py`). Means over the three runs; limbs lost summed over them.", "",
                  "| person | " + " | ".join(f"{label}2D px | 3D mm (seeds 0 / 1 / 2) | depth mm | limbs lost in 3 runs"
                                             for label, _ in variants) + " |",
                  "|---|" + "---:|---|---:|---:|" * len(variants)]
        by = lambda k: {r["name"]: r for r in st[k]}  # noqa: E731
        groups = [[by(key), by(key + "_seed1"), by(key + "_seed2")] for _, key in variants]
        totals = [[] for _ in variants]
        for r in st["persons"]:
            cells = []
            for g, runs in enumerate(groups):
                rs = [x.get(r["name"], {}) for x in runs]
                vals = {k: [_num(x.get(k)) for x in rs] for k in ("body_error2d_mean_px", "body_error3d_mean_mm",
                                                                   "body_depth_mean_mm", "body_limbs_lost")}
                ok = {k: [v for v in vs if v is not None] for k, vs in vals.items()}
                m = {k: (float(np.mean(v)) if v else float("nan")) for k, v in ok.items()}
                lost = float(np.sum(ok["body_limbs_lost"])) if ok["body_limbs_lost"] else float("nan")
                totals[g].append((m["body_error2d_mean_px"], m["body_error3d_mean_mm"], m["body_depth_mean_mm"], lost))
                cells += [f"{m['body_error2d_mean_px']:.1f}",
                          f"{m['body_error3d_mean_mm']:.0f} (" + " / ".join(_f(v, '{:.0f}') for v in vals['body_error3d_mean_mm']) + ")",
                          f"{m['body_depth_mean_mm']:.0f}", f"{lost:.0f}"]
            lines.append(f"| {r['name']} | " + " | ".join(cells) + " |")
        t = [np.array(x, float) for x in totals]
        lines.append("| mean (lost: sum) | " + " | ".join(
            f"{np.nanmean(a[:, 0]):.1f} | {np.nanmean(a[:, 1]):.0f} | {np.nanmean(a[:, 2]):.0f} | {np.nansum(a[:, 3]):.0f}"
            for a in t) + " |")
    PP = st.get("persons_paper", [])
    lines += ["", "### The paper's claims (the paper's tracker: `--param limb_stereo=false --param hand_proposal=0`)", "",
              f"Depth against lateral error (the paper: \"most of the error is in the depth direction\"), on the wave "
              f"scene (seed 0): {avg(PP, 'body_depth_mean_mm') / avg(PP, 'body_lateral_mean_mm'):.1f} times the "
              f"lateral error on average over the five persons, {100 * avg(PP, 'body_depth_share'):.0f} % of the "
              f"squared error in depth (ours: {avg(P, 'body_depth_mean_mm') / avg(P, 'body_lateral_mean_mm'):.1f} "
              f"times, {100 * avg(P, 'body_depth_share'):.0f} %).", "",
              "| motion | 2D px | 3D mm | depth share | limbs lost | without occlusion model: 2D px / 3D mm / limbs lost | "
              "knee flexion true max (L/R) deg | estimated max deg | knee error deg | knee correlation (L/R) | "
              "ours: 2D px / 3D mm / limbs lost |",
              "|---|---:|---:|---:|---:|---|---|---|---:|---|---|"]
    noocc = {r["name"]: r for r in st.get("motions_noocc", [])}
    ours = {r["name"]: r for r in st.get("motions_ours", [])}
    for r in st["motions"]:
        o = noocc.get(r["name"], {})
        u = ours.get(r["name"], {})
        ke = np.mean([x for x in (_num(r.get("body_knee_flexion_error_left_deg")),
                                  _num(r.get("body_knee_flexion_error_right_deg"))) if x is not None] or [np.nan])
        lines.append(
            f"| {r['name']} | {_f(r.get('body_error2d_mean_px'))} | {_f(r.get('body_error3d_mean_mm'), '{:.0f}')} | "
            f"{_f(r.get('body_depth_share'), '{:.2f}')} | {_f(r.get('body_limbs_lost'), '{:.0f}')} | "
            f"{_f(o.get('body_error2d_mean_px'))} / {_f(o.get('body_error3d_mean_mm'), '{:.0f}')} / "
            f"{_f(o.get('body_limbs_lost'), '{:.0f}')} | "
            f"{_f(r.get('body_knee_flexion_true_max_left_deg'), '{:.0f}')} / {_f(r.get('body_knee_flexion_true_max_right_deg'), '{:.0f}')} | "
            f"{_f(r.get('body_knee_flexion_est_max_left_deg'), '{:.0f}')} / {_f(r.get('body_knee_flexion_est_max_right_deg'), '{:.0f}')} | "
            f"{ke:.1f} | {_f(r.get('body_knee_flexion_corr_left'), '{:.2f}')} / {_f(r.get('body_knee_flexion_corr_right'), '{:.2f}')} | "
            f"{_f(u.get('body_error2d_mean_px'))} / {_f(u.get('body_error3d_mean_mm'), '{:.0f}')} / "
            f"{_f(u.get('body_limbs_lost'), '{:.0f}')} |")
    groups = [g for g in ("crossing", "crossing_noocc", "crossing_ours", "crossing_ours_noocc") if st.get(g)]
    if "crossing" in groups:
        by_name = {g: {r["name"]: r for r in st[g]} for g in groups}
        heads = {"crossing": "paper's", "crossing_noocc": "paper's without occlusion model",
                 "crossing_ours": "ours", "crossing_ours_noocc": "ours without occlusion model"}
        lines += ["", "### The occlusion model on the forearms crossing over (five seeds)", "",
                  "| sequence | " + " | ".join(f"{heads[g]}: 2D px | 3D mm | limbs lost" for g in groups) + " |",
                  "|---|" + "---:|---:|---:|" * len(groups)]
        for r in st["crossing"]:
            cells = []
            for g in groups:
                o = by_name[g].get(r["name"], {})
                cells += [_f(o.get("body_error2d_mean_px")), _f(o.get("body_error3d_mean_mm"), "{:.0f}"),
                          _f(o.get("body_limbs_lost"), "{:.0f}")]
            lines.append(f"| {r['name']} | " + " | ".join(cells) + " |")
        mean = lambda rows, k: np.mean([_num(r.get(k)) for r in rows if _num(r.get(k)) is not None] or [np.nan])  # noqa: E731
        lines.append("| mean | " + " | ".join(
            f"{mean(st[g], 'body_error2d_mean_px'):.1f} | {mean(st[g], 'body_error3d_mean_mm'):.0f} | "
            f"{mean(st[g], 'body_limbs_lost'):.1f}" for g in groups) + " |")
    lines += ["", "### Turning away and legs crossing (the paper's tracker, and ours)", "",
              "| set | sequence | yaw deg | 2D px | 3D mm | depth share | limbs lost | legs: ankle 3D error L / R mm | "
              "ours: 2D px | 3D mm | limbs lost | ankle L / R mm |",
              "|---|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---|"]
    for key, label, yaw in (("turn", "turn_sideways", "subject.motions.1.yaw_deg"), ("legs", "legs_crossing", "subject.yaw_deg")):
        ours = {r["name"]: r for r in st.get(key + "_ours", [])}
        for r in st[key]:
            u = ours.get(r["name"], {})
            lines.append(f"| {label} | {r['name']} | {_f(r.get(yaw), '{:.0f}')} | {_f(r.get('body_error2d_mean_px'))} | "
                         f"{_f(r.get('body_error3d_mean_mm'), '{:.0f}')} | {_f(r.get('body_depth_share'), '{:.2f}')} | "
                         f"{_f(r.get('body_limbs_lost'), '{:.0f}')} | {_f(r.get('body_error3d_ankle_left_mm'), '{:.0f}')} / "
                         f"{_f(r.get('body_error3d_ankle_right_mm'), '{:.0f}')} | {_f(u.get('body_error2d_mean_px'))} | "
                         f"{_f(u.get('body_error3d_mean_mm'), '{:.0f}')} | {_f(u.get('body_limbs_lost'), '{:.0f}')} | "
                         f"{_f(u.get('body_error3d_ankle_left_mm'), '{:.0f}')} / {_f(u.get('body_error3d_ankle_right_mm'), '{:.0f}')} |")
    never = sorted({r["name"] for key in ("turn", "legs", "turn_ours", "legs_ours") for r in st.get(key, [])
                    if _num(r.get("body_init_frame")) is None})
    if never:
        lines += ["", f"`-`: the tracker never initialised on {', '.join(never)}: the person stands turned from the "
                  "first frame, and the relaxed model, tried at turns of up to 90 degrees, never meets the edges "
                  "(seen from the side the near arm lies over the torso, where there are no edges); the paper "
                  "assumes a person who starts facing the camera."]
    bd = doc.get("turn_breakdown") or {}
    bo = doc.get("turn_breakdown_ours") or {}
    lines += ["", f"Breakdown of `turn_sideways` (the 2D error's mean first above 10 px), the paper's tracker: `{bd}`; "
              f"ours: `{bo}`."]
    if doc.get("families"):
        lines += ["", "### The other failure families of the body scenes (ours)", "",
                  "Each through `grasp-testbed study ... --breakdown 'body_error2d_mean_px>10'`; the breakdown is the "
                  "first value of the swept variable where the mean 2D error exceeds 10 px.", "",
                  "| family | variable | value | 2D px | 3D mm | lateral mm | depth mm | limbs lost |",
                  "|---|---|---|---:|---:|---:|---:|---:|"]
        for name, (set_file, var) in FAMILIES.items():
            for r in doc["families"].get(name, []):
                lines.append(f"| `{set_file}` | {var} | {r.get(var, r.get('case'))} | {_f(r.get('body_error2d_mean_px'))} | "
                             f"{_f(r.get('body_error3d_mean_mm'), '{:.0f}')} | {_f(r.get('body_lateral_mean_mm'), '{:.0f}')} | "
                             f"{_f(r.get('body_depth_mean_mm'), '{:.0f}')} | {_f(r.get('body_limbs_lost'), '{:.0f}')} |")
        lines.append("")
        for n, b in doc["family_breakdowns"].items():
            set_file, var = FAMILIES[n]
            at = ((b or {}).get(var) or {}).get("value")
            lines.append(f"- `{set_file}`: " + (f"breaks down at {var} = {at}" if at is not None else
                                                 "no breakdown in the range swept (the 2D error stays under 10 px)"))
    lines += ["",
              "### Speed on one core", "",
              f"Person 1's wave sequence ({sp['frames']} frames, {sp['tracked']} tracked), the defaults (ours), 200 particles per limb, "
              f"100 for the head, 3 annealing layers per limb filter: **{sp['step_ms']:.1f} ms per frame "
              f"({sp['fps']:.1f} fps)** (the paper: 10 Hz on a Pentium 4, 35 ms image processing + 50 ms filtering, "
              "the motion model about half of the filtering).", "",
              "| part | ms per tracked frame |", "|---|---:|"]
    for k, v in sp["split_ms"].items():
        lines.append(f"| {k.removesuffix('_s').replace('_', ' ')} | {v:.1f} |")
    sl = doc.get("speed_paper")
    if sl:
        lines += ["", f"The paper's tracker (`--param limb_stereo=false --param hand_proposal=0`): {sl['step_ms']:.1f} ms "
                  f"per frame ({sl['fps']:.1f} fps). Ours spends {sp['split_ms'].get('stereo_s', float('nan')):.1f} ms "
                  f"of its frame on the disparity map and {sp['split_ms'].get('hands_s', float('nan')):.1f} ms on the "
                  "hand candidates. The parts are summed over every frame from the first, the initialisation's "
                  "included, and divided by the tracked frames."]
    lines.append("")
    return lines


if __name__ == "__main__":
    benchmd.saved_main(MARK, OUT / "bench.json", run, render)
