"""The report's UKF with the hand's 20 joint angles in its state (section 3.1.5: the UKF
"applied without any modifications to rigid and articulated models"): ``ukf-hand``.

State: the 26 pose coordinates ``[x, y, z, theta_x, theta_y, theta_z, q_1 .. q_20]`` (the
palm's position, its rotation as intrinsic x-y-z Euler angles relative to a reference
orientation moved to the estimate every frame, as in :mod:`trackers.hand.rigid_ukf`, and the joint angles in
:data:`models.hand.spec.JOINT_NAMES` order) and their rates: 52 numbers. Dynamics: constant
velocity driven by white acceleration, per coordinate the discretised block
``q [[dt^3/3, dt^2/2], [dt^2/2, dt]]`` with spectral densities ``q_translation`` (m^2/s^3),
``q_rotation`` and ``q_joint`` (rad^2/s^3). Constant velocity rather than the rigid tracker's
constant acceleration (3.136): the grasp's fingers start and stop within a few frames, which
an acceleration state follows late and overshoots, and it keeps the state at 52 (105 sigma
points instead of 157).

Joint limits (the participant's range of motion, :attr:`models.hand.spec.HandSpec.limits_rad`)
are respected by clipping the means: the predicted and the updated mean's angles are clipped
to the limits; the sigma points are drawn and projected unclipped (the quadric hand draws
any angle). Clipping the sigma points themselves (the "projected sigma points" of
constrained unscented filters) was tried first and biased the mean away from every limit the
hand rests at: the open hand's straight fingers, at their extension limits, flexed by a
degree per frame while the hand stood still. A truncated update would need the limits in the
measurement, which gains little where the edges pin the fingers. So the estimate is always a
hand the participant can make; the covariance is left as the filter made it.

Observation: the rigid tracker's edges (:mod:`trackers.hand.edge_measurement`) with the hand
drawn at the predicted mean's joint angles, each sigma point projected with its own: the
fingers are measured by the same edge offsets as the palm. The edge search's
derivative-of-Gaussian scale is 0.7 px, not the rigid tracker's 1.5 px: at the true pose of a
rendered grasp (the model's own appearance, grasp-lab rig, 640x480) the 1.5 px kernel finds
the edges 0.8 px inside the outline on average (1.1 px on the palm: shading and the fingers'
edges next to the palm's pull the response's peak inwards), 0.7 px 0.2 px; with 20 joint
angles free, such a bias is absorbed as flexion (the fingers drifted 1 degree per frame while
the hand stood still). An edge offset beyond ``gate`` standard deviations of its predicted
distribution is left out. Lost track as in the rigid tracker (too few edges found, the
normalised innovation or the residuals' spread too large for ``lost_frames`` frames; claimed
again after ``lost_frames`` frames that fit, coasting at the last pose meanwhile:
:mod:`trackers.hand.track_health`).

The rigid tracker's honest covariance (``inflate``, ``inflate_time``, ``noise_memory``:
:mod:`trackers.hand.rigid_ukf`): the covariance reported is the error covariance of this
filter's gain under the residuals' correlation (along the outline and from frame to frame) and
size, their statistics pooled over the past frames (``noise_memory`` 0.98, about 50 frames:
:class:`trackers.hand.edge_measurement.NoiseHistory`), carried beside the filter's own, which
alone sets the gain. On the report's white-background sequence (1024x768, 199 frames; the
interval of the mean 5.5-6.5 counting the frames as independent, about 4.7-7.5 as the scorer now
widens it by their correlation) the NEES, realistic hand / model's look: 6.07 / 0.28 (the
realistic hand consistent; the model's look underconfident: there the palm is within 1.5 mm
while the digits drift, 14 mm, and their residuals widen the palm's covariance through the
gain); at memory 0.99 5.17 / 0.25; part by part 3.9 at 0.99 and 12.7 / 0.41 at 0.95. The memory and the two
switches below were chosen on those runs. On the study's cup grasp at 1024x768 (12 frames
tracked) 8.2 where one frame's statistics gave 22.8; on bench_hand_trackers' curve sequence (the
cylinder grasp with the model's look, 119 frames, the palm 27 mm off as the fingers close) 170
where one frame's statistics with the parts' split and the NIS scaling give 810 (overconfident
both: the error there is the tracker's, not the edges' noise). Part by part (``inflate_parts``, off by
default) the inflated noise of every residual is computed over its own part's residuals (the
palm, each digit: :func:`trackers.hand.edge_measurement.inflated_noise_by_part`) and the NIS
scaling is the palm's residuals' alone (:func:`trackers.hand.edge_measurement.part_nis`); the
NIS scaling (``inflate_nis``, off by default) multiplies the covariance by the frame's NIS per
degree of freedom where it is above 1. With one frame's statistics both were on (NEES 9.9 on
the realistic hand, 4.35 with the model's look, rerun on the same code before this change: BENCHMARKS.md's
earlier 5.4 was from an older run; whole measurement 22.6 and 1.6, part by part
without the NIS scaling 43.8 and 5.6); with the pooled noise the NIS scaling counts the
residuals' size twice (4.3 and 0.9 at memory 0.9) and the parts' split moves the realistic hand
under the interval (above). It changes no estimate.
The first version replaced the filter's covariance by it, and was off by default:
the larger covariance made the next gain larger, and over 20 finger angles that the edges pin
only loosely the filter diverged within a few frames (193 of 199 frames lost on the report's
white-background sequence). Measured on the baseline's cylinder grasp (2.4 s, the model's
appearance, tests/baselines; one frame's statistics): NEES 43.4 part by part, 33.3 with the whole measurement's noise
(first measured 34.7; 37.7 without the frame-to-frame term, 281 without either), the same 19.6 mm
keypoint error: where the fingers move and the palm is 13 mm off, the parts' split costs.

Why the model's look comes out underconfident, measured there: the pooled mean square that
sets ``R_true`` is made by a few large residuals of the digits, which drift on that look (per
frame the palm's residuals have a median mean square of 3.1 px^2, the digits' 5-32; pooled,
59 px^2 and ``R_true`` 940 px^2 per residual), and the palm's covariance takes them through
the gain while the digits' angles absorb them. Tried on the two white-background runs and not
kept (realistic hand / model's look; the rigid tracker's in brackets, consistent at 6.25 /
6.04 with the current noise): the residuals' correlation as a banded matrix over each camera's
outline instead of the scalar ``tau`` (a heteroscedasticity-and-autocorrelation-consistent
sandwich, Bartlett weights), 21.4 / 1.6 (27.9 / 22.8); the robust spread (1.4826 times the
median absolute residual, squared) instead of the mean square, 4.0 on the model's look (16.5:
for a least-squares update the heavy tail is error); every residual's variance from the mean
square of its neighbours along the outline, 5.7 / 0.64 (7.5 / 4.7).

**Since the edge samples are anchored** (:mod:`trackers.hand.outline`, "Anchored samples"),
the figures above having been measured before: the 150-160 px post-fit residuals of the model's
look were the palm's outline samples jumping across the palm at some sigma points (their
predicted offsets' spread over the sigma points 19-47 px where the prior mean predicted 0), not
the digits' edges. Without them, on the two white-background runs (memory 0.98, not chosen
again): palm error 4.1 mm (5.2 before) and 1.1 mm (1.5), keypoints 4.0 and 9.3 mm (5.1 and
14.2); NEES 33.4, overconfident (position 28.8), and 2.2, underconfident (0.4 / 1.5); with
the tracker's hand given a forearm 8.5 (palm 1.6 mm). The realistic run loses 7 frames (the
residuals' robust spread 4.0-4.6 px, above ``lost_residual_px``, at frames 92-95 and 103-105,
while the palm is 4-6 mm off). The noise from the palm's residuals alone, for every residual,
was tried before the anchoring on the same runs: 6.26 / 0.28, no better.

Measured (tests/test_hand_ukf.py, BENCHMARKS.md): on the study's cylinder grasp (the model's
appearance) it tracks every frame with a fingertip error of about 24 mm (42 before the anchored
samples; the palm 5.8 mm, 27.3 before; the rigid tracker loses most of them). The process noise is the rigid tracker's (``q_translation`` 2,
``q_rotation`` 40): with a quarter of it the filter lags the reach (palm 18 mm per frame)
and loses the hand as the fingers close.
"""

from __future__ import annotations

import numpy as np

from ..filters.kalman import Gaussian
from ..filters.ukf import error_covariance, julier_weights, sigma_points, ukf_predict, ukf_update
from ..geometry.quadric import GeometryError
from ..protocol import Estimate, Lost
from ..registry import register
from .edge_measurement import (NoiseHistory, FrameToFrameCorrelation, inflated_noise, inflated_noise_by_part,
                               measure_edges, part_nis, predict_offsets, residual_groups)
from .autoinit import SelfInitialising
from .model import QuadricHand, checked_forearm
from .track_health import TrackHealth
from .rigid_ukf import pose_covariance, pose_matrix, pose_vector, reanchor

N_DOF = 26


def cv_transition(dt: float, n: int = N_DOF) -> np.ndarray:
    """(2n, 2n) constant-velocity transition: positions then rates."""
    F = np.eye(2 * n)
    F[:n, n:] = dt * np.eye(n)
    return F


def cv_noise(dt: float, q: np.ndarray) -> np.ndarray:
    """(2n, 2n) white-acceleration noise for spectral densities ``q`` (n,) (module docstring)."""
    q = np.asarray(q, float)
    n = len(q)
    Q = np.zeros((2 * n, 2 * n))
    i = np.arange(n)
    Q[i, i] = q * dt ** 3 / 3
    Q[i, n + i] = Q[n + i, i] = q * dt ** 2 / 2
    Q[n + i, n + i] = q * dt
    return Q


@register("ukf-hand")
class HandUKF(SelfInitialising):
    """See the module docstring; the parameters are its named constants (those it shares
    with ``ukf-rigid-hand`` mean the same)."""

    kind = "hand"
    needs = "hand"
    #: parameters added after studies were run, at their as-before values (:func:`sim.harness.study._settings_key`)
    KEY_NEUTRAL = {"forearm_m": 0.0}  # the covariance's switches change the NEES: studies from before them run again

    def __init__(self, kappa: float = 0.0, edge_sigma_px: float = 2.0, search_m: float = 0.006, *, dog_sigma_px: float = 0.7,
                 min_response: float = 6.0, max_points: int = 160, q_translation: float = 2.0, q_rotation: float = 40.0,
                 q_joint: float = 20.0, init_sigma_m: float = 0.002, init_sigma_rad: float = 0.02,
                 init_sigma_joint_rad: float = 0.03, gate: float = 3.0, lost_fraction: float = 0.2, lost_nis: float = 25.0,
                 lost_frames: int = 3, inflate: bool = True, lost_residual_px: float = 4.0,
                 reacquire_fraction: float = 0.5, max_lag: int = 25, init_size: bool = True, inflate_time: bool = True,
                 forearm_m: float = 0.0, inflate_nis: bool = False, inflate_parts: bool = False,
                 noise_memory: float = 0.98):
        self.params = dict(kappa=kappa, edge_sigma_px=edge_sigma_px, search_m=search_m, dog_sigma_px=dog_sigma_px,
                           min_response=min_response, max_points=max_points, q_translation=q_translation,
                           q_rotation=q_rotation, q_joint=q_joint, init_sigma_m=init_sigma_m,
                           init_sigma_rad=init_sigma_rad, init_sigma_joint_rad=init_sigma_joint_rad, gate=gate,
                           lost_fraction=lost_fraction, lost_nis=lost_nis, lost_frames=lost_frames,
                           inflate=bool(inflate), lost_residual_px=lost_residual_px,
                           reacquire_fraction=reacquire_fraction, max_lag=int(max_lag),
                           init_size=bool(init_size), inflate_time=bool(inflate_time), forearm_m=float(forearm_m),
                           inflate_nis=bool(inflate_nis), inflate_parts=bool(inflate_parts),
                           noise_memory=float(noise_memory))
        NoiseHistory(self.params["noise_memory"])  # a memory outside [0, 1) is refused here, not at the first frame
        self.weights = julier_weights(2 * N_DOF, kappa)
        self.model = QuadricHand(forearm_m=checked_forearm("ukf-hand", forearm_m))
        self.limits = self.model.spec.limits_rad

    def reset(self, rig, init):
        """``rig``: the calibrated stereo rig; ``init``: ``world_from_hand`` (4, 4),
        ``joints_rad`` (20,) and ``time_s`` of the first frame (a manual initialisation, as
        the report's tracker), or for ``--init none`` only ``skin_model``, a learned skin
        histogram with which the first steps find the hand
        (:class:`trackers.hand.autoinit.SelfInitialising`); with neither, a ValueError."""
        if self._wait_for_hand(rig, init):  # --init none: the first steps find the hand
            return
        self.cams = list(rig.cameras)
        self.R0 = np.asarray(init["world_from_hand"], float)[:3, :3].copy()
        x = np.zeros(2 * N_DOF)
        x[:6] = pose_vector(init["world_from_hand"], self.R0)
        x[6:N_DOF] = self.clip(np.asarray(init["joints_rad"], float))
        p = self.params
        var = np.r_[[p["init_sigma_m"] ** 2] * 3, [p["init_sigma_rad"] ** 2] * 3, [p["init_sigma_joint_rad"] ** 2] * 20,
                    [0.05 ** 2] * 3, [0.5 ** 2] * 3, [0.5 ** 2] * 20]
        self.g = Gaussian(x, np.diag(var))
        self.coast_var = var * np.r_[[25.0] * N_DOF, [1.0] * N_DOF]  # trackers.hand.track_health
        self.P_err = self.g.cov.copy()  # the error covariance under the inflated noise (``inflate``)
        self.q = np.r_[[p["q_translation"]] * 3, [p["q_rotation"]] * 3, [p["q_joint"]] * 20]
        self.t = float(init["time_s"])
        self.health = TrackHealth(p["lost_frames"], p["reacquire_fraction"])
        self.frame_corr = FrameToFrameCorrelation()
        self.noise = NoiseHistory(p["noise_memory"])  # the residuals' statistics over frames
        self.cov_scale = 1.0  # the last update's NIS per degree of freedom, at least 1 (``inflate_nis``)

    def _pose_cov(self) -> np.ndarray:
        """The palm's covariance in the protocol's coordinates (:func:`trackers.hand.rigid_ukf.pose_covariance`)."""
        return pose_covariance(self.g.mean[3:6], self.P_err[:6, :6]) * self.cov_scale

    def clip(self, joints) -> np.ndarray:
        """Joint angles (..., 20) clipped to the participant's limits."""
        return np.clip(joints, self.limits[:, 0], self.limits[:, 1])

    def _clip_points(self, X) -> np.ndarray:
        """State vectors (..., 52) with their joint angles clipped (a copy)."""
        X = np.array(X, float)
        X[..., 6:N_DOF] = self.clip(X[..., 6:N_DOF])
        return X

    def step(self, frame):
        if self.auto is not None:
            return self._auto_step(frame)
        p = self.params
        dt = float(frame.time_s) - self.t
        self.t = float(frame.time_s)
        F = cv_transition(dt)
        self.P_err = reanchor(self.R0, Gaussian(self.g.mean, self.P_err), (3, 3 + N_DOF))[1].cov
        self.R0, self.g = reanchor(self.R0, self.g, (3, 3 + N_DOF))
        Q = cv_noise(dt, self.q)
        g, _ = ukf_predict(self.g, lambda X: X @ F.T, Q, w=self.weights)
        self.P_err = F @ self.P_err @ F.T + Q  # the motion model is linear: exact
        g = Gaussian(self._clip_points(g.mean), g.cov)
        try:
            return self._update(frame, g, p)
        except GeometryError as e:  # the estimate ran into the camera: a divergence, reported as lost
            self.g = g
            self.health.judge(False)
            return Lost(f"diverged: {e}")

    def _update(self, frame, g, p):
        cams = frame.rig.cameras if frame.rig is not None else self.cams
        mean = g.mean
        m = measure_edges(self.model, cams, list(frame.images.values()), joints_rad=mean[6:N_DOF],
                          world_from_hand=pose_matrix(mean[:6], self.R0), max_points=p["max_points"],
                          search_m=p["search_m"], dog_sigma_px=p["dog_sigma_px"], min_response=p["min_response"])
        if m.searched == 0 or m.found < p["lost_fraction"] * m.searched or m.found < 6:
            self.g = self.health.without_measurement(g, N_DOF, self.coast_var)
            return Lost(f"only {m.found} of {m.searched} outline samples found an edge")

        # the sigma points' predictions once, then the gate: an edge offset farther than
        # `gate` standard deviations of its predicted distribution is another edge (a finger's
        # inside the palm's outline, shading), left out of the update
        X = sigma_points(g, self.weights, "ukf-hand: predicted covariance")
        Z = predict_offsets(self.model, m, joints_rad=X[:, 6:N_DOF], world_from_hand=pose_matrix(X[:, :6], self.R0))
        zp = self.weights.wm @ Z
        var = self.weights.wc @ (Z - zp) ** 2 + p["edge_sigma_px"] ** 2
        inl = np.abs(m.z - zp) <= p["gate"] * np.sqrt(var)
        if inl.sum() < 6:
            self.g = self.health.without_measurement(g, N_DOF, self.coast_var)
            return Lost(f"only {int(inl.sum())} of {m.found} edges inside the gate")
        z, Zi = m.z[inl], Z[:, inl]
        R = np.eye(len(z)) * p["edge_sigma_px"] ** 2
        upd, inn = ukf_update(g, z, lambda X_: Zi, R=R, w=self.weights)  # the same deterministic sigma points
        nis = float(inn.v @ np.linalg.solve(inn.S, inn.v))
        gated = m.subset(inl)
        groups = residual_groups(self.model, gated) if p["inflate_parts"] else None
        palm_nis = part_nis(inn.v, inn.S, groups) if groups is not None else None
        self.cov_scale = max(1.0, nis / len(z) if palm_nis is None else palm_nis) if p["inflate_nis"] else 1.0
        # the honest noise from the first update's post-fit residuals (edge_measurement.inflated_noise)
        xm = self._clip_points(upd.mean)
        residual = z - predict_offsets(self.model, gated, joints_rad=xm[None, 6:N_DOF],
                                       world_from_hand=pose_matrix(xm[None, :6], self.R0))[0]
        var, tau, spread = inflated_noise(gated, residual, p["edge_sigma_px"], p["max_lag"],
                                          history=None if groups is not None else self.noise)
        rho, mem = self.frame_corr.noise_factor(gated, residual, g.cov, upd.cov, 6)
        mem = mem if p["inflate_time"] else 1.0
        var = var * mem
        if groups is not None:
            R_true = np.diag(inflated_noise_by_part(gated, residual, p["edge_sigma_px"], groups, p["max_lag"],
                                                  history=self.noise) * mem)
        else:
            R_true = np.eye(len(z)) * var
        if p["inflate"]:  # the error covariance of the same gain under the residuals' correlation and size
            self.P_err = error_covariance(self.P_err, g, X, Zi, R=R, R_true=R_true, w=self.weights)
        else:
            self.P_err = upd.cov
        x = self._clip_points(upd.mean)
        self.g = Gaussian(x, upd.cov)
        fits = nis / len(z) <= p["lost_nis"] and spread <= p["lost_residual_px"]
        if not self.health.judge(fits, m.found / m.searched):
            return Lost(self.health.why_lost(f"NIS/dof {nis / len(z):.1f}, residual spread {spread:.1f} px, "
                                             f"edges along {m.found} of {m.searched} samples"))
        return Estimate(pose_matrix(x[:6], self.R0), x[6:N_DOF].copy(), self._pose_cov(), nis,
                        len(z), {"edges": int(m.found), "samples": int(m.searched), "gated": int((~inl).sum()),
                                 "residual_spread_px": spread, "correlation_time": tau, "frame_correlation": rho,
                                 "memory_factor": mem, "cov_scale": self.cov_scale})
