"""The particle filter of one extremity ([FHD09] Sec. III-A): three points (shoulder, elbow,
wrist or hip, knee, ankle), 9-D, :data:`LIMB_PARTICLES` particles.

Motion model, per point i of a particle:

``p(p_i^{t+1}) = (1 - alpha) N(pbar_i, sigma_i I) + alpha N(pbar_i, Sigma_i)``, alpha = 0.25,

- ``pbar_i``: constant velocity, the particle's point moved by the mass-spring model's velocity
  of that point over the last frame (times ``velocity_gain``, 1 by default; 0 is a random walk);
- ``sigma_i`` (a standard deviation here, m): a base level plus a part proportional to the
  filter's own spread of that point (the same spread that sets the point's mass in the model)
  plus a part proportional to the motion image at the particle's projection;
- ``Sigma_i``: the paper's depth covariance, approximated as it says by Gaussian noise along
  the viewing ray of the point, standard deviation ``DEPTH_SIGMA_M`` (1.0 / 0.5 / 0.15 m for
  wrists / elbows / shoulders and the same for ankles / knees / hips, the paper's values).

Then the model's constraints are enforced on every particle: its three points are put into
the mass-spring system with every other point's mass infinite, and the constraints applied
for :data:`trackers.body.model.ITERATIONS` iterations (:func:`trackers.body.model.solve`).

Hand edges (``hand_edges``, default on): the forearm's cylinder reaches over the hand
(:func:`trackers.body.model.extended`: 43 % of its length), but the hand is narrower than the
cylinder seen edge-on (an arm hanging with the palm to the thigh), so edge samples there lie
beside the hand's outline. With ``hand_edges`` off the arms' distal edge samples end at the
wrist (the surface samples still cover the hand). Measured on the wave scene over seeds 0-2:
person 5 (striped grey top; its resting arms were swung back 20 cm so that the edge samples
lay over the sleeve) 108 -> 83 mm, limbs lost 1.7 -> 0 a run; persons 1 and 3 unchanged within
the seeds' spread (77 -> 78 and 96 -> 97 mm). Tried as the default over the whole of
``bench/bench_body_tracker.py`` (seed 0): the wave scene's mean 76 -> 72 mm, but more limbs were
lost elsewhere (the clothing family 2 -> 6 in four runs, the arms crossing over 1 -> 2 in five)
and the occlusion ablation no longer did worse in 2D (7.3 px with the model, 5.8 without); so
the default keeps the hand's edge samples.

Hand stereo (``hand_stereo``, default off; our addition, the paper's stereo serves the head
alone): each arm's filter also weighs its hand's depth (:func:`hand_centre`, in the rectified
left camera) against the stereo depth of the skin around the hand's predicted projection
(:func:`trackers.body.head.hand_depth`), with a Huber loss (:data:`DEPTH_HUBER`). Measured on
the wave scene over seeds 0-2 (mean 3D error; limbs lost in the three runs), default against
``hand_stereo``: person 1 77 -> 62 mm (0 -> 0), person 2 66 -> 56 mm (0 -> 2), person 3 96 ->
77 mm (3 -> 4), person 4 66 -> 51 mm (0 -> 1), person 5 109 -> 86 mm (5 -> 2); all five 83 ->
66 mm, limbs lost 8 -> 9 in 15 runs (rerun on regenerated sequences, BENCHMARKS.md: 83 -> 69 mm,
limbs lost 8 -> 15). The depth's deviation has a floor of 0.1 m
(:data:`trackers.body.head.HAND_MIN_SIGMA_M`): at 0.05 m the error was the same but the limbs
lost doubled (16), a hand moving fast towards the camera being held back where its forearm's
skin (short sleeves) gave the depth. Gating the measurement (the skin's centroid within a
hand radius of the prediction, tried with the 0.05 m floor) lost accuracy (persons 3 and 5,
seed 0: 78 -> 86 and 84 -> 99 mm). (Those figures are the paper's tracker against it with
``hand_stereo``, from before the arms' stance was changed, :data:`trackers.body.model.STANCE_ABDUCTION_DEG`;
the current ones are BENCHMARKS.md's: over seeds 0-2 the paper's tracker 77 mm and 4 limbs lost in
15 runs, with ``hand_stereo`` 66 mm and 7 lost.) Off by default: ``limb_stereo`` measures the
hands' depth too, and better.

Limb stereo (``limb_stereo``, default on; our addition): every filter's hypotheses also pay
``stereo_weight`` (:data:`trackers.body.tracker.STEREO_WEIGHT`, 5) times the mean Huber loss of
their cylinders' disparities against a disparity map of the rectified pair
(:func:`trackers.body.measurement.limb_stereo_loss`, :func:`trackers.body.measurement.disparity_map`):
the depth that the single view leaves open and the paper's motion model can only spread with its
depth noise, measured for the legs and the upper arms as well as the hands. Measured on
the wave scene (the five persons, ``--init none``, seed 0), the default against ``limb_stereo``:
mean 3D error 78 -> 36 mm (person 3 92 -> 46, person 5 104 -> 40), 2D 5.4 -> 4.0 px, limbs lost 3
-> 1; the knees, which the default bends by 25-30 degrees toward the camera while the person
stands, straighten. Seeds 1 and 2: 42 and 42 mm, limbs lost 2 and 3 (person 3's raised right
arm: 2D 11-12 px; person 2's left forearm in every run, which follows the other forearm when the
arms fold across the chest). Weight 2: 41 mm, 2 lost; 10: 42 mm, 3 lost; with ``hand_stereo``
as well: 35 mm, 1 lost. Person 2's lost forearm had two causes, both fixed since: the two
forearms passed through each other (the model now keeps them their radii apart,
:mod:`trackers.body.model`), and at the start of the fold the true pose paid 17 per sample for an
upper arm whose disparity read the wall behind it (now capped where the map reads a surface more
than half a metre behind the sample: :data:`trackers.body.measurement.STEREO_BEHIND_CAP`). Over
seeds 0-2 with both: 37 mm, 2D 4.1 px, 1 limb lost in 15 runs (person 3's waving arm at seed 1,
which the particles do not follow up in the raise although the true pose scores higher than
theirs from its third frame on: a search failure), against 40 mm, 4.6 px and 6; the cap alone,
without its half-metre condition, lost the reaching left arm of persons 1 and 4, whose
hypotheses in front of the arm then paid too little. (The figures so far are from before the
arms' stance changed; that change removed the seed-1 failure.) On by default since, with the hand
proposal below: over seeds 0-2 the five persons average 33 mm and 3.2 px with no limb lost in 15
runs, against the paper's tracker's (``limb_stereo=false, hand_proposal=0``) 77 mm, 4.7 px and 4
lost (BENCHMARKS.md). The paper's claims (most of the error in depth, the occlusion model on
crossing arms, the breakdown when the person turns) are measured on the paper's tracker.

Hand proposal (``hand_proposal``, the share of an arm filter's particles, 0.1 by default; our
addition, :mod:`trackers.body.hands`): after the motion model, that share of an arm's particles
is bent to put its hand on a skin blob within the arm's reach. Over seeds 0-2 on the wave scene
(with ``limb_stereo``) 34.3 -> 33.1 mm, 3.4 -> 3.2 px, person 3 45 -> 43 mm, no limb lost either
way; on a synthetic arm raised in one frame (tests/test_body_tracker.py) the filter is within
1 px after three frames, where without it the wrist is still 32 px off.

Weights: ``kappa * (w_edge * edge evidence + w_colour * colour evidence)`` from
:func:`trackers.body.measurement.limb_scores` (each the foreshortening-weighted mean of score
less default over the samples), less the hand-depth loss with ``hand_stereo`` and the
disparities' with ``limb_stereo``; systematic resampling every frame. With ``layers`` > 1 the
weighting is annealed (:meth:`LimbFilter.weigh`: Deutscher et al.'s annealed particle filter,
our addition: the paper's single layer loses a wrist that moves 17 cm in a frame, the wave's
raise at 30 fps; three layers keep it). The
estimate is the weighted mean; each point's spread is the RMS distance of the particles from
it over sqrt(3) (a per-axis standard deviation).
"""

from __future__ import annotations

import numpy as np

from trackers.filters.particle import normalise_log_weights, resample_systematic

from . import hands
from . import measurement as ms
from . import model as mdl

LIMB_PARTICLES = 200
ALPHA = 0.25
DEPTH_SIGMA_M = np.array([0.15, 0.5, 1.0])
BASE_SIGMA_M = np.array([0.01, 0.02, 0.03])
SPREAD_GAIN = 0.5
MOTION_SIGMA_M = np.array([0.01, 0.03, 0.05])
KAPPA = 60.0
#: The evidence of a hidden or out-of-view sample, as a share of the evidence per visible sample
#: of the last frame's best particle (trackers.body.measurement: the paper's defaults "chosen
#: carefully to prevent a preference for occluded or unoccluded states"). At 0 (the background's
#: level) a hand raised out of the image top lost to a forearm folded inside it: the waving arm
#: of person 3 was off (wrist more than 30 px away) in 92 % of the frames; at 0.5 in 17 %.
HIDDEN_SHARE = 0.5
W_EDGE, W_COLOUR = 1.0, 1.0
#: The hand's stereo depth term (``hand_stereo``): a Gaussian in the depth residual over its
#: standard deviation up to this many standard deviations and linear beyond (Huber), so that a
#: wrong correspondence does not dominate and a hand estimated far off in depth, where the edges
#: cannot tell, is still pulled back (a Gaussian truncated at 3 sigma left it there).
DEPTH_HUBER = 3.0


def hand_centre(points, extended_points):
    """(..., 3) the hand's centre: half-way from the wrist (``points[..., 2]``) to the far end
    of the extended forearm cylinder (``extended_points[..., 2]``)."""
    return 0.5 * (np.asarray(points)[..., 2, :] + np.asarray(extended_points)[..., 2, :])


def edge_end_at_wrist(body: mdl.BodyModel, limb: str) -> float:
    """For an arm, the share of its distal cylinder (extended over the hand) up to the wrist,
    where its edge samples end with ``hand_edges`` off; 1 for a leg (the shoe is about as
    wide as the shank, so its edges stay)."""
    if not limb.startswith("arm_"):
        return 1.0
    k = list(mdl.LIMBS).index(limb)
    bone = body.limb_lengths[k, 1]
    return float(bone / (bone + body.end_extension[k]))


class LimbFilter:
    def __init__(self, name: str, body: mdl.BodyModel, rng, particles: int = LIMB_PARTICLES, *,
                 depth_sigma=DEPTH_SIGMA_M, kappa: float = KAPPA, use_occlusion: bool = True,
                 velocity_gain: float = 1.0, hand_edges: bool = True):
        self.name, self.body, self.rng, self.n = name, body, rng, particles
        self.idx = np.array(mdl.LIMBS[name])
        self.cyl = mdl.LIMB_CYLINDERS[name]
        self.radii = np.array([body.radii[c] for c in self.cyl])
        self.depth_sigma = np.asarray(depth_sigma, float)
        self.kappa = kappa
        self.use_occlusion = use_occlusion
        self.velocity_gain = float(velocity_gain)
        self.hidden = (0.0, 0.0)
        self.edge_end = 1.0 if hand_edges else edge_end_at_wrist(body, name)
        self.particles = None
        self.depth_obs = None  # (depth m in the rectified left camera, sigma m) of the hand this frame, or None
        self.disparity = None  # (disparity map, stereo weight, image size) with ``limb_stereo``, or None
        self.proposal = None  # (candidate hand centres, share) with ``hand_proposal``, or None
        self.spread = np.zeros(3)
        self.mean = None
        self.inv_mass = np.zeros(16)
        self.inv_mass[self.idx] = body.inv_mass[self.idx]

    def start(self, X):
        pts = X[self.idx]
        self.particles = pts[None] + self.rng.normal(0, 0.01, (self.n, 3, 3))
        self.mean = pts.copy()
        self.spread = np.full(3, 0.01)

    def predict(self, X, X_prev, cam_centre, motion_at, timing=None):
        """Move the particles by the motion model and project them onto the constraints, with
        the other points of the model state ``X`` fixed. ``motion_at(points (N, 3, 3)) -> (N, 3)``
        samples the motion image at their projections."""
        vel = self.velocity_gain * (X[self.idx] - X_prev[self.idx])
        pbar = self.particles + vel[None]
        sig = BASE_SIGMA_M[None] + SPREAD_GAIN * self.spread[None] + MOTION_SIGMA_M[None] * motion_at(pbar)
        self.sigma = sig[self.rng.permutation(self.n)]  # the noise of the layers after the first
        p = pbar + self.rng.normal(0, 1, pbar.shape) * sig[..., None]
        depth = self.rng.random(self.n) < ALPHA
        if depth.any():
            ray = pbar[depth] - cam_centre
            ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
            p[depth] += ray * (self.rng.normal(0, 1, (int(depth.sum()), 3)) * self.depth_sigma)[..., None]
        if self.proposal is not None:
            cands, share = self.proposal
            k = list(mdl.LIMBS).index(self.name)
            p = hands.propose(p, cands, share, self.body.limb_lengths[k], self.body.end_extension[k], self.rng)
        full = np.repeat(X[None], self.n, 0)
        full[:, self.idx] = p
        mdl.solve(self.body, full, self.inv_mass)
        self.particles = full[:, self.idx]

    def loglik(self, pair, rect_from_world, E, img, colours, Z, e_def, particles=None):
        """(N,) log-likelihoods of the particles (module docstring), and their (N, 3) scores."""
        ref = colours.table(self.cyl)
        c_def = np.array([colours.background[c] for c in self.cyl])
        if not self.use_occlusion:
            Z = np.full_like(Z, np.inf)
        parts = self.particles if particles is None else particles
        pts = mdl.extended(self.body, self.name, parts)
        sc = ms.limb_scores(pair, rect_from_world, pts, self.radii, E, img, ref, Z, e_def, c_def,
                            ms.FORESHORTENING_FULL[self.name], self.hidden, self.edge_end)
        ll = self.kappa * (W_EDGE * sc[:, 0] + W_COLOUR * sc[:, 1])
        if self.disparity is not None:
            D, weight, size = self.disparity
            ll = ll - weight * ms.limb_stereo_loss(pair, rect_from_world, pts, self.radii, D, Z, size)[:, 0]
        if self.depth_obs is not None:
            z, sigma = self.depth_obs
            _, zp = pair.project(rect_from_world, hand_centre(parts, pts))
            r = np.abs(zp - z) / sigma
            c = DEPTH_HUBER
            ll = ll - np.where(r < c, 0.5 * r * r, c * r - 0.5 * c * c)
        return ll, sc

    def weigh(self, X, lik, layers: int = 1):
        """Weigh the predicted particles with ``lik(particles) -> (ll, scores)``; with ``layers`` > 1,
        anneal (Deutscher et al.): resample at a tempered weight, diffuse by half the last
        noise, project onto the constraints, weigh again, the exponent rising to 1 in the last
        layer. Returns the estimate and the per-point spread."""
        ll, sc = lik(self.particles)
        sig = self.sigma
        for layer in range(1, layers):
            beta = layer / layers
            w = np.exp(normalise_log_weights(beta * ll))
            sig = 0.5 * sig
            p = self.particles[resample_systematic(w, self.rng)]
            p = p + self.rng.normal(0, 1, p.shape) * sig[..., None] if sig.ndim == 2 else p
            full = np.repeat(X[None], self.n, 0)
            full[:, self.idx] = p
            mdl.solve(self.body, full, self.inv_mass)
            self.particles = full[:, self.idx]
            ll, sc = lik(self.particles)
        w = np.exp(normalise_log_weights(ll))
        self.mean = np.einsum("n,nij->ij", w, self.particles)
        d2 = ((self.particles - self.mean[None]) ** 2).sum(-1)
        self.spread = np.sqrt(w @ d2 / 3.0)
        self.scores = sc[np.argmax(ll)]
        vis = max(self.scores[2], 0.2)
        per_vis = (self.scores[:2] - (1 - self.scores[2]) * np.asarray(self.hidden)) / vis
        self.hidden = tuple(HIDDEN_SHARE * np.maximum(per_vis, 0.0))
        self.particles = self.particles[resample_systematic(w, self.rng)]
        return self.mean, self.spread

    def shift(self, corrected):
        """Feed the model's correction back: move the particle cloud with the point estimates."""
        self.particles = self.particles + (corrected - self.mean)[None]
        self.mean = corrected.copy()
