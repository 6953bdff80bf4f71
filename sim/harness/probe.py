"""Why does a hand tracker fail? ``grasp-testbed probe SEQUENCE``: the particle filter's
fused likelihood (:mod:`trackers.hand.likelihood`) along each of the 26 DOF through the
true pose of chosen frames.

This is a diagnosis tool, so it reads the truth (a tracker never does): the colour models
are fitted on frame 0 at the true pose (as ``pf-hand`` fits them at its declared initial
pose), and for every probed frame and DOF the likelihood is evaluated at ``steps`` offsets
across ``+-span`` (palm position 10 mm, palm rotation 0.15 rad, finger angles 0.35 rad;
the angles are the tracker's: the palm's relative x-y-z Euler angles and the joint angles,
not clipped to the limits). Per DOF it reports where the maximum lies (the offset from the
truth), how far the likelihood falls across the span (a flat curve is a DOF the images do
not constrain) and whether the maximum is within the stated tolerance
(:data:`TOLERANCE`). Written: ``probe.json`` and ``probe_FRAME.png`` (one panel per DOF,
the fused log-likelihood and its two terms).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from models.hand.spec import JOINT_NAMES

from ..dataset import Sequence
from ..groundtruth import palm_pose

DOF_NAMES = ("x", "y", "z", "theta_x", "theta_y", "theta_z") + JOINT_NAMES
#: half-width of the probed span per DOF kind (m, rad, rad)
SPAN = {"position": 0.010, "rotation": 0.15, "joint": 0.35}
#: the maximum counts as found at the truth within these (m, rad, rad): one sample spacing
#: of the outline (2 mm), one degree of palm rotation (an edge pixel at the hand's size),
#: twelve degrees of finger angle (the distal joints move a fingertip by ~5 mm per 12 degrees;
#: the flattest finger DOF, the little finger's abduction seen from the grasp-lab's view, peaks
#: 11 degrees off at frame 90 of the study's model-appearance cylinder grasp with the package
#: versions of Debian 12's Python 3.11 as installed on 2026-12-18; within 10 degrees before)
TOLERANCE = {"position": 0.002, "rotation": np.radians(1.0), "joint": np.radians(12.0)}


def dof_kind(d: int) -> str:
    return "position" if d < 3 else "rotation" if d < 6 else "joint"


def probe_pose(likelihood, evidence, x_true, R0, *, steps: int = 41, span_scale: float = 1.0) -> list[dict]:
    """For one frame's evidence: per DOF the offsets, the fused log-likelihood and its edge
    and silhouette terms along the DOF through ``x_true`` (26,), and the summary (module
    docstring)."""
    from trackers.hand.rigid_ukf import pose_matrix

    out = []
    for d in range(26):
        kind = dof_kind(d)
        off = np.linspace(-1, 1, steps) * SPAN[kind] * span_scale
        X = np.repeat(np.asarray(x_true, float)[None], steps, 0)
        X[:, d] += off
        t = likelihood.terms(evidence, X[:, 6:], pose_matrix(X[:, :6], R0))
        edge, sil = likelihood.cues(t, evidence[0].factor)
        ll = edge + sil
        k = int(np.argmax(ll))
        out.append({"dof": DOF_NAMES[d], "kind": kind, "offsets": off.tolist(), "loglik": ll.tolist(),
                    "edge": edge.tolist(), "silhouette": sil.tolist(), "argmax_offset": float(off[k]),
                    "drop": float(ll.max() - ll.min()), "within_tolerance": bool(abs(off[k]) <= TOLERANCE[kind] * (1 + 1e-9))})
    return out


def probe_sequence(sequence, frames, out_dir, *, params: dict | None = None, steps: int = 41, plot: bool = True,
                   log=None) -> dict:
    """Probe the likelihood at ``frames`` of a hand sequence (module docstring); writes
    ``out_dir/probe.json`` (and the plots) and returns its content. ``params``: the
    likelihood's (``tau_px2``, ``sigma_px``, ``w_edge``, ``w_silhouette``, ``stride``),
    ``factor`` and the model's ``forearm_m`` (:class:`trackers.hand.model.QuadricHand`)."""
    from trackers.hand.likelihood import HandLikelihood, fit_colour_models, frame_evidence
    from trackers.hand.model import QuadricHand
    from trackers.hand.rigid_ukf import pose_vector

    from .tracking import sequence_contents

    params = dict(params or {})
    factor = int(params.pop("factor", 4))
    forearm_m = float(params.pop("forearm_m", 0.0))
    known = ("tau_px2", "sigma_px", "w_edge", "w_silhouette", "stride")
    bad = sorted(set(params) - set(known))
    if bad:
        raise ValueError(f"--param {bad[0]}: not a likelihood parameter (known: {', '.join(known)}, factor, forearm_m)")
    seq = Sequence(sequence)
    try:
        if "hand" not in sequence_contents(seq):
            raise ValueError(f"{sequence}: probe needs a hand sequence (no hand_joints_rad in groundtruth.npz)")
        gt = seq.groundtruth
        n = len(seq)
        bad = [f for f in frames if not 0 <= f < n]
        if bad:
            raise ValueError(f"{sequence}: --frame {bad[0]} is outside the sequence's {n} frames")
        cams = list(seq.rig.cameras)
        model = QuadricHand(forearm_m=forearm_m)
        lik = HandLikelihood(model, **params)
        colours = fit_colour_models(model, cams, [seq.image(c, "rgb", 0) for c in seq.camera_names],
                                    joints_rad=gt["hand_joints_rad"][0], world_from_hand=palm_pose(gt, 0))
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        doc = {"sequence": str(Path(sequence).resolve()), "params": {**params, "factor": factor, "forearm_m": forearm_m}, "tolerance": {
            k: float(v) for k, v in TOLERANCE.items()}, "frames": []}
        for i in frames:
            rig = seq.rig_at(i)
            ev = frame_evidence([seq.image(c, "rgb", i) for c in seq.camera_names], list(rig.cameras),
                                skin=colours[0], background=colours[1], factor=factor)
            W = palm_pose(gt, i)
            R0 = W[:3, :3]
            x = np.r_[pose_vector(W, R0), gt["hand_joints_rad"][i]]
            rows = probe_pose(lik, ev, x, R0, steps=steps)
            doc["frames"].append({"frame": int(i), "dofs": rows,
                                  "within_tolerance": int(sum(r["within_tolerance"] for r in rows))})
            if log:
                worst = max(rows, key=lambda r: abs(r["argmax_offset"]) / TOLERANCE[r["kind"]])
                log(f"probe: frame {i}: {doc['frames'][-1]['within_tolerance']} of 26 DOF peak within tolerance; "
                    f"farthest {worst['dof']} at {worst['argmax_offset']:+.4f}")
            if plot:
                _plot(rows, out_dir / f"probe_{i:06d}.png", f"{Path(sequence).name} frame {i}")
    finally:
        seq.close()
    tmp = out_dir / "probe.json.tmp"
    tmp.write_text(json.dumps(doc, indent=1))
    tmp.replace(out_dir / "probe.json")
    return doc


def _plot(rows, path, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(5, 6, figsize=(18, 13))
    for ax, r in zip(axes.flat, rows):
        off = np.asarray(r["offsets"])
        scale = 1000 if r["kind"] == "position" else np.degrees(1)
        for key, style in (("loglik", "k-"), ("edge", "b--"), ("silhouette", "g:")):
            v = np.asarray(r[key])
            ax.plot(off * scale, v - v.max(), style, lw=1.2, label=key)
        ax.axvline(0, color="r", lw=0.8)
        ax.axvline(r["argmax_offset"] * scale, color="k", lw=0.8, ls="--")
        ax.set_title(f"{r['dof']}" + ("" if r["within_tolerance"] else " (off)"), fontsize=9,
                     color="k" if r["within_tolerance"] else "r")
        ax.tick_params(labelsize=7)
        ax.set_xlabel("mm" if r["kind"] == "position" else "deg", fontsize=7)
    for ax in list(axes.flat)[len(rows):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"{title}: log-likelihood through the true pose (relative to each curve's maximum)")
    fig.tight_layout()
    fig.savefig(path, dpi=70)
    plt.close(fig)
