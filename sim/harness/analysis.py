"""Trajectory analysis of a grasp set (report section 3.3, Figure 3.23).

For every sequence of a set folder that ran a grasp program, the tracker-sensor stream (the
ground-truth 240 Hz poses) is cut from the go signal to the start of closing, and
time-normalised to 101 samples (0 = go, 1 = closing starts), positions relative to the
object's initial position so that trials pool. Per case (object x grasp type):

- the grand average of each sensor's path over all successful trials;
- variability, per sensor and normalised time: *within* participants, the root mean square
  over participants of the standard deviation across that participant's trials; *between*
  participants, the standard deviation of the participants' mean paths; reported as the
  mean over normalised time (``variability.csv``) and per sample (``grand_average.csv``);
- via-points: interior local minima of the grand-average palm sensor's speed (a reach
  through intermediate goals slows at them), deeper than 20 % below the neighbouring maxima;
  their normalised time and position (``via_points.csv``).

Plots (``<case>.png``): side and top views of the palm sensor's path, every trial thin, the
grand average thick, via-points marked.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

N_SAMPLES = 101


def load_trials(set_dir) -> list[dict]:
    out = []
    for seq in sorted(Path(set_dir).iterdir()):
        meta_p = seq / "meta.json"
        if not (seq.is_dir() and (seq / "manifest.json").is_file() and meta_p.is_file()):
            continue
        meta = json.loads(meta_p.read_text())
        g = meta.get("scene_extras", {}).get("grasp")
        if not g:
            continue
        with np.load(seq / "groundtruth.npz", allow_pickle=False) as gt:
            t, pos = gt["sensor_time_s"], gt["sensor_pos_m"]
            names = list(gt["sensor_names"])
            obj0 = gt["object_pos_m"][0, list(gt["object_names"]).index(g["object"])]
        sel = (t >= g["go_time_s"]) & (t <= g["close_start_s"])
        u = (t[sel] - g["go_time_s"]) / (g["close_start_s"] - g["go_time_s"])
        grid = np.linspace(0, 1, N_SAMPLES)
        path = np.stack([[np.interp(grid, u, pos[sel, s, k] - obj0[k]) for k in range(3)] for s in range(len(names))], 0)
        out.append({"name": seq.name, "case": f"{g['object']}_{g['grasp']}", "participant": g["participant"],
                    "trial": g["trial"], "success": g["success"], "path": path.transpose(0, 2, 1),  # (8, 101, 3)
                    "sensors": names,
                    "via_u": [(g.get(k, np.nan) - g["go_time_s"]) / (g["close_start_s"] - g["go_time_s"])
                              for k in ("via_time_s", "pregrasp_time_s")]})
    return out


def via_points(path: np.ndarray, depth: float = 0.2) -> list[int]:
    """Indices of interior local speed minima of a (N, 3) path, at least ``depth`` below the
    lower of the two neighbouring maxima."""
    v = np.linalg.norm(np.gradient(path, axis=0), axis=1)
    idx = []
    for i in range(1, len(v) - 1):
        if v[i] <= v[i - 1] and v[i] < v[i + 1]:
            left, right = v[: i + 1].max(), v[i:].max()
            if v[i] < (1 - depth) * min(left, right):
                idx.append(i)
    return idx


def analyze(set_dir, out_dir=None, log=print) -> Path:
    trials = load_trials(set_dir)
    if not trials:
        raise ValueError(f"{set_dir}: no complete grasp sequences found")
    out = Path(out_dir) if out_dir else Path(set_dir) / "analysis"
    out.mkdir(parents=True, exist_ok=True)
    sensors = trials[0]["sensors"]
    palm = sensors.index("palm")
    grid = np.linspace(0, 1, N_SAMPLES)
    rows_avg, rows_var, rows_via = [], [], []
    for case in sorted({t["case"] for t in trials}):
        ok = [t for t in trials if t["case"] == case and t["success"]]
        total = sum(t["case"] == case for t in trials)
        log(f"{case}: {len(ok)} of {total} trials succeeded and enter the averages")
        if not ok:
            continue
        paths = np.stack([t["path"] for t in ok])  # (T, 8, 101, 3)
        mean = paths.mean(0)
        parts = sorted({t["participant"] for t in ok})
        by_p = {p: paths[[t["participant"] == p for t in ok]] for p in parts}
        within_sd = np.sqrt(np.mean([np.linalg.norm(v.std(0), axis=-1) ** 2 for v in by_p.values() if len(v) > 1], 0)) \
            if any(len(v) > 1 for v in by_p.values()) else np.full(mean.shape[:2], np.nan)
        p_means = np.stack([v.mean(0) for v in by_p.values()])
        between_sd = np.linalg.norm(p_means.std(0), axis=-1) if len(parts) > 1 else np.full(mean.shape[:2], np.nan)
        for s, name in enumerate(sensors):
            rows_var.append([case, name, len(ok), len(parts), float(np.nanmean(within_sd[s])), float(np.nanmean(between_sd[s]))])
            for i, u in enumerate(grid):
                rows_avg.append([case, name, f"{u:.2f}", *mean[s, i], within_sd[s, i], between_sd[s, i]])
        vias = via_points(mean[palm])
        planned = np.nanmean([t["via_u"] for t in ok], axis=0)  # the programs' own via-points, for comparison
        for i in vias:
            rows_via.append([case, "palm", f"{grid[i]:.2f}", *mean[palm, i], float(planned[0]), float(planned[1])])
        _plot(out / f"{case}.png", case, paths[:, palm], mean[palm], vias)
    _csv(out / "grand_average.csv", ["case", "sensor", "t_norm", "x_m", "y_m", "z_m", "sd_within_m", "sd_between_m"], rows_avg)
    _csv(out / "variability.csv", ["case", "sensor", "trials", "participants", "mean_sd_within_m", "mean_sd_between_m"], rows_var)
    _csv(out / "via_points.csv", ["case", "sensor", "t_norm", "x_m", "y_m", "z_m", "program_via_t_norm",
                                  "program_pregrasp_t_norm"], rows_via)
    return out


def _csv(path, header, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            w.writerow([f"{x:.6g}" if isinstance(x, float) else x for x in r])


def _plot(path, case, trials, mean, vias):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, (i, j, xl, yl) in zip(axes, ((1, 2, "y (m)", "z (m)"), (0, 1, "x (m)", "y (m)"))):
        for tr in trials:
            ax.plot(tr[:, i], tr[:, j], color="0.7", lw=0.8)
        ax.plot(mean[:, i], mean[:, j], color="C3", lw=2.5, label="grand average")
        ax.plot(mean[0, i], mean[0, j], "o", color="C2", label="go")
        ax.plot(mean[-1, i], mean[-1, j], "s", color="C0", label="closing starts")
        for v in vias:
            ax.plot(mean[v, i], mean[v, j], "D", color="k", ms=7, label="via-point")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].set_title("side view (palm sensor, relative to the object)")
    axes[1].set_title("top view")
    h, lab = axes[0].get_legend_handles_labels()
    uniq = dict(zip(lab, h))
    axes[1].legend(uniq.values(), uniq.keys(), fontsize=8, loc="best")
    fig.suptitle(f"{case}: {len(trials)} successful trials")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
