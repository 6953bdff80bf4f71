"""Where does a tracker break? ``grasp-testbed study TRACKER SET.yaml -o DIR``: one command
from a failure family (a set file) to a curve.

1. The set's sequences are generated into ``DIR/sequences/`` (:func:`sim.studyset.generate_set`:
   resumable, a finished sequence is kept; ``only`` selects a subset by grid value).
2. The tracker runs on every sequence (``DIR/results/NAME.json``) and each result is scored
   (``DIR/scores/NAME/scores.json``). A sequence already scored by the same tracker with the
   same settings (its parameters' defaults included) is not run again, so an interrupted study
   resumes; a tracker whose defaults changed runs again; scores of an older scoring version
   (:data:`sim.harness.scoring.SCORING_VERSION`) are made again from the kept results, without
   tracking again.
3. Aggregation: ``DIR/study.csv`` has one row per sequence (its grid values and every summary
   metric but the timings, which go to ``DIR/timing.csv``); ``DIR/aggregate.csv`` has, for every swept variable and every value of it, each
   metric's mean over the other axes (seeds, trials, other variables) with a 95 % interval
   (mean +- t(0.975, n-1) s / sqrt(n); none for n = 1); a set of several cases has the variable
   ``case`` too, its values the case names in the set's order; ``DIR/NAME_VARIABLE.png`` plots the main
   metrics against each variable; ``DIR/study.json`` records the settings and the *breakdown
   point* of each variable: the first value, in the axis's order, at which a stated metric's
   mean crosses a stated threshold (``breakdown="keypoint_error_mean_mm>20"``).

Blob trackers learn skin colour from a training sequence (``train``), the same one for every
sequence of the study.
"""

from __future__ import annotations

import csv
import hashlib
import json
import re
from pathlib import Path

import numpy as np

from ..studyset import expand, generate_set, select
from .report import write_study_report
from .scoring import SCORING_VERSION

#: Metrics plotted per results kind (all are in study.csv and aggregate.csv).
PLOTTED = {"hand": ("keypoint_error_mean_mm", "share_under_20mm", "lost_frames"),
           "blobs": ("mota", "idf1", "id_switches"), "keypoints": ("mpjpe_mm", "pck3d_20mm", "pck2d_10px"),
           # keypoint results of the 16 mass-spring points (sim/harness/body_metrics.py)
           "body": ("body_error2d_mean_px", "body_lateral_mean_mm", "body_depth_mean_mm", "body_limbs_lost")}
#: Metrics that measure the machine rather than the tracker's output: kept out of study.csv and
#: aggregate.csv (which are then the same bytes on any executor and any machine) and written to
#: ``timing.csv`` instead, one row per sequence.
TIMING = ("step_time_mean_s",)
_BREAKDOWN = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(<|>)\s*(-?[0-9.]+(?:[eE][-+]?[0-9]+)?)\s*$")


def parse_breakdown(text: str | None):
    """``"METRIC>T"`` or ``"METRIC<T"`` -> (metric, op, threshold); None for None."""
    if text is None:
        return None
    m = _BREAKDOWN.match(text)
    if not m:
        raise ValueError(f"--breakdown: expected METRIC>THRESHOLD or METRIC<THRESHOLD, got {text!r}")
    return m[1], m[2], float(m[3])


def interval95(values) -> tuple[float, float | None]:
    """(mean, half-width of the 95 % interval of the mean: Student's t, None for one value)."""
    from scipy.stats import t

    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if not len(v):
        return float("nan"), None
    if len(v) == 1:
        return float(v[0]), None
    return float(v.mean()), float(t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v)))


def _settings_key(tracker, params, init, train, odometry: bool = True, resolved=None, neutral=None) -> str:
    """The key a scored sequence is reused under: the tracker, its parameters, the
    initialisation, the training sequence. ``resolved``: the tracker's parameters with its
    defaults filled in (its ``params`` attribute, where it has one), so that a tracker whose
    defaults changed runs again; a change of its code that keeps every parameter does not
    (delete ``DIR/scores`` then). A parameter in ``neutral`` (a tracker's ``KEY_NEUTRAL``:
    parameters added after studies were run, at the value that behaves as before they existed)
    is left out of the key while it has that value, so those studies stay valid."""
    given = params or {}
    if isinstance(resolved, dict):
        neutral = neutral or {}
        resolved = {k: v for k, v in resolved.items() if not (k in neutral and neutral[k] == v)}
        given = {"given": given, "resolved": resolved}
    settings = {"tracker": tracker, "params": given, "init": init,
                "train": str(Path(train).resolve()) if train else None}
    if not odometry:  # only when off, so that the keys of studies run before the option stay valid
        settings["odometry"] = False
    doc = json.dumps(settings, sort_keys=True, default=str)
    return hashlib.sha256(doc.encode()).hexdigest()[:16]


def _track_and_score(task: dict) -> dict:
    """One sequence of a study: track, score, stamp the settings key; returns the summary, or a
    :class:`sim.executor.TaskFailed` when the tracker raised (a tracker that crashes on one
    sequence fails that sequence, not the study). Runs in a worker (any executor) or in this
    process."""
    from threadpoolctl import threadpool_limits

    from ..executor import TaskFailed
    from .scoring import score
    from .tracking import track

    with threadpool_limits(limits=task["threads"]):
        try:
            if not task.get("rescore"):  # rescore: the kept results of the same settings, only the scores are old
                track(task["tracker"], task["sequence"], task["results"], init=task["init"], params=task["params"],
                      train=task["train"], odometry=task.get("odometry", True))
        except Exception as e:  # noqa: BLE001 - any error of the tracker's code is that sequence's failure
            return TaskFailed(f"the tracker raised {_one_line(e)}")
        try:
            summary = score(task["results"], task["scores"])
        except Exception as e:  # noqa: BLE001 - results the scorer refuses fail that sequence too
            return TaskFailed(f"its results could not be scored: {_one_line(e)}")
    done = Path(task["scores"]) / "scores.json"
    doc = json.loads(done.read_text())
    doc["study_settings"] = task["key"]
    tmp = done.with_name("scores.json.tmp")
    tmp.write_text(json.dumps(doc, indent=1))
    tmp.replace(done)
    return summary


def _one_line(e: Exception) -> str:
    text = str(e).splitlines()[0] if str(e).strip() else ""
    return e.__class__.__name__ + (f": {text}" if text else "")


def run_study(tracker: str, set_file, out_dir, *, trials: int | None = None, only=None, jobs: int = 1,
              params: dict | None = None, init: str = "first-frame-truth", train=None, breakdown: str | None = None,
              log=print, executor: str = "local", scheduler: str | None = None, threads: int = 1,
              sequences=None, odometry: bool = True) -> Path:
    """Generate, track, score and aggregate (module docstring); returns ``out_dir``.
    ``sequences``: the set's sequence folder (default ``out_dir/sequences``), so that the
    studies of several trackers over one set generate it once and share it.

    Generation and the tracking of each sequence are tasks of ``executor``
    (:mod:`sim.executor`); with the local executor and ``jobs=1`` the tracking runs in this
    process. ``threads`` is each tracking task's BLAS/OpenMP thread limit. A sequence whose
    task failed (its worker kept dying, the tracker raised, or its results could not be scored)
    is listed under ``failed`` in study.json with the reason and left out of the aggregates; the
    others are studied all the same."""
    from trackers.catalog import get_tracker

    from ..executor import TaskFailed, check_executor, run_tasks
    from ..studyset import failed_tasks

    check_executor(executor, scheduler)
    instance = get_tracker(tracker, **(params or {}))  # an unknown tracker or parameter fails first
    kind = instance.kind
    rule = parse_breakdown(breakdown)
    out = Path(out_dir)
    header, all_jobs = expand(set_file, trials)
    chosen = select(all_jobs, only, str(set_file))
    seq_dir = Path(sequences) if sequences is not None else out / "sequences"
    generate_set(set_file, seq_dir, jobs, trials=trials, only=only, log=log, executor=executor, scheduler=scheduler)
    failed = {f["name"]: f["error"] for f in failed_tasks(seq_dir)}
    key = _settings_key(tracker, params, init, train, odometry, resolved=getattr(instance, "params", None),
                        neutral=getattr(instance, "KEY_NEUTRAL", None))
    summaries, tasks = {}, []
    for job in chosen:
        name = job["name"]
        if name in failed:
            continue
        res_path, score_dir = out / "results" / f"{name}.json", out / "scores" / name
        done = score_dir / "scores.json"
        rescore = False
        if done.is_file():
            prev = json.loads(done.read_text())
            if prev.get("study_settings") == key:
                if prev.get("scoring_version") == SCORING_VERSION or not res_path.is_file():
                    summaries[name] = prev["summary"]
                    log(f"{name} already scored")
                    continue
                rescore = True  # the same run, scored by an older version of the metrics
        tasks.append({"rescore": rescore, "tracker": tracker, "sequence": str(seq_dir / name), "results": str(res_path),
                      "scores": str(score_dir), "init": init, "params": params or {},
                      "train": str(train) if train else None, "key": key, "threads": threads, "name": name,
                      "odometry": odometry})
    if executor == "local" and jobs == 1:
        outcomes = ((i, _track_and_score(t)) for i, t in enumerate(tasks))
    else:
        outcomes = run_tasks(_track_and_score, tasks, executor=executor, jobs=jobs, scheduler=scheduler)
    for n, (i, summary) in enumerate(outcomes, 1):
        name = tasks[i]["name"]
        if isinstance(summary, TaskFailed):
            failed[name] = summary.message
            log(f"[{n}/{len(tasks)}] {name} FAILED: {summary.message}")
        else:
            summaries[name] = summary
            log(f"[{n}/{len(tasks)}] {name} {'scored again' if tasks[i]['rescore'] else 'tracked and scored'}")
    rows = []
    for job in chosen:  # in the set's order, whichever worker finished first
        if job["name"] in summaries:
            rows.append({"name": job["name"], "case": job["case"], **job["values"],
                         **{k: v for k, v in summaries[job["name"]].items()
                            if isinstance(v, (int, float)) and not isinstance(v, bool)}})
    if not rows:  # record why, then refuse: there is nothing to aggregate
        (out / "study.json").write_text(json.dumps({
            "tracker": tracker, "params": params or {}, "init": init, "train": str(train) if train else None,
            "set": header, "only": list(only or []), "sequences": [], "variables": [], "breakdown": {},
            "failed": [{"name": k, "error": v} for k, v in sorted(failed.items())]}, indent=1))
        first = next(iter(sorted(failed.items())), ("", "nothing was selected"))
        raise ValueError(f"{set_file}: no sequence of the study could be tracked ({len(failed)} failed; "
                         f"{first[0]}: {first[1]})")
    def value(job, axis):
        return job["case"] if axis == "case" else job["values"][axis]

    axes = [k for k in (all_jobs[0]["values"] if all_jobs else {}) if len({json.dumps(j["values"][k]) for j in chosen}) > 1]
    if len({j["case"] for j in chosen}) > 1:  # the cases of a set are a variable too, in the set's order
        axes.insert(0, "case")
    metrics = sorted({k for r in rows for k in r} - {"name", "case"} - {k for j in all_jobs for k in j["values"]}
                     - set(TIMING))
    _write_csv(out / "timing.csv", rows, ["name", *[t for t in TIMING if any(t in r for r in rows)]])
    _write_csv(out / "study.csv", rows, ["name", "case", *[k for k in (all_jobs[0]["values"] if all_jobs else {})], *metrics])
    if kind == "keypoints" and any("body_error3d_mean_mm" in r for r in rows):
        kind = "body"
    agg, breakdowns = [], {}
    for axis in axes:
        order = []
        for j in all_jobs:  # the axis's own order
            if value(j, axis) not in order:
                order.append(value(j, axis))
        order = [v for v in order if any(r[axis] == v for r in rows)]
        for v in order:
            group = [r for r in rows if r[axis] == v]
            for m in metrics:
                mean, half = interval95([r.get(m) for r in group])
                agg.append({"variable": axis, "value": json.dumps(v), "metric": m, "n": len(group), "mean": mean,
                            "ci95": half})
        if rule is not None:
            metric, op, thr = rule
            if metric not in metrics:
                raise ValueError(f"--breakdown: {metric} is not a metric of these scores (metrics: {', '.join(metrics)})")
            crossed = None
            for v in order:
                mean, _ = interval95([r.get(metric) for r in rows if r[axis] == v])
                if (mean > thr) if op == ">" else (mean < thr):
                    crossed = v
                    break
            breakdowns[axis] = {"metric": metric, "op": op, "threshold": thr, "value": crossed}
        _plot(out / f"{header['name']}_{axis.split('.')[-1]}.png", axis, order, rows, PLOTTED.get(kind, ()),
              tracker, breakdowns.get(axis))
    _write_csv(out / "aggregate.csv", agg, ["variable", "value", "metric", "n", "mean", "ci95"])
    (out / "study.json").write_text(json.dumps({
        "tracker": tracker, "params": params or {}, "init": init, "train": str(train) if train else None,
        "odometry": odometry, "set": header, "only": list(only or []), "sequences": [r["name"] for r in rows], "variables": axes,
        "breakdown": breakdowns, "failed": [{"name": k, "error": v} for k, v in sorted(failed.items())]}, indent=1))
    write_study_report(out, headline=PLOTTED.get(kind, ()))
    return out


def _write_csv(path: Path, rows: list[dict], columns: list[str]):
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, columns, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (json.dumps(v) if isinstance(v, (list, dict)) else v) for k, v in r.items()})
    tmp.replace(path)


def _bar_ends(metric: str, mean, half, rows) -> np.ndarray:
    """(2, n) lower and upper lengths of the 95 % bars of ``mean +- half``, cut at the values the
    metric can take: 0 for a metric no sequence has below 0 (errors, counts), 1 above for a
    ``share_`` metric. With two trials Student's t is 12.7 and an uncut bar reaches below zero
    error or above a share of one."""
    vals = [r.get(metric) for r in rows if isinstance(r.get(metric), (int, float))]
    lo = mean - half
    hi = mean + half
    if vals and min(vals) >= 0:
        lo = np.maximum(lo, 0.0)
    if metric.startswith("share_"):
        hi = np.minimum(hi, 1.0)
    return np.vstack([mean - lo, hi - mean])


def _y_limits(metric: str, rows, auto: tuple) -> tuple:
    """The y range of a metric's panel: matplotlib's ``auto`` one, but from 0 for a metric no
    sequence has below 0 when ``auto`` reaches below it (a count that is 0 everywhere, the
    lost frames of a study that lost none, was drawn from -0.05 to 0.05), and to at least 1
    then."""
    vals = [r.get(metric) for r in rows if isinstance(r.get(metric), (int, float))]
    lo, hi = auto
    if vals and min(vals) >= 0 and lo < 0:
        return 0.0, max(hi, 1.0)
    return lo, hi


def _plot(path: Path, axis: str, order: list, rows: list[dict], metrics, tracker: str, breakdown):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = [m for m in metrics if any(m in r for r in rows)]
    if not metrics:
        return
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in order)
    x = np.asarray(order, float) if numeric else np.arange(len(order))
    fig, axs = plt.subplots(len(metrics), 1, figsize=(7, 2.2 * len(metrics)), sharex=True, squeeze=False)
    for ax, m in zip(axs[:, 0], metrics):
        stats = [interval95([r.get(m) for r in rows if r[axis] == v]) for v in order]
        mean = np.array([s[0] for s in stats])
        half = np.array([s[1] if s[1] is not None else 0.0 for s in stats])
        ax.errorbar(x, mean, yerr=_bar_ends(m, mean, half, rows), marker="o", capsize=3, clip_on=False)
        for v, xv in zip(order, x):  # every sequence, faintly
            ys = [r.get(m) for r in rows if r[axis] == v and r.get(m) is not None]
            ax.plot([xv] * len(ys), ys, ".", color="0.6", ms=4, clip_on=False)
        ax.set_ylim(*_y_limits(m, rows, ax.get_ylim()))
        if breakdown and breakdown["metric"] == m:
            ax.axhline(breakdown["threshold"], color="r", lw=0.8, ls="--")
        ax.set_ylabel(m, fontsize=8)
    axs[-1, 0].set_xlabel(axis)
    if not numeric:  # long category names (the grasp cases) turned so that they do not overlap
        axs[-1, 0].set_xticks(x, [str(v) for v in order], rotation=20, ha="right", fontsize=8)
    title = f"{tracker} against {axis}"
    if breakdown:
        crossed = "not in the range swept" if breakdown["value"] is None else f"from {breakdown['value']}"
        title += f": {breakdown['metric']} {breakdown['op']} {breakdown['threshold']:g} {crossed}"
    axs[0, 0].set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
