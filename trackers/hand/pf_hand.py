"""A particle filter over the hand's 26 DOF (section 3.1.5: "particle filters for the
multi-modal posterior of grasping"): annealed (Deutscher, Blake and Reid 2000) and
partitioned (MacCormick and Isard 2000), in stereo: ``pf-hand``.

State: the 26 pose coordinates of :mod:`trackers.hand.ukf_hand` (the palm's position, its
rotation as intrinsic x-y-z Euler angles relative to a reference orientation, the 20 joint
angles in :data:`models.hand.spec.JOINT_NAMES` order). The reference is moved to the
estimate at every frame and the particles' angles re-expressed exactly, so they stay near
zero, far from the angles' singularity at 90 degrees, which a hand turned onto its side to
grasp reaches relative to its start. The particles are equally weighted
after every frame; the estimate is their mean, its covariance their spread.

Per frame:

1. **Dynamics**: every particle moves by the estimate's velocity over the last frame times
   ``velocity_gain``; its noise, Gaussian with ``sigma_m`` (palm position), ``sigma_rad``
   (palm rotation) and ``sigma_joint_rad`` (finger angles) per frame at 30 fps (scaled by
   ``sqrt(dt * 30)``), is added partition by partition in step 2. With ``motion_noise`` ``k >
   0`` the palm's noise per coordinate grows with the estimate's motion over the last frame,
   ``hypot(sigma, k |v| dt)``: a hand that moves 23 mm and turns 12 degrees a frame (the reach
   of a grasp from above, turning palm down) is then searched over about its own motion, a hand
   at rest as before. On by default (1) together with the refinement (step 3): on participant
   1's grasp trials (two per case, 12 sequences), the mean fingertip error without either was
   33.3 mm with the model's look and 55.5 with the realistic hand; with both 18.5 and 33.8
   (medians 19.7 and 24.6; these two pairs as remeasured with this code, 0.3-0.5 mm from
   their first measurement; the figures that follow as first measured); with the motion noise
   alone 32.4 and 39.5; with the refinement alone 23.3 and 38.5; the motion noise on the
   rotation alone, with the refinement: 21.1 with the model's look. With 32 particles instead
   of 64, both on: 28.7 and 50.0. On the reach of the
   cylinder grasp from the side (tests/baselines/pf-hand.json) the motion noise costs: 9.5 mm
   with the refinement alone, 13-23 with both (three seeds). The palm's rotation noise
   turns the hand about its middle (``pivot_m`` from the wrist along the palm), not about
   the wrist, so that a rotation does not also swing the fingertips by centimetres. Joint
   angles are clipped to the participant's limits after every move (a proposal truncated at
   the limits: the mass that would leave the range sits on it, where a hand often rests --
   the open hand's straight fingers; unlike the UKF's clipped sigma points this biases
   nothing, the likelihood weighs the clipped particles like any other).
2. **Annealing layers** ``m = 0 .. layers - 1``, each a pass over the **partitions**: the
   palm (its 6 DOF, weighted by the whole hand's likelihood, since the palm carries the
   digits), then each digit (its 4 angles, weighted by that digit's own outline and
   silhouette, occluded by the whole hand: :class:`trackers.hand.likelihood.HandLikelihood`
   with ``part``). Per partition: its coordinates get the dynamics' noise times
   ``shrink ** m`` just before its own weighting (partitioned sampling: the palm is chosen
   while the digits keep their previous angles; adding all the noise first let the
   fingers' noise choose the palm, and a still hand drifted); the particles are weighted by
   ``exp(beta * log L)`` with ``beta`` chosen so that the effective sample size is
   ``survival * N`` (Deutscher's adaptive rate, :func:`trackers.filters.particle.annealing_exponent`),
   ``beta = 1`` in the last layer (``final_beta_one``: the likelihood itself; the adaptive
   rate there left the estimate as wide as the prior: 44 against 24 mm over the reach of the cylinder
   grasp), and resampled (``resample``: one of :data:`trackers.filters.particle.RESAMPLERS`).
   ``partitioned=False`` is the plain annealed filter: one partition of all 26 coordinates,
   the whole hand's likelihood.
3. **Refinement** (``refine`` iterations, default 6; 0: none): the particles' mean, with tens of
   particles over 26 DOF, lies some millimetres and degrees from the likelihood's peak, which
   the ``probe`` finds at the true pose on rendered frames. From the mean, a coordinate-wise
   ascent of the whole hand's likelihood (:func:`trackers.hand.refine.coordinate_ascent`;
   steps ``refine_step`` times the dynamics' noise per frame, the palm's rotation about the
   pivot, the joints clipped) moves the estimate towards the peak, and every particle moves
   with it (the particles keep their spread about the refined mode, so the next frame searches
   from there; reporting the refined pose without moving the particles let the cloud drift off
   it: a pinch grasp's palm 112 mm off). The likelihood's gain is ``info.refine_gain``. Each
   iteration costs 56 evaluations of the whole hand's likelihood (52 probes, 4 candidates).
4. **Evidence and lost track**: the likelihood's terms at the estimate. Track is lost, from
   the tracker's own evidence only, when the mean truncated squared chamfer distance of the
   estimate's visible outline (both cameras) stays above ``lost_chamfer_px2`` for
   ``lost_frames`` frames; the tracker then returns :class:`trackers.protocol.Lost` and
   searches a wider prior (the dynamics' noise times ``recover_scale``, one more layer) every
   frame until the evidence is back under the threshold, when it reports estimates again.
   ``info.skin_ratio`` is the mean skin log-ratio per pixel of the estimate's silhouette
   (both cameras; positive where the pixels it covers look more like skin than background).
   With ``lost_skin_ratio`` set, a frame whose ratio is below it counts as bad too (off by
   default). Measured over 1,620 frames of pf-hand's studies (participant 1's realistic and
   model-look trials, participants 2-4's realistic ones with the forearm): at frames within 30
   mm of the true palm the ratio was never below 0.5 (1st percentile 0.6), and the chamfer
   stayed under 20 px^2 (99th percentile); at frames more than 80 mm off, 14 % were below 0
   (an estimate run off the hand onto the table's edges, where the chamfer, 30-35 px^2, stays
   under ``lost_chamfer_px2``), while the rest lay along the skin of the forearm (ratio about
   2.6, as on the hand). With ``lost_skin_ratio=0`` and the forearm, participant 2's pinch,
   whose estimate runs onto the table's far edge during the reach (574 mm off), is reported
   lost for 85 of its 119 frames instead of 2; participant 4's cup grasp from above (297 mm
   off) is not: its estimate slid 37 cm deeper along the cameras' rays, 35 px off in disparity
   but still half over the hand's skin (ratio 0.5-1.4, where a tracked hand's 5th percentile is
   0.95).

**Particles**: 64 x 3 layers is the default, 32 x 2 the setting that runs at 5 frames per
second (BENCHMARKS.md). More particles are what brings the error down most: on participant 1's
12 model-look grasp trials (two per case), 256 particles x 4 layers gave a mean fingertip error of
14.5 mm (median 14.1; under 10 mm in the grasps from the side and one box grasp, 12-25 in the
other grasps from above and the pinch) against 18.5 at 64 x 3, at about 1 s a frame on one core.

**Forearm** (``forearm_m``, 0 by default: the report's hand, cut at the wrist): the quadric
hand with a forearm of that length rigid with the palm (:mod:`trackers.hand.model`), for a
subject whose bare forearm is in view, as the testbed's realistic hand's is. Without it the
forearm's skin and edges pull the estimate back along it, or roll it over about the forearm's
axis. Measured on participant 1's 12 realistic grasp trials (two per case) with ``forearm_m=0.15``:
at 64 x 3, 21.8 mm mean fingertip error (median 19.4) against 33.8 (24.6); in four synergies at
256 x 4, 12.6 mm (median 11.8, 9 of 12 trials within 15 mm and no frame lost) against 39.6
(median 14.4, 6 of 12): the trials that ended 90-160 mm off follow the hand. A heavier
silhouette does not add to it (``w_silhouette=0.1`` with the forearm: 23.1 mm at 64 x 3). The
likelihood costs about 12 % more with the forearm (4,250 against 4,830 poses/s, 64 poses of a
hold frame, one core, interleaved). The default stays 0: the model's look renders no forearm, and
a forearm in the model would then find neither edges nor skin where it lies.
``forearm_auto_m`` (0 by default: off) decides instead, from the first frame at a declared
pose: the hand with a forearm of that length where the image shows skin on at least three
quarters of the pixels such a forearm adds (:func:`trackers.hand.likelihood.forearm_in_view`),
the hand alone otherwise; the first estimate's ``info.forearm`` holds the decision (``found``,
``skin_share``, ``pixels``, ``forearm_m``). With ``--init none`` (no declared pose) it does not
decide and the hand stays without. On the report's white-background sequence (1024x768) with
``forearm_auto_m=0.15``: found on the realistic hand (share 1.0), whose estimates are then
``forearm_m=0.15``'s (palm 3.1 mm, NEES 5.0), and not on the model's look (share 0.0), whose
are the default's (palm 4.7 mm, NEES 6.6). Not yet measured on the grasp studies, so off by
default.
``forearm_spacing_m`` (default 2 mm, the palm's) spaces the forearm's outline samples. A long,
nearly horizontal forearm's edges say little about its depth along the cameras' baseline, and
at 2 mm they are a quarter of the visible samples; at 6 mm participant 4's runaway cup grasp
(297 mm) is followed (27.1 mm over the six cases, 71.8 at 2 mm) and participant 2's runaway pinch
too (66.7, 139.9), but participant 1's 12 trials get worse (52.6 against 21.8: trials that
followed at 2 mm end 95-162 mm off). Single trials of a chaotic search; no spacing wins, so
2 mm stays.

**Occluder** (``occluded_px2``, off by default; ``occluder_m2`` its colour threshold): the
likelihood's treatment of the grasped object's pixels (:mod:`trackers.hand.likelihood`,
"Unmodelled occluders"), with what it was measured to do.

**Shape** (``calibrate_shape=True``): on the first frame, at the declared (or found) initial
pose, a global scale (from the found hand's size with ``--init none``: the initialisation's step
8, else from 1) and the five digits' length factors of the quadric hand are fitted to the
likelihood (:mod:`trackers.hand.shape`) and the model rebuilt with them; the first estimate's
``info.shape`` records them (the scores set them beside the true participant's). Without it,
``--init none`` goes on with the hand of the size the initialisation found (``init_size``,
default on; its scale in ``info.shape``, the digits' factors 1; ``init_size=false``: the
nominal hand). Measured with the realistic look's best setting (forearm, four synergies of the
other participants, 256 x 4, ``occluded_px2=15``, ``residual_prior=1``; one trial per case): 5,
4, 4 and 5 of participants 2-5's six trials within 15 mm, against 0, 0, 4 and 5 with the
nominal hand (scales found 0.92, 1.08, 1.005 and 1.04: the participants' 0.92, 1.085, 0.965
and 1.04; on the realistic look participant 4's scale came out 4 % large, where the model's look
gave 0.96: BENCHMARKS.md, "Shape calibration").

**Synergies** (``synergies=PATH``, a PCA model of :mod:`trackers.hand.synergies` learned from
other participants' grasps by ``grasp-testbed synergies learn``): the fingers are searched in
the first ``components`` principal directions instead of joint by joint. The five digit
partitions become one, the fingers, weighted by the whole hand's likelihood; its noise is
``synergy_sigma`` times each component's training spread per frame (at 30 fps, scaled like
the rest), plus a residual of ``residual_rad`` per joint so that a posture off the subspace
can still be reached. The particles keep all 20 angles. With ``partitioned=False`` the palm
and the synergies move together, in one partition. The refinement (step 3) then ascends over the
palm and the ``components`` coefficients (``refine_synergies``, on by default: ``2 (6 + k) + 4``
poses an iteration, 24 with four components, instead of 56); the residual off the subspace is
left to the particles. ``refine_synergies=false`` refines all 26 coordinates as without
synergies. Measured (bench/bench_synergies.py, participant 1's six grasps, model look, four
components of participants 2-5's PCA): 13.3 mm at the fingertips refined in the synergies,
27.8 refined in 26-D, 20.2 for the full filter; at the tips the cameras see 10.8, 26.2 and
16.4 mm, at those none sees 20.0, 44.6 and 31.2 (a hidden finger refined in the subspace stays
coupled to the visible ones).

``residual_prior`` (0, off, by default; 1: the training set's own Gaussian) adds to the
log-likelihood the log-density of the posture's part off the subspace: ``-residual_prior / 2 *
sum_j (c_j / s_j)^2`` over the principal directions after the first ``components``, ``c_j`` the
posture's coefficient about the training mean and ``s_j`` the training spread along it (at
least :data:`RESIDUAL_FLOOR_RAD`), in every weighting and in the refinement. Without it nothing
holds the residual: with no evidence for a digit (one the object hides) its ``residual_rad``
steps add up, and in the cup's grasp from above (participant 1, realistic look, trial 1, with
the forearm) the estimate's posture ended 680-1,900 in that sum of squares against the true
posture's 10-45 (16 directions), the hidden tips 35.5 mm off; with the prior the sum stays
10-18 and the hidden tips are 23.0 mm off (11.8 with ``occluded_px2=15``, 30.5 with that
alone). The first ``components`` directions get no prior: the postures along them are several
(the open hand, the pre-shapes, the closed grasps), not one Gaussian. On the goal's count
(participant 1, realistic look, 6 cases x 5 trials, forearm, 256 x 4, ``occluded_px2=15``,
``residual_prior=1``): 29 of 30 trials within 15 mm and no frame lost, mean fingertip error
10.5 mm (median 10.0); without the prior and the occluder term 23 of 30 (15.6, median 10.9; a
cup grasp from above ran away to 104 mm, the hand turned over during the reach). With the
model's look (no forearm; 256 x 4, ``occluded_px2=15``, ``residual_prior=1``): 23 of 30 within
10 mm (mean 9.1, median 8.7; the misses 10.0-11.1 mm but for one box grasp at 22.1); on the 12
trials 0 and 1, 10 of 12 against 8 of 12 without the prior (means 8.4 and 9.5 mm); with
``w_silhouette=0.1`` too, 25 of 30 (mean 8.7, median 8.5, the worst 12.4: the cup's and the
cylinder's grasps better, the box's worse); the same at 512 x 4, 28 of 30 (median 8.1; a box
grasp at 10.02 mm, and one that ran away to 99 mm in the reach's turn, its chamfer 16-30 px^2,
under ``lost_chamfer_px2``). There the error of the seen tips is mostly the palm's depth along
the cameras' rays: on three of the 256 x 4 trials 5-9 mm against 2 mm across, the estimate
farther than the truth, and wandering by up to 15 mm from frame to frame while the hand is
still. With ``sigma_px=2`` instead (the edge term 2.25 times sharper), 24 of 30.

Colour models: the skin and background Gaussians are fitted at the first step from that
frame's images and the declared initial pose (its silhouette eroded, the pixels well outside
it: :func:`trackers.hand.likelihood.fit_colour_models`; the report segments the first frame
by hand). The report's model stays fixed (``skin_forgetting = 1``). With ``skin_forgetting``
``lam < 1`` it adapts (section 3.1.5: "the skin colour model should adapt"): after every
tracked frame both Gaussians are sampled again at the estimate's silhouette (the skin sample
only where the models in use call it skin, the background's only where they call it
background) and blended in
with weight ``1 - lam`` (a memory of about ``1 / (1 - lam)`` frames; 0.9: a third of a second
at 30 fps). A wrong estimate teaches the model the wrong pixels, which is the price of
adapting; the studies show where it pays. Every estimate's ``info`` carries the models in use
(``skin_rg``, ``background_rg``: mean and covariance), which the scorer turns into the skin
segmentation's IoU against the true hand mask. With ``--init none`` the learned skin table is
used instead, and not adapted. Randomness: ``numpy.random.default_rng(seed)``, so a run is reproducible.

Covariance: two independent parts, added. (a) The palm's weighted spread in the last layer
(the full likelihood, before its resampling) plus that layer's diffusion kernel (the finest
step the search takes): the posterior's width around the mode the particles found. (b) The
palm's stereo localisation (:func:`palm_localisation_covariance`): three points rigid with the
palm (the wrist, the index's and the little finger's bases) located in both cameras to the
estimate's own fit, a pixel variance of ``info.chamfer_px2`` (the mean truncated squared
chamfer distance of its visible outline; at least :data:`MIN_PX2`), carried through the
cameras' projection to the palm's six coordinates. It holds what (a) misses: with tens of
particles the mode itself is off by what the outline's residual allows, and most of it along
the cameras' rays, where a pixel of disparity is millimetres of depth (on the grasp trials
5-9 mm against 2 mm across). Both are carried to the protocol's coordinates
(:func:`trackers.hand.rigid_ukf.pose_covariance`). NEES on the report's white-background
sequence (1024x768, 199 frames, 64 x 3; BENCHMARKS.md), where 6 is consistent (95 % interval
5.5-6.5 counting the frames as independent; the scorer now widens it by their correlation, to
about 4.8-7.4): with (a) alone 336 with the realistic hand and 131 with the model's look; with both
24.7 and 6.6 (6.6 consistent in the widened interval; seeds 1 and 2 gave 19.2 / 22.2 and
5.3 / 7.8). The realistic hand's overconfidence is its forearm's: that hand's forearm is skin
and in view, the quadric hand is cut at the wrist, and the palm's three points come out 8.6 px
off per coordinate (74 px^2 against the truth) where the outline's ``chamfer_px2`` says 4.5
(19.9; with the model's look 9.8 against 12.1: the allowance is right there). With the
tracker's hand given a forearm (``forearm_m=0.15``) the same sequence gives NEES 5.0 (palm
3.1 mm, keypoints 4.7 mm, was 10.7 and 6.0), but on the model's look, which has no forearm,
it loses 163 of 199 frames: the forearm stays off by default, and what the allowance would
need, evidence in the images of the palm's points' error, was not found (the skin ratio, the
particles' effective size and the refinement's gain are the same on both looks; pooling the
pixel variance over frames does not help, it is steady: 19.9 px^2 mean, 3.4 standard
deviation).
Tried offline on the same two runs (realistic / model's look) and not kept: adding the edges'
least-squares covariance at the estimate under the UKFs' pooled inflated noise
(:class:`trackers.hand.edge_measurement.NoiseHistory`, memory 0.99), 22.8 / 5.65; and with it
the pooled outer product of the estimate's Gauss-Newton offset from that fit (memory 0.9),
19.5 / 4.85: the offset does not follow the palm's error (at frame 120 the palm is 24 mm off
along x and the offset says 2 mm the other way), the digits' angles absorbing it. Chosen on those two runs' results,
offline, among other point sets for (b): adding the middle fingertip gave 53 and 21.8, the
five fingertips 80 and 30.5, adding the thumb's base 29 and 8.0 (the digits' points move with
their own angles, which the palm's coordinates do not hold); one point (the wrist) triangulated,
with the rotation's variance from the lever arm to the palm's middle, 26.7 and 12.0. Tried
before and not kept, on the same runs: the covariance widened by the spread of the tracker's
own last 16 estimates about a straight-line fit (covariance matching, no truth used) brings
the NEES to 59 and 23; the likelihood's own curvature (a quadratic fitted by least squares to
the fused log-likelihood over the palm's 6 coordinates at the estimate, 85 poses, steps half
the dynamics' noise; its inverse curvature as the covariance) 973 and 2299: the weights
``w_edge`` and ``w_silhouette``, chosen for the probe's peaks and the search, make the
likelihood about 160 times sharper (in variance) than the estimate's error with the model's
look; ukf-hand's edge measurement at the estimate (its edges' information, the part-wise
inflated noise of :func:`trackers.hand.edge_measurement.inflated_noise_by_part`, the
frame-to-frame factor, the last frame's covariance plus the dynamics' noise as the prior, and
the estimate's own Gauss-Newton offset from the edges' least-squares pose) 19,000 and 40,000:
some 300 edges pin a fitted pose to a fraction of a millimetre, but the particle filter's
estimate is no edge fit, and the nearest edges it finds 5 mm off are often other edges. The
localisation treats the three points' errors as independent; they are not (one outline fit
places them all), which is why it is an allowance for the fit's residual rather than a
derivation of the mode's error. Where the points in view do not fix the six coordinates (the
palm out of both images), (b) is left out and ``info.localisation`` says ``unconstrained``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..filters.particle import (RESAMPLERS, annealing_exponent, effective_sample_size, normalise_log_weights,
                                weighted_mean_cov)
from ..geometry.quadric import GeometryError
from ..protocol import Estimate, Lost
from ..registry import register
from models.hand.spec import DIGITS

from .likelihood import OCCLUDER_M2, HandLikelihood, fit_colour_models, forearm_in_view, frame_evidence
from .model import SPACING_M, QuadricHand, checked_forearm
from .outline import hand_outline
from .refine import coordinate_ascent
from .autoinit import AutoInitialiser, has_declared_pose, skin_table_of, try_initialise
from .rigid_ukf import euler_jacobian, pose_covariance, pose_matrix, pose_vector

N_DOF = 26
#: the least spread (rad) the residual prior assumes along a principal direction: the training's
#: last directions spread 0.007-0.009 rad, less than one participant's hand differs from another's
#: (participant 1's true postures reach 4 of those spreads there, 3 of this floor)
RESIDUAL_FLOOR_RAD = 0.01
#: the least squared pixel error assumed of a localised point (px^2): half a pixel squared, so
#: that a chamfer of zero does not make the palm's position exact
MIN_PX2 = 0.25


def palm_localisation_covariance(cameras, pose6, R0, points_hand, sigma_px2: float, step: float = 1e-5) -> np.ndarray:
    """(6, 6) the covariance, over the state's palm coordinates ``pose6`` (position, Euler
    angles relative to ``R0``: :func:`trackers.hand.rigid_ukf.pose_matrix`), of locating the
    points ``points_hand`` (K, 3; hand frame) in every camera to an isotropic pixel error of
    variance ``sigma_px2``: the inverse of the information ``sum_k J_k^T J_k / sigma_px2``, with
    ``J_k`` the (2, 6) Jacobian of point k's pixel (through the lens) in a camera over the six
    coordinates (central differences of ``step``). A point outside a camera's image (or behind
    it, or beyond its lens) gives no rows there; a point hidden behind something in the image
    still does (what hides it is not known here). Stereo triangulation's geometry is in it:
    the depth along the rays is known to about ``Z / baseline`` times worse than across them.
    Module docstring, "Covariance". Raises ValueError when the points in view do not fix all six coordinates."""
    x0 = np.asarray(pose6, float)
    P = np.asarray(points_hand, float)
    D = np.zeros((2 * 6, 6))
    D[np.arange(6) * 2, np.arange(6)] = step
    D[np.arange(6) * 2 + 1, np.arange(6)] = -step
    W = pose_matrix(x0 + D, R0)  # (12, 4, 4): +-step along each coordinate
    X = W[:, None, :3, :3] @ P[None, :, :, None]
    X = X[..., 0] + W[:, None, :3, 3]  # (12, K, 3)
    info = np.zeros((6, 6))
    at = pose_matrix(x0, R0)
    for cam in cameras:
        seen = cam.in_image(cam.project(P @ at[:3, :3].T + at[:3, 3])[0])  # (K,) NaN pixels are out
        uv = cam.project(X[:, seen])[0]  # (12, k, 2)
        J = (uv[0::2] - uv[1::2]) / (2 * step)  # (6, k, 2): d pixel / d coordinate
        J = J.transpose(1, 2, 0).reshape(-1, 6)  # (2k, 6)
        J = J[np.isfinite(J).all(1)]
        info += J.T @ J / float(sigma_px2)
    if np.linalg.matrix_rank(info, tol=1e-9 * max(np.abs(info).max(), 1e-300)) < 6:
        raise ValueError("palm_localisation_covariance: the points in view do not fix the palm's six coordinates")
    return np.linalg.inv(info)


@register("pf-hand")
class HandPF:
    """See the module docstring; the parameters are its named constants, and those of
    :class:`trackers.hand.likelihood.HandLikelihood` (``tau_px2``, ``sigma_px``, ``w_edge``,
    ``w_silhouette``, ``stride``) and of :func:`trackers.hand.likelihood.frame_evidence`
    (``factor``: the silhouette's block size)."""

    kind = "hand"
    needs = "hand"
    #: parameters added after studies were run, at their as-before values (:func:`sim.harness.study._settings_key`)
    KEY_NEUTRAL = {"forearm_m": 0.0, "lost_skin_ratio": None, "forearm_spacing_m": SPACING_M, "residual_prior": 0.0,
                   "forearm_auto_m": 0.0}

    def __init__(self, particles: int = 64, layers: int = 3, *, partitioned: bool = True, survival: float = 0.5,
                 sigma_m: float = 0.004, sigma_rad: float = 0.04, sigma_joint_rad: float = 0.08, velocity_gain: float = 0.5,
                 shrink: float = 0.5, resample: str = "systematic", tau_px2: float = 100.0, sigma_px: float = 3.0,
                 w_edge: float = 40.0, w_silhouette: float = 0.02, stride: int = 3, factor: int = 4,
                 lost_chamfer_px2: float = 40.0, lost_frames: int = 3, recover_scale: float = 3.0, final_beta_one: bool = True, roi_margin_m: float = 0.06, pivot_m: float = 0.045,
                 reanchor: bool = True, synergies: str | None = None, components: int = 4,
                 synergy_sigma: float = 0.1, residual_rad: float = 0.01, skin_forgetting: float = 1.0,
                 calibrate_shape: bool = False, init_size: bool = True, motion_noise: float = 1.0, refine: int = 6,
                 refine_step: float = 0.5, refine_synergies: bool = True, occluded_px2: float | None = None,
                 occluder_m2: float = OCCLUDER_M2, forearm_m: float = 0.0, lost_skin_ratio: float | None = None,
                 forearm_spacing_m: float = SPACING_M, residual_prior: float = 0.0, forearm_auto_m: float = 0.0,
                 seed: int = 0):
        if resample not in RESAMPLERS:
            raise ValueError(f"pf-hand: unknown resampling scheme {resample!r} (one of: {', '.join(RESAMPLERS)})")
        if int(particles) < 2 or int(layers) < 1:
            raise ValueError(f"pf-hand: needs at least 2 particles and 1 layer (got {particles}, {layers})")
        self.params = dict(particles=int(particles), layers=int(layers), partitioned=bool(partitioned), survival=survival,
                           sigma_m=sigma_m, sigma_rad=sigma_rad, sigma_joint_rad=sigma_joint_rad,
                           velocity_gain=velocity_gain, shrink=shrink, resample=resample, tau_px2=tau_px2,
                           sigma_px=sigma_px, w_edge=w_edge, w_silhouette=w_silhouette, stride=int(stride),
                           factor=int(factor), lost_chamfer_px2=lost_chamfer_px2, lost_frames=int(lost_frames),
                           recover_scale=recover_scale, final_beta_one=bool(final_beta_one), roi_margin_m=roi_margin_m,
                           pivot_m=pivot_m, reanchor=bool(reanchor), synergies=synergies, components=int(components),
                           synergy_sigma=synergy_sigma, residual_rad=residual_rad, skin_forgetting=skin_forgetting,
                           calibrate_shape=bool(calibrate_shape), init_size=bool(init_size),
                           motion_noise=float(motion_noise), refine=int(refine),
                           refine_step=float(refine_step), refine_synergies=bool(refine_synergies),
                           occluded_px2=None if occluded_px2 is None else float(occluded_px2),
                           occluder_m2=float(occluder_m2), forearm_m=float(forearm_m),
                           lost_skin_ratio=None if lost_skin_ratio is None else float(lost_skin_ratio),
                           forearm_spacing_m=float(forearm_spacing_m), residual_prior=float(residual_prior),
                           forearm_auto_m=float(forearm_auto_m), seed=int(seed))
        if int(refine) < 0 or not refine_step > 0:
            raise ValueError(f"pf-hand: refine must be >= 0 and refine_step > 0 (got {refine}, {refine_step})")
        if not 0.0 <= skin_forgetting <= 1.0:
            raise ValueError(f"pf-hand: skin_forgetting must be in [0, 1] (1: the fixed model), got {skin_forgetting}")
        if lost_skin_ratio is not None and not w_silhouette > 0:
            raise ValueError("pf-hand: lost_skin_ratio needs the silhouette term (w_silhouette > 0)")
        if not forearm_spacing_m > 0:
            raise ValueError(f"pf-hand: forearm_spacing_m must be > 0, got {forearm_spacing_m}")
        if not residual_prior >= 0:
            raise ValueError(f"pf-hand: residual_prior must be >= 0 (0: none), got {residual_prior}")
        if residual_prior and synergies is None:
            raise ValueError("pf-hand: residual_prior needs synergies=PATH (the prior is the synergies' training spread)")
        self.model = QuadricHand(forearm_m=checked_forearm("pf-hand", forearm_m), forearm_spacing_m=forearm_spacing_m)
        self.limits = self.model.spec.limits_rad
        self.likelihood = HandLikelihood(self.model, **self._likelihood_kw())
        self.nominal = (self.model, self.likelihood)  # restored by reset: a shape found is the sequence's
        self.with_forearm = None  # forearm_auto_m: the hand with a forearm, used where the first frame shows one
        if forearm_auto_m:
            if forearm_m:
                raise ValueError("pf-hand: forearm_auto_m decides the forearm itself; give it or forearm_m, not both")
            arm = QuadricHand(forearm_m=checked_forearm("pf-hand", forearm_auto_m), forearm_spacing_m=forearm_spacing_m)
            self.with_forearm = (arm, HandLikelihood(arm, **self._likelihood_kw()))
        self.sigma = np.r_[[sigma_m] * 3, [sigma_rad] * 3, [sigma_joint_rad] * 20]
        palm = (None, np.arange(6))
        digits = [(1 + k, 6 + 4 * k + np.arange(4)) for k in range(5)]
        self.partitions = [palm] + digits if partitioned else [(None, np.arange(N_DOF))]
        self.synergy = None
        if synergies is not None:  # the fingers move in the synergies' subspace (module docstring)
            from .synergies import PCASynergies, load_synergies

            model = load_synergies(synergies)
            if not isinstance(model, PCASynergies):
                raise ValueError(f"pf-hand: synergies={synergies}: the reduced filter needs a PCA model (--kind pca)")
            if not 1 <= int(components) <= 20:
                raise ValueError(f"pf-hand: components must be 1..20, got {components}")
            k = int(components)
            self.synergy = (model.basis[:k], synergy_sigma * model.std[:k])
            # the residual's prior: the training spread along the directions after the k-th
            self.residual = (model.mean, model.basis[k:], np.maximum(model.std[k:], RESIDUAL_FLOOR_RAD))
            self.partitions = [palm, (None, "synergies")] if partitioned else [(None, "all-synergies")]

    def reset(self, rig, init):
        """``rig``: the calibrated stereo rig; ``init``: ``world_from_hand`` (4, 4),
        ``joints_rad`` (20,) and ``time_s`` of the first frame (a manual initialisation, as
        the report's tracker), or, for ``--init none``, only ``skin_model``: a learned skin
        histogram with which the first step finds the hand itself
        (:class:`trackers.hand.autoinit.AutoInitialiser`) and the silhouette term is scored
        (instead of the Gaussians fitted at a declared pose)."""
        declared = has_declared_pose(init)
        table = None if declared else skin_table_of(self.name, init)  # neither: a ValueError, before anything
        self.cams = list(rig.cameras)
        self.rng = np.random.default_rng(self.params["seed"])
        self.skin_table = (init or {}).get("skin_model")
        self.colours = None
        self.bad, self.lost = 0, False
        self.auto = None
        self.shape, self.shape_reported = None, False
        self.model, self.likelihood = self.nominal
        self.base_model = self.nominal[0]  # the unscaled hand in use (with the forearm where one was found)
        self.forearm_found = None  # forearm_auto_m's decision and its evidence, reported with the first estimate
        self.init_scale = 1.0  # the automatic initialisation's size, where the shape calibration starts
        if declared:
            self._start(np.asarray(init["world_from_hand"], float)[None], np.asarray(init["joints_rad"], float)[None],
                        float(init["time_s"]))
        else:
            self.auto = AutoInitialiser(self.likelihood, table, factor=self.params["factor"])
            self.t = None

    def _start(self, W, q, time_s, best: int = 0):
        """Particles at the poses ``W`` (K, 4, 4), ``q`` (K, 20) (repeated to the particle count),
        the estimate at pose ``best``, at rest."""
        self.R0 = W[best, :3, :3].copy()
        X = np.column_stack([pose_vector(W, self.R0), self.clip(q)])
        self.mean, self.velocity = X[best].copy(), np.zeros(N_DOF)
        self.X = X[np.arange(self.params["particles"]) % len(X)]
        self.t = time_s

    def clip(self, joints) -> np.ndarray:
        """Joint angles (..., 20) clipped to the participant's limits."""
        return np.clip(joints, self.limits[:, 0], self.limits[:, 1])

    def _loglik(self, ev, X, part):
        ll = self.likelihood.loglik(ev, X[:, 6:], pose_matrix(X[:, :6], self.R0), part=part)
        if self.params["residual_prior"]:
            ll = ll + self.params["residual_prior"] * self.residual_logprior(X[:, 6:])
        return ll

    def residual_logprior(self, joints_rad) -> np.ndarray:
        """(N,) the log-density, up to a constant, of the fingers' postures ``joints_rad`` (N, 20)
        off the synergies' subspace: ``-1/2 sum_j (c_j / s_j)^2`` over the principal directions
        ``j`` after the first ``components``, ``c_j`` the posture's coefficient about the training
        mean, ``s_j`` the training spread along it (at least :data:`RESIDUAL_FLOOR_RAD`). Module
        docstring, "Synergies"."""
        mean, basis, std = self.residual
        return -0.5 * ((((joints_rad - mean) @ basis.T) / std) ** 2).sum(-1)

    def step(self, frame):
        p = self.params
        cams = frame.rig.cameras if frame.rig is not None else self.cams
        images = list(frame.images.values())
        if self.auto is not None:
            return self._initialise(frame, cams, images)
        dt = float(frame.time_s) - self.t
        self.t = float(frame.time_s)
        try:
            first = self.colours is None and self.skin_table is None
            if first and self.with_forearm is not None:
                self._decide_forearm(cams, images)
            if first:
                self.colours = fit_colour_models(self.model, cams, images, joints_rad=self.mean[6:],
                                                 world_from_hand=pose_matrix(self.mean[:6], self.R0))
            if p["calibrate_shape"] and self.shape is None:
                self._calibrate(cams, images, p)
            if p["reanchor"]:
                self._reanchor()
            skin, bg = self.colours if self.colours is not None else (None, None)
            ev = frame_evidence(images, cams, skin=skin, background=bg, skin_table=self.skin_table, factor=p["factor"],
                                rois=self._rois(cams, dt, p), occluder_m2=self._occluder_m2())
            out = self._filter(ev, dt, p)
            if isinstance(out, Estimate) and self.forearm_found is not None:
                out.info["forearm"], self.forearm_found = self.forearm_found, None
            if isinstance(out, Estimate) and self.shape is not None and not self.shape_reported:
                out.info["shape"] = self.shape
                self.shape_reported = True
            if self.colours is not None and isinstance(out, Estimate):
                if p["skin_forgetting"] < 1.0:
                    self._adapt_colours(cams, images, out, p["skin_forgetting"])
                out.info.update(self._colour_info())
            return out
        except GeometryError as e:  # a particle set that ran into the camera: a divergence, reported as lost
            self.lost = True
            return Lost(f"diverged: {e}")

    def _decide_forearm(self, cams, images):
        """``forearm_auto_m``: on the first frame at the declared pose, the hand with the forearm
        when the image shows skin where the forearm would lie
        (:func:`trackers.hand.likelihood.forearm_in_view`), else the hand alone; the decision and
        its evidence go into the first estimate's ``info.forearm``."""
        found, share, n = forearm_in_view(self.nominal[0], self.with_forearm[0], cams, images, joints_rad=self.mean[6:],
                                          world_from_hand=pose_matrix(self.mean[:6], self.R0))
        self.model, self.likelihood = self.with_forearm if found else self.nominal
        self.base_model = self.model
        self.forearm_found = {"found": bool(found), "skin_share": None if not np.isfinite(share) else share,
                              "pixels": n, "forearm_m": self.params["forearm_auto_m"] if found else 0.0}

    def _calibrate(self, cams, images, p):
        """Shape calibration on this (the first) frame at the current estimate
        (:func:`trackers.hand.shape.calibrate_shape`, coarse to fine: the silhouette in the
        filter's blocks, then at full resolution); the model and the likelihood are rebuilt
        with the scaled hand."""
        from .shape import calibrate_shape

        skin, bg = self.colours if self.colours is not None else (None, None)
        evidence = {f: [frame_evidence(images, cams, skin=skin, background=bg, skin_table=self.skin_table, factor=f,
                                       occluder_m2=self._occluder_m2())] for f in {p["factor"], 1}}
        self.shape = calibrate_shape(evidence[p["factor"]], [(pose_matrix(self.mean[:6], self.R0), self.mean[6:])],
                                     self.model, likelihood_kw=self._likelihood_kw(), start_scale=self.init_scale,
                                     fine_evidence=evidence[1] if p["factor"] != 1 else None)
        self._resize(self.shape["scale"], self.shape["digit_length"])

    def _resize(self, scale: float, digit_length: dict):
        """The model and the likelihood rebuilt with the nominal hand scaled (:func:`trackers.hand.shape.shaped_model`)."""
        from .shape import shaped_model

        self.model = shaped_model(self.base_model, scale, digit_length)
        self.likelihood = HandLikelihood(self.model, **self._likelihood_kw())

    def _likelihood_kw(self) -> dict:
        """The likelihood's parameters (:class:`trackers.hand.likelihood.HandLikelihood`) of this tracker."""
        p = self.params
        return dict(tau_px2=p["tau_px2"], sigma_px=p["sigma_px"], w_edge=p["w_edge"], w_silhouette=p["w_silhouette"],
                    stride=p["stride"], occluded_px2=p["occluded_px2"])

    def _occluder_m2(self):
        """The evidence's occluder threshold: None (no occluder map) when the likelihood does not use one."""
        return None if self.params["occluded_px2"] is None else self.params["occluder_m2"]

    def _adapt_colours(self, cams, images, est, lam):
        """The adaptive skin model (module docstring): this frame's skin and background
        Gaussians, sampled at the estimate's silhouette (each sample gated by the models in
        use: :func:`trackers.hand.likelihood.fit_colour_models`), blended into the running ones with
        forgetting factor ``lam`` (moments: ``m = lam m + (1 - lam) m_obs``, the covariance
        about the new mean likewise)."""
        from ..observation.skin import ColourGaussian

        try:
            seen = fit_colour_models(self.model, cams, images, joints_rad=est.joints_rad, world_from_hand=est.world_from_hand,
                                     gate=self.colours)
        except ValueError:  # too few pixels inside the silhouette: keep the model
            return
        blended = []
        for old, obs in zip(self.colours, seen):
            m = lam * old.mean + (1 - lam) * obs.mean
            C = lam * (old.cov + np.outer(old.mean - m, old.mean - m)) + (1 - lam) * (obs.cov + np.outer(obs.mean - m, obs.mean - m))
            blended.append(ColourGaussian(m, C))
        self.colours = tuple(blended)

    def _colour_info(self) -> dict:
        """The colour models in use (rg mean and covariance of skin and background), so that a
        scorer can measure the skin segmentation they give (``skin_iou`` in the scores)."""
        skin, bg = self.colours
        return {"skin_rg": [*map(float, skin.mean), *map(float, skin.cov.ravel())],
                "background_rg": [*map(float, bg.mean), *map(float, bg.cov.ravel())]}

    def _initialise(self, frame, cams, images):
        """``--init none``: the automatic initialisation on this frame; its best hypothesis is
        the estimate and the filter starts there as from a declared pose (its covariance: the
        spread of the search's particles within 2 cm of it, plus a kernel). Lost (and tried
        again on the next frame) when the hand is not found."""
        res = try_initialise(self.auto, cams, images, self.rng)
        if isinstance(res, Lost):
            return res
        self.auto = None
        if self.params["init_size"] and res.scale != 1.0 and not self.params["calibrate_shape"]:
            self._resize(res.scale, {})
            self.shape = {"scale": float(res.scale), "digit_length": {d: 1.0 for d in DIGITS}}
        # the best hypothesis alone, as a declared pose: the search's other seeds (a hand turned over,
        # one a few centimetres off) kept as particles made the first frames' mean a blend of modes
        self._start(res.world_from_hand[:1], res.joints_rad[:1], float(frame.time_s))
        self.init_scale = res.scale if self.params["init_size"] else 1.0
        best = np.column_stack([pose_vector(res.particles_W, self.R0), self.clip(res.particles_q)])
        # its own mode's particles (of the nominal hand: after a change of size, step 8, the leader may
        # lie more than 2 cm from all of them, and the covariance is the kernel's alone)
        near = best[np.linalg.norm(best[:, :3] - self.mean[:3], axis=1) < 0.02]
        cov = (np.cov(near[:, :6].T) if len(near) > 6 else 0.0) + np.diag((self.sigma[:6] * 0.5) ** 2)
        info = {"initialisation": res.info | {"hypotheses": len(res.loglik), "best_loglik": float(res.loglik[0])}}
        if self.shape is not None:  # the size found: the keypoints of this estimate already go through it
            info["shape"] = self.shape
            self.shape_reported = True
        return Estimate(res.world_from_hand[0], self.mean[6:].copy(), pose_covariance(self.mean[3:6], cov), None, None,
                        info)

    def _rois(self, cams, dt, p):
        """Per camera the pixel box the particles can reach this frame: the outline of the
        predicted mean widened by ``roi_margin_m`` (metres at the hand's depth; doubled while
        the track is lost) plus the predicted motion."""
        x = self.mean + p["velocity_gain"] * self.velocity * dt
        q, W = x[6:], pose_matrix(x[:6], self.R0)
        bodies = self.model.body_poses(q, W)
        out = []
        for cam in cams:
            o = hand_outline(self.model, cam, q, world_from_hand=W, occlusion=False, subset=self.likelihood.samples(),
                             bodies=bodies)
            uv = o.uv_px[0][o.valid[0]]
            if not len(uv):
                out.append(None)
                continue
            z = float(np.median(o.depth_m[0][o.valid[0]]))
            m = p["roi_margin_m"] * (2 if self.lost else 1) * cam.K[0, 0] / max(z, 1e-3)
            out.append((uv[:, 0].min() - m, uv[:, 1].min() - m, uv[:, 0].max() + m, uv[:, 1].max() + m))
        return out

    def _pivot_shift(self, before, after) -> np.ndarray:
        """(N, 3) the translation that keeps the pivot (``pivot_m`` along the palm's x axis
        from the wrist: the palm's middle) where it was when the rotation changed from
        ``before`` to ``after`` (N, 6): the palm's rotation noise turns the hand about its
        middle, not about the wrist, so that a rotation does not also swing the fingertips
        by centimetres (the position and the rotation noise are then nearly independent)."""
        c = np.array([self.params["pivot_m"], 0.0, 0.0])
        Ra, Rb = pose_matrix(before)[:, :3, :3], pose_matrix(after)[:, :3, :3]
        return (self.R0 @ (Ra - Rb)) @ c

    def _reanchor(self):
        """The Euler angles' reference moved to the estimate (:func:`trackers.hand.rigid_ukf.reanchor`):
        every particle's rotation re-expressed exactly, the velocity's angular part by the
        Jacobian at the mean."""
        theta = self.mean[3:6].copy()
        R0 = self.R0 @ Rotation.from_euler("XYZ", theta).as_matrix()
        R = self.R0 @ Rotation.from_euler("XYZ", self.X[:, 3:6]).as_matrix()
        self.X[:, 3:6] = Rotation.from_matrix(R0.T @ R).as_euler("XYZ")
        self.velocity[3:6] = euler_jacobian(theta) @ self.velocity[3:6]
        self.mean[3:6] = 0.0
        self.R0 = R0

    def _pivoted(self, P, x):
        """Poses ``P`` (M, n >= 6), each a move from ``x`` (n,), with the palm's rotation turned
        about the pivot (:meth:`_pivot_shift`); the columns after the palm's 6 as given."""
        P = P.copy()
        if self.params["pivot_m"]:
            P[:, :3] += self._pivot_shift(np.repeat(x[None, :6], len(P), 0), P[:, :6])
        return P

    def _moved(self, P, x):
        """Poses ``P`` (M, 26), each a move from ``x`` (26,), made valid: the palm's rotation
        turned about the pivot (:meth:`_pivoted`), the joint angles clipped."""
        P = self._pivoted(P, x)
        P[:, 6:] = self.clip(P[:, 6:])
        return P

    def _refine_in_synergies(self, ev, mean, p) -> dict:
        """The refinement (step 3) over the palm's 6 coordinates and the synergies' ``k``
        coefficients about the mean's fingers, ``2 (6 + k) + 4`` poses an iteration instead of
        56 (module docstring, "Synergies"). Steps: ``refine_step`` times the palm's and the
        synergies' noise per frame; a move of the fingers is ``mean + c @ basis``, clipped to
        the joint limits. Returns :func:`coordinate_ascent`'s dict with ``x`` the full pose."""
        B, sig = self.synergy
        k = len(sig)

        def full(Y):
            P = np.empty((len(Y), N_DOF))
            P[:, :6] = Y[:, :6]
            P[:, 6:] = self.clip(mean[6:] + Y[:, 6:] @ B)
            return P

        y0 = np.r_[mean[:6], np.zeros(k)]
        steps = np.r_[self.sigma[:6], sig] * p["refine_step"]
        r = coordinate_ascent(lambda Y: self._loglik(ev, full(Y), None), y0, steps, p["refine"], self._pivoted)
        return {**r, "x": full(r["x"][None])[0]}

    def _filter(self, ev, dt, p):
        rng, N = self.rng, p["particles"]
        wide = p["recover_scale"] if self.lost else 1.0
        layers = p["layers"] + (1 if self.lost else 0)
        step_sigma = self.sigma * np.sqrt(max(dt, 1e-6) * 30.0) * wide
        frame_scale = step_sigma[0] / self.sigma[0]  # the frame's time and recovery factor
        if p["motion_noise"] > 0:  # the palm's noise grows with its estimated motion (module docstring)
            step_sigma[:6] = np.hypot(step_sigma[:6], p["motion_noise"] * np.abs(self.velocity[:6]) * dt)
        X = self.X + p["velocity_gain"] * self.velocity * dt
        ess = []
        for m in range(layers):
            for part, dims in self.partitions:
                # a partition's noise just before its own weighting (partitioned sampling): the
                # palm is chosen while the digits keep their previous angles, and so on
                synergy = isinstance(dims, str)
                moves_palm = part is None and (not synergy or dims == "all-synergies")
                before = X[:, :6].copy() if moves_palm else None
                scale = p["shrink"] ** m * frame_scale
                if synergy:  # the fingers along the synergies, plus a small residual per joint
                    B, sig = self.synergy
                    X[:, 6:] += (rng.normal(size=(N, len(sig))) * sig * scale) @ B \
                        + rng.normal(size=(N, 20)) * p["residual_rad"] * scale
                    if dims == "all-synergies":
                        X[:, :6] += rng.normal(size=(N, 6)) * step_sigma[:6] * p["shrink"] ** m
                else:
                    noise = rng.normal(size=(N, len(dims))) * step_sigma[dims] * p["shrink"] ** m
                    X[:, dims] += noise
                X[:, 6:] = self.clip(X[:, 6:])
                if before is not None and p["pivot_m"]:
                    X[:, :3] += self._pivot_shift(before, X[:, :6])
                ll = self._loglik(ev, X, part)
                beta = 1.0 if m == layers - 1 and p["final_beta_one"] else annealing_exponent(ll, p["survival"])
                logw = normalise_log_weights(beta * ll)
                ess.append(float(effective_sample_size(logw)))
                if m == layers - 1 and moves_palm:  # the palm's spread under the last layer's weights
                    kernel = (step_sigma[:6] * p["shrink"] ** m) ** 2
                    cov = weighted_mean_cov(X[:, :6], logw)[1] + np.diag(kernel)
                X = X[RESAMPLERS[p["resample"]](np.exp(logw), rng)]
        mean = X.mean(0)
        mean[6:] = self.clip(mean[6:])
        refined = None
        if p["refine"]:  # local ascent from the mean; the particles move with it (module docstring)
            if self.synergy is not None and p["refine_synergies"]:
                refined = self._refine_in_synergies(ev, mean, p)
            else:
                refined = coordinate_ascent(lambda P: self._loglik(ev, P, None), mean, self.sigma * p["refine_step"],
                                            p["refine"], self._moved)
            X = X + (refined["x"] - mean)
            X[:, 6:] = self.clip(X[:, 6:])
            mean = refined["x"]
        self.velocity = (mean - self.mean) / dt if dt > 0 else np.zeros(N_DOF)
        self.mean, self.X = mean, X
        W = pose_matrix(mean[:6], self.R0)
        t = self.likelihood.terms(ev, mean[None, 6:], W[None])
        vis = t["visible"][0]
        chamfer = float((t["chamfer"][0] * vis).sum() / vis.sum()) if vis.sum() else float(p["tau_px2"])
        blocks = float(t["blocks"][0].sum())
        skin = float(t["silhouette"][0].sum() / (blocks * p["factor"] ** 2)) if blocks else None
        off_skin = p["lost_skin_ratio"] is not None and (skin is None or skin < p["lost_skin_ratio"])
        self.bad = self.bad + 1 if chamfer > p["lost_chamfer_px2"] or off_skin else 0
        info = {"chamfer_px2": chamfer, "visible_samples": int(vis.sum()), "layers": layers,
                "ess_min": min(ess), "ess_mean": float(np.mean(ess)), "skin_ratio": skin}
        if refined is not None:
            info["refine_gain"] = refined["value"] - refined["start"]
        if self.bad >= p["lost_frames"] or (self.lost and self.bad):
            self.lost = True
            self.velocity = np.zeros(N_DOF)
            why = f"the estimate's outline is {np.sqrt(chamfer):.1f} px from the edges (rms, truncated)"
            if off_skin:
                why = f"the estimate covers {'no skin' if skin is None else f'pixels of skin log-ratio {skin:.2f}'}; {why}"
            return Lost(f"{why} for {self.bad} frames")
        self.lost = False
        try:  # the palm's stereo localisation to the outline's own chamfer (module docstring, "Covariance")
            cov = cov + palm_localisation_covariance([e.camera for e in ev], mean[:6], self.R0, self._palm_points(),
                                                     max(chamfer, MIN_PX2))
        except ValueError:  # the points out of view: the particles' spread alone
            info["localisation"] = "unconstrained"
        return Estimate(W, mean[6:].copy(), pose_covariance(mean[3:6], cov), None, None, info)

    def _palm_points(self) -> np.ndarray:
        """(3, 3) the points rigid with the palm whose stereo localisation bounds the palm's
        covariance (module docstring, "Covariance"): the wrist (the hand frame's origin) and the
        index's and the little finger's bases, in the hand frame of the model in use."""
        spec = self.model.spec
        return np.array([np.zeros(3), spec.digit("index").base_m, spec.digit("little").base_m], float)
