"""Figures of ``grasp-testbed shapes evaluate`` (after the GRASP D3 report's Figs. 2.3 and
2.7): retrievals, open prototypes on matched contours, and the degradation sweeps."""

from __future__ import annotations

import numpy as np

from .plotting import pyplot


def _draw(ax, contour, colour="black", fill="0.85"):
    c = np.vstack([contour, contour[:1]])
    ax.fill(c[:, 0], c[:, 1], color=fill)
    ax.plot(c[:, 0], c[:, 1], color=colour, lw=0.8)
    ax.set_aspect("equal")
    ax.invert_yaxis()
    ax.axis("off")


def plot_retrieval(kind, d, D, path, queries: int = 5, shown: int = 8) -> None:
    """One row per query (one class each): the query, then its nearest shapes in order, green
    when of the query's class, red otherwise."""
    plt = pyplot()
    labels = list(d["class"])
    classes = sorted(set(labels))
    pick = [labels.index(c) for c in classes[:: max(1, len(classes) // queries)]][:queries]
    fig, axs = plt.subplots(len(pick), shown + 1, figsize=(1.4 * (shown + 1), 1.5 * len(pick)), squeeze=False)
    for r, q in enumerate(pick):
        _draw(axs[r, 0], d["contours"][q], fill="0.6")
        axs[r, 0].set_title(f"query: {labels[q]}", fontsize=6)
        order = [j for j in np.argsort(D[q], kind="stable") if j != q][:shown]
        for k, j in enumerate(order):
            ok = labels[j] == labels[q]
            _draw(axs[r, k + 1], d["contours"][j], colour="green" if ok else "red", fill="#d8f0d8" if ok else "#f6d6d6")
            axs[r, k + 1].set_title(f"{labels[j]}\n{D[q, j]:.3f}", fontsize=5)
    fig.suptitle(f"{kind}: queries (grey) and their nearest shapes by the elastic matcher (green: same posture)",
                 fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_open(kind, d, res, path) -> None:
    """Open prototypes (red) drawn on the query contours they were matched to, with the
    transferred joints (blue) and the true ones (white rings)."""
    from trackers.shapes.retrieval import open_sampling

    plt = pyplot()
    ex = res["examples"][:6]
    if not ex:
        return
    fig, axs = plt.subplots(1, len(ex), figsize=(2.6 * len(ex), 3.2), squeeze=False)
    names = list(d["joint_names"])
    for ax, e in zip(axs[0], ex):
        q = e["query"]
        tgt = open_sampling(d["contours"][q])
        _draw(ax, d["contours"][q])
        pairs = np.asarray(e["pairs"], int)
        seg = tgt.points[pairs[:, 1]]
        ax.plot(seg[:, 0], seg[:, 1], color="red", lw=2.2)
        for jn, xy in e["moved"].items():
            ax.plot(*xy, "o", color="tab:blue", ms=4)
            t = d["joints_px"][q][names.index(jn)]
            ax.plot(*t, "o", mfc="none", mec="black", ms=6, mew=0.8)
        ax.set_title(f"{e['class']}\n{e['prototype']}", fontsize=7)
    fig.suptitle(f"{kind}: open prototypes matched on held-out contours (red), joints carried over (blue) "
                 "and true (rings)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_sweeps(kind, sweeps, path) -> None:
    plt = pyplot()
    fig, axs = plt.subplots(1, len(sweeps), figsize=(4.2 * len(sweeps), 3.4), squeeze=False)
    for ax, (var, s) in zip(axs[0], sweeps.items()):
        for m, ys in s["bullseye"].items():
            ax.plot(s["levels"], [100 * y for y in ys], "o-", label=m)
        ax.set_xlabel({"noise_px": "contour noise, sd (px)", "occlusion": "share of the outline removed",
                       "scale": "scale factor"}.get(var, var))
        ax.set_ylabel("bull's-eye (%)")
        if var == "scale":
            ax.set_xscale("log", base=2)
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
        ax.set_title(f"{kind}: {var}", fontsize=9)
    axs[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
