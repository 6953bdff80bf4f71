"""The figures of ``grasp-testbed crbm generate`` and ``crbm classify`` (after the GRASP D3
report's Figs. 3.15-3.19); written next to their JSON files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plotting import pyplot

SENSOR_COLOURS = ("tab:red", "tab:blue", "tab:green", "black")
AXES = ("x", "y", "z")


def _pick_per_case(acts, prefer):
    """One action index per case, preferring those where ``prefer`` is true."""
    out = {}
    for j, a in enumerate(acts):
        if a["case"] not in out or (prefer[j] and not prefer[out[a["case"]]]):
            out[a["case"]] = j
    return out


def plot_generation(doc, real, gen, acts, out_dir) -> None:
    """trajectories.png, offsets.png and offset_error.png (module docstring of sim.harness.crbm)."""
    from trackers.motion_models.trajectories import ACTION_SENSORS

    plt = pyplot()
    out_dir = Path(out_dir)
    held = np.array([a["held_out"] for a in doc["actions"]])
    offsets = doc["offsets"]
    n = real.shape[1]
    t = np.arange(n)
    order = doc["order"]
    i0 = offsets.index(min(offsets))
    picks = _pick_per_case(acts, held)
    fig, axs = plt.subplots(len(picks), 3, figsize=(12, 2.2 * len(picks) + 0.8), sharex=True, squeeze=False)
    for r, (case, j) in enumerate(sorted(picks.items())):
        for c in range(3):
            ax = axs[r, c]
            for s, name in enumerate(ACTION_SENSORS):
                ax.plot(t, 1000 * real[j, :, 3 * s + c], color=SENSOR_COLOURS[s], lw=1.2,
                        label=f"{name} real" if r == 0 and c == 0 else None)
                ax.plot(t, 1000 * gen[i0, j, :, 3 * s + c], color=SENSOR_COLOURS[s], lw=1.2, ls="--",
                        label=f"{name} generated" if r == 0 and c == 0 else None)
            if c == 0:
                who = "held out" if held[j] else "training"
                ax.set_ylabel(f"{case}\n{acts[j]['name'].split('__')[1] if '__' in acts[j]['name'] else ''} ({who})\n"
                              f"{AXES[c]} (mm)", fontsize=8)
            else:
                ax.set_ylabel(f"{AXES[c]} (mm)", fontsize=8)
            ax.tick_params(labelsize=7)
    for c in range(3):
        axs[-1, c].set_xlabel("frame")
    fig.legend(loc="upper center", bbox_to_anchor=(0.5, 0.975), ncol=4, fontsize=7, frameon=False)
    fig.suptitle(f"Real (solid) and generated (dashed) actions, started from frames {offsets[i0]}-{offsets[i0] + order - 1}, "
                 f"{doc['gibbs']} Gibbs iterations a frame", fontsize=9, y=0.995)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(out_dir / "trajectories.png", dpi=90)
    plt.close(fig)

    # Fig. 3.17: one action started at every offset (the palm and the index tip)
    j = next(iter(v for _, v in sorted(picks.items())))
    fig, axs = plt.subplots(2, 3, figsize=(12, 5.5), sharex=True)
    cmap = plt.get_cmap("viridis")
    for r, s in enumerate((ACTION_SENSORS.index("palm"), ACTION_SENSORS.index("index_tip"))):
        for c in range(3):
            ax = axs[r, c]
            ax.plot(t, 1000 * real[j, :, 3 * s + c], color="black", lw=2, label="real" if r == c == 0 else None)
            for i, k in enumerate(offsets):
                col = cmap(i / max(1, len(offsets) - 1))
                ax.plot(t[k + order:], 1000 * gen[i, j, k + order:, 3 * s + c], color=col, lw=1,
                        label=f"from frame {k}" if r == c == 0 else None)
                ax.plot([k], [1000 * real[j, k, 3 * s + c]], "o", color=col, ms=3)
            ax.set_ylabel(f"{ACTION_SENSORS[s]} {AXES[c]} (mm)", fontsize=8)
            ax.tick_params(labelsize=7)
    for c in range(3):
        axs[-1, c].set_xlabel("frame")
    fig.legend(loc="upper center", bbox_to_anchor=(0.5, 0.965), ncol=len(offsets) + 1, fontsize=7, frameon=False)
    fig.suptitle(f"{acts[j]['name']}: generated from several start frames", fontsize=9, y=0.995)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    fig.savefig(out_dir / "offsets.png", dpi=90)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    for key, style in (("held_out", "o-"), ("training", "s--")):
        ys = doc["error_mm"][key]
        if any(y is not None for y in ys):
            ax.plot(offsets, [np.nan if y is None else y for y in ys], style,
                    label=f"{key.replace('_', ' ')} participants")
    ax.plot(offsets, doc["baselines"]["still_mm"], ":", color="grey", label="baseline: the start frame held still")
    if doc["baselines"]["mean_action_mm"]:
        ax.plot(offsets, doc["baselines"]["mean_action_mm"], "-.", color="tab:brown",
                label="baseline: the training mean action")
    ax.set_xlabel("start offset (frames of 100)")
    ax.set_ylabel("generation error (mm)")
    ax.set_title("Mean distance over the 4 sensors and the generated frames", fontsize=9)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "offset_error.png", dpi=90)
    plt.close(fig)


def plot_classification(doc, te, hid_te, out_dir) -> None:
    """activations.png and classes.png (module docstring of sim.harness.crbm)."""
    plt = pyplot()
    out_dir = Path(out_dir)
    target = "grasp_type" if "grasp_type" in doc["targets"] else next(iter(doc["targets"]))
    d = doc["targets"][target]
    classes, truth = d["classes"], d["truth"]
    res = d["results"]["crbm"]
    picks = []
    for c in classes:
        js = [j for j, t in enumerate(truth) if t == c]
        if js:
            picks.append(js[0])
    act = np.concatenate([hid_te[j] for j in picks])  # (frames, hidden)
    out = np.concatenate([res["frame_output"][j] for j in picks]) if "frame_output" in res else None
    want = np.concatenate([[classes.index(truth[j]) + 1] * len(hid_te[j]) for j in picks])
    fig, axs = plt.subplots(2, 1, figsize=(10, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    lo, hi = np.percentile(act, [1, 99])  # stretched: how far the units stray from 0.5 is the model's
    axs[0].imshow(act.T, aspect="auto", cmap="gray", vmin=lo, vmax=max(hi, lo + 1e-6), interpolation="nearest")
    axs[0].set_ylabel("hidden unit")
    edges = np.cumsum([len(hid_te[j]) for j in picks])[:-1]
    for e in edges:
        axs[0].axvline(e - 0.5, color="red", lw=1)
        axs[1].axvline(e - 0.5, color="red", lw=1)
    axs[0].set_title("Hidden-unit activation probabilities over one held-out action of each class: "
                     + ", ".join(te[j]["name"] for j in picks) + f"\n(grey scale from {lo:.3f} black to {hi:.3f} "
                     "white: the 1st and 99th percentiles)", fontsize=8)
    if out is not None:
        axs[1].plot(out, label="network output")
    axs[1].plot(want, "k--", lw=1, label="true class")
    axs[1].set_yticks(range(1, len(classes) + 1))
    axs[1].set_yticklabels([f"{k + 1} {c}" for k, c in enumerate(classes)], fontsize=8)
    axs[1].set_xlabel("frame (actions one after another)")
    axs[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "activations.png", dpi=90)
    plt.close(fig)

    fig, axs = plt.subplots(1, 1 + len(doc["targets"]), figsize=(5 + 4 * len(doc["targets"]), 4.2))
    ax = axs[0]
    if "frame_output" in res:
        rng = np.random.default_rng(0)  # horizontal jitter of the dots only
        for k, c in enumerate(classes):
            js = [j for j, t in enumerate(truth) if t == c]
            y = [np.mean(res["frame_output"][j]) for j in js]
            ax.plot(k + 1 + rng.uniform(-0.15, 0.15, len(y)), y, "o", ms=4, alpha=0.7)
        ax.set_xticks(range(1, len(classes) + 1))
        ax.set_xticklabels(classes, fontsize=8)
        ax.set_yticks(range(1, len(classes) + 1))
        for k in range(1, len(classes)):
            ax.axhline(k + 0.5, color="grey", lw=0.8, ls=":")
        ax.set_xlabel("true class")
        ax.set_ylabel("network output, mean over the action")
        ax.set_title(f"{target}: every held-out action", fontsize=9)
    for ax, (tg, dd) in zip(axs[1:], doc["targets"].items()):
        m = np.array(dd["results"]["crbm"]["confusion"])
        ax.imshow(m, cmap="Blues")
        for (r, c), v in np.ndenumerate(m):
            ax.text(c, r, str(v), ha="center", va="center", fontsize=8, color="black" if v < m.max() / 2 else "white")
        ax.set_xticks(range(len(dd["classes"])))
        ax.set_xticklabels(dd["classes"], fontsize=7, rotation=30)
        ax.set_yticks(range(len(dd["classes"])))
        ax.set_yticklabels(dd["classes"], fontsize=7)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        acc = {k: v["accuracy"] for k, v in dd["results"].items()}
        ax.set_title(f"{tg}, cRBM features: {100 * acc['crbm']:.0f} %\n(raw frames {100 * acc['raw_frames']:.0f} %, "
                     f"raw trajectory {100 * acc['raw_trajectory']:.0f} %)", fontsize=8)
    fig.suptitle(f"Held-out participants {doc['test_participants']} (model trained on {doc['train_participants']})",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(out_dir / "classes.png", dpi=90)
    plt.close(fig)


SETUP_LABELS = {"crbm": "cRBM features, 3 units, linear output (the report's)",
                "crbm_softmax": "cRBM features, 3 units, softmax output",
                "raw_frames": "raw frames, 3 units, linear output",
                "raw_trajectory": "raw trajectory, logistic regression"}


def plot_early(doc, out_dir) -> None:
    """early.png: held-out accuracy against the share of the action seen."""
    plt = pyplot()
    fr = [100 * f for f in doc["early_fractions"]]
    fig, axs = plt.subplots(1, len(doc["targets"]), figsize=(5.5 * len(doc["targets"]), 4), squeeze=False)
    for ax, (tg, d) in zip(axs[0], doc["targets"].items()):
        for key, r in d["results"].items():
            ax.plot(fr, [100 * a for a in r["early_accuracy"]], "o-", ms=3, label=SETUP_LABELS.get(key, key))
        ax.axhline(100 / len(d["classes"]), color="grey", ls=":", lw=1, label="chance (uniform)")
        ax.set_ylim(0, 102)
        ax.set_xlabel("share of the action seen (%)")
        ax.set_ylabel("held-out accuracy (%)")
        ax.set_title(f"{tg} ({len(d['classes'])} classes), participants {doc['test_participants']} held out", fontsize=9)
        ax.grid(alpha=0.3)
    axs[0][0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(Path(out_dir) / "early.png", dpi=90)
    plt.close(fig)
