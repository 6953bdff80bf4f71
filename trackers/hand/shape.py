"""Shape calibration of the tracker's quadric hand (report section 3.1.5: "estimate the shape of
the model from a set of images as an off-line preprocessing step").

The shape is the nominal hand (models/hand/hand_spec.yaml) made larger or smaller by a global
``scale`` and each digit made longer or shorter by its own length factor
(:func:`models.hand.spec.scaled_spec`): six numbers, found by maximising the tracker's fused
likelihood (:class:`trackers.hand.likelihood.HandLikelihood`) summed over the given frames at
their poses (the declared initial pose: the hand does not move in the first frames of a
trial), by a compass search: every factor one step up and down in one batch, the best move
taken while it raises the likelihood, else the steps halve (from ``step`` for ``halvings``
halvings). The scale keeps the wrist where the pose puts it: a larger hand reaches further.
The girth (the radii) is not estimated: the silhouette's width at 640x480 and the grasp-lab's
distance is a few pixels, below what the likelihood resolves. Measured (a seventh factor, on
radii and the palm's thickness, tried and not kept): on frame 0 of participants 2-5's
cylinder and box grasps (the model's look) the summed log-likelihood changes by less than 1
over girths 0.95-1.1, the search started at 0.9, 1.0 and 1.1 ends anywhere in that range
(participant 3's box grasp: 0.98, the true 1.08), and the outline's distance over the trials
improved in 6 of the 8 cases and got worse in 2 (participant 3's box grasp 0.74 -> 0.88 px).

What it returns is applied by rebuilding the quadric hand from the scaled spec
(``pf-hand --param calibrate_shape=true``) and recorded in the first estimate's ``info``.
"""

from __future__ import annotations

import numpy as np

from models.hand.spec import DIGITS, scaled_spec

from .likelihood import HandLikelihood
from .model import QuadricHand


def shaped_model(nominal, scale: float, digit_length: dict) -> QuadricHand:
    """The quadric hand of the nominal spec scaled (module docstring). ``nominal``: a
    :class:`models.hand.spec.HandSpec`, or a :class:`trackers.hand.model.QuadricHand` whose
    spec is scaled and whose forearm is kept."""
    if isinstance(nominal, QuadricHand):
        return nominal.with_spec(scaled_spec(nominal.spec, scale, digit_length))
    return QuadricHand(scaled_spec(nominal, scale, digit_length))


def calibrate_shape(evidence: list, poses: list, nominal, *, likelihood_kw: dict | None = None, step: float = 0.04,
                    halvings: int = 3, rounds: int = 10, bounds=(0.8, 1.25), start_scale: float = 1.0) -> dict:
    """``evidence``: per frame the cameras' evidence (:func:`trackers.hand.likelihood.frame_evidence`);
    ``poses``: per frame ``(world_from_hand (4, 4), joints_rad (20,))``; ``nominal``: the hand
    spec to scale, or the quadric hand (:func:`shaped_model`); ``start_scale``: the global scale the search starts from (the automatic
    initialisation's size, :class:`trackers.hand.autoinit.Initialisation`). Returns ``scale``, ``digit_length`` {digit: factor}, ``loglik_nominal`` and
    ``loglik`` (summed over the frames), ``evaluations``."""
    kw = likelihood_kw or {}
    names = ["scale", *DIGITS]

    def total(factors: np.ndarray) -> float:
        model = shaped_model(nominal, factors[0], dict(zip(DIGITS, factors[1:])))
        lik = HandLikelihood(model, **kw)
        return float(sum(lik.loglik(ev, q[None], W[None])[0] for ev, (W, q) in zip(evidence, poses)))

    x = np.ones(len(names))
    x[0] = np.clip(start_scale, *bounds)
    best = total(x)
    start, evals = best, 1
    s = step
    for _ in range(halvings + 1):
        for _ in range(rounds):
            trials = []
            for k in range(len(names)):
                for sign in (-1.0, 1.0):
                    t = x.copy()
                    t[k] = np.clip(t[k] + sign * s, *bounds)
                    if t[k] != x[k]:
                        trials.append(t)
            scores = [total(t) for t in trials]
            evals += len(trials)
            k = int(np.argmax(scores))
            if scores[k] <= best:
                break
            best, x = scores[k], trials[k]
        s /= 2
    return {"scale": float(x[0]), "digit_length": {d: float(v) for d, v in zip(DIGITS, x[1:])},
            "loglik_nominal": start, "loglik": best, "evaluations": evals}
