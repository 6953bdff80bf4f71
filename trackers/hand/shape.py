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
The girth is what the outline's remaining mismatch is made of (bench/bench_shape.py: at the
participant's true scale and lengths and the nominal girth participant 3's outline is 0.70 px
off, with the girth too 0.31-0.38 px, what the check reads on the nominal hand itself).

Coarse to fine (``fine_evidence``): the tracker's evidence has its skin silhouette in blocks of
4 x 4 pixels (``frame_evidence(factor=4)``), which is what a particle filter needs and a
fraction of a pixel of a digit's length is not. Given the same frames' evidence at full
resolution (``factor=1``), the digits' five factors are searched again from the coarse result
with steps of 0.01 (one halving), the scale kept: the coarse silhouette settles the hand's size,
the full-resolution one the digits' ends. Measured on frame 0 of the cylinder and box grasps
(model look, 640x480; the outline over every 20th frame at the true poses):

- the fine stage over all six factors trades the scale against every digit's length: on
  participant 1 (the nominal hand) it ends at a scale of 0.985 with the digits 2-3 % long,
  the outline 0.46 and 0.55 px off where the coarse stage's is 0.35 and 0.39;
- started at full resolution from the nominal hand, the search ends in another optimum for
  participant 4 (a scale of 1.0 with every digit 4-7 % short: 0.71 px against the coarse
  search's 0.47);
- the digits alone from the coarse result: participants 2-5's outlines get closer or stay
  (participant 5's cylinder grasp 0.50 -> 0.42 px, the thumb 0.92 -> 0.945 where the truth is
  0.96), participant 1's moves from 0.35 to 0.37 and from 0.39 to 0.42 (the full-resolution
  likelihood's optimum on the nominal hand is a digit 0.5-1.5 % short); about 0.4 s more.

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
                    halvings: int = 3, rounds: int = 10, bounds=(0.8, 1.25), start_scale: float = 1.0,
                    fine_evidence: list | None = None, fine_step: float = 0.01, fine_halvings: int = 1) -> dict:
    """``evidence``: per frame the cameras' evidence (:func:`trackers.hand.likelihood.frame_evidence`);
    ``poses``: per frame ``(world_from_hand (4, 4), joints_rad (20,))``; ``nominal``: the hand
    spec to scale, or the quadric hand (:func:`shaped_model`); ``start_scale``: the global scale
    the search starts from (the automatic initialisation's size,
    :class:`trackers.hand.autoinit.Initialisation`); ``fine_evidence``: the same frames'
    evidence at full resolution, on which the digits' factors are searched again from the coarse
    result (module docstring, "Coarse to fine"; None: the coarse search alone). Returns
    ``scale``, ``digit_length`` {digit: factor}, ``loglik_nominal`` and ``loglik`` (summed over the frames of the last stage's evidence),
    ``evaluations`` (both stages), and with ``fine_evidence`` ``coarse`` (the coarse stage's
    ``scale`` and ``digit_length``)."""
    x0 = np.ones(len(DIGITS) + 1)
    x0[0] = np.clip(start_scale, *bounds)
    kw = likelihood_kw or {}
    search = dict(nominal=nominal, likelihood_kw=kw, rounds=rounds, bounds=bounds)
    x, best, evals = _compass(evidence, poses, x0, step=step, halvings=halvings, **search)
    start, out = _total(evidence, poses, x0, nominal, kw), {}
    if fine_evidence is not None:
        out["coarse"] = _factors(x)
        x, best, fine_evals = _compass(fine_evidence, poses, x, step=fine_step, halvings=fine_halvings,
                                       free=range(1, len(x)), **search)
        start, evals = _total(fine_evidence, poses, x0, nominal, kw), evals + fine_evals + 1
    return {**_factors(x), "loglik_nominal": start, "loglik": best, "evaluations": evals + 1, **out}


def _factors(x: np.ndarray) -> dict:
    return {"scale": float(x[0]), "digit_length": {d: float(v) for d, v in zip(DIGITS, x[1:])}}


def _total(evidence, poses, factors: np.ndarray, nominal, likelihood_kw: dict) -> float:
    """The likelihood of the hand with ``factors`` (scale, then the digits'), summed over the frames."""
    model = shaped_model(nominal, factors[0], dict(zip(DIGITS, factors[1:])))
    lik = HandLikelihood(model, **likelihood_kw)
    return float(sum(lik.loglik(ev, q[None], W[None])[0] for ev, (W, q) in zip(evidence, poses)))


def _compass(evidence, poses, x, *, nominal, likelihood_kw, step, halvings, rounds, bounds, free=None):
    """The compass search of the module docstring from the factors ``x`` over the indices
    ``free`` (None: all): returns the factors, their summed log-likelihood and the count of
    evaluations."""
    best = _total(evidence, poses, x, nominal, likelihood_kw)
    evals, s = 1, step
    for _ in range(halvings + 1):
        for _ in range(rounds):
            trials = []
            for k in range(len(x)) if free is None else free:
                for sign in (-1.0, 1.0):
                    t = x.copy()
                    t[k] = np.clip(t[k] + sign * s, *bounds)
                    if t[k] != x[k]:
                        trials.append(t)
            scores = [_total(evidence, poses, t, nominal, likelihood_kw) for t in trials]
            evals += len(trials)
            k = int(np.argmax(scores))
            if scores[k] <= best:
                break
            best, x = scores[k], trials[k]
        s /= 2
    return x, best, evals
