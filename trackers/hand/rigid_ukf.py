"""The report's stereo hand tracker (section 3.1.4): a UKF over the palm's 6 DOF with the
edge observation model of section 3.1.2.2, the digits held at their initial angles.

State (3.136): ``[x, y, z, theta_x, theta_y, theta_z]`` (the palm's position in metres and
its rotation as intrinsic x-y-z Euler angles), their rates and their accelerations: 18
numbers. The angles are taken relative to a reference orientation, ``R = R_0 Rx Ry Rz``, moved to
the estimate before every prediction (:func:`reanchor`), so they stay near zero and far
from the Euler angles' singularity at 90 degrees whatever way the hand faces and turns (a
hand pointing up, as in the report's experiment, is exactly there in world-frame angles; a
hand turned onto its side to grasp reaches it relative to its start). Dynamics: constant acceleration driven by white jerk, per coordinate the
discretised block ``q [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2,
dt]]`` with spectral densities ``q_translation`` (m^2/s^5) and ``q_rotation`` (rad^2/s^5).

Observation, per camera and frame: :mod:`trackers.hand.edge_measurement` with the hand model
(nominal spec, or with ``--init none`` the size found, ``init_size``; the init's digit angles) at the predicted mean: at most ``max_points`` visible
outline samples per camera, the strongest edge within ``search_m`` along each normal (6 mm at
the hand's depth, in pixels: 12 px at 1024x768 and 0.55 m; a fixed pixel range reaches the
neighbouring finger's edges in smaller images), the edge's offset along the normal as the
measurement and ``n^T (x_i - x_mean)`` as a sigma point's prediction (the report's
innovation ``n^T (e - x)``, one fixed-size vector for all sigma points, the report's
requirement). Noise: ``edge_sigma_px`` per component. Sigma points: the report's
weights (3.116) with ``kappa``.

Honest covariance (``inflate``, on by default): neighbouring edge residuals are not
independent (one pose error, one shading bias moves a run of samples together), so an update
that counts every residual as independent information is overconfident (NEES 166 where 6 is
expected on the report's white-background sequence). After the update with ``edge_sigma_px``
the post-fit residuals give the noise the measurement really has: their integrated
autocorrelation along the outline ``tau`` and their mean square
(:func:`trackers.hand.edge_measurement.inflated_noise`), ``R_true = tau * f * max(sigma^2,
mean r^2) I``, where ``f`` (``inflate_time``, on by default) counts the errors that repeat
from frame to frame: the residuals' lag-1 correlation ``rho`` between consecutive frames at
the same outline samples (:class:`trackers.hand.edge_measurement.FrameToFrameCorrelation`;
0.6-0.8 on the report's sequence) and the filter's memory, the share ``a`` of the prior's
variance an update keeps (the mean over the pose coordinates; about 0.23 there), give ``f =
(1 + a rho) / (1 - a rho)`` (:func:`trackers.hand.edge_measurement.memory_factor`, exact for
an exponentially weighted average). With it (one frame's statistics, before the pooling below) the NEES on the model's appearance is 9.9 instead
of 13.6, on the realistic hand 81 instead of 104, on the nine short sequences 10-44 instead of
18-68 (the estimates are the same). What remains is error the residuals cannot show: a bias
that looks like a change of pose (the realistic hand's wider palm, an edge found half a pixel
inside the outline all round) is fitted away as pose, and its post-fit residuals are zero.
The filter itself runs on the nominal noise (it tracks best: an update with the
inflated noise lags the motion and loses 13 of 36 frames at 512x384), and the covariance it
reports is a second one, the error covariance of that filter under ``R_true``, carried beside
its own through every prediction and update (the covariance analysis of a mis-specified
filter: :func:`trackers.filters.ukf.error_covariance`); it changes no estimate. Measured on the
report's white-background sequence (1024x768, 199 frames; one frame's statistics): keypoint error 2.8 mm, no frame
lost, NEES 81 (721 from the filter's own covariance; 6 is consistent); with the
model's appearance 1.6 mm, NEES 9.9; on nine 1 s sequences at 512x384 (seeds 0-8) 2.0-2.4 mm,
NEES 10-44. The first version replaced the filter's
own covariance by the inflated one: its wider sigma points and larger gain then followed edges
of the wrong surface, and it lost 3 of 9 short white-background sequences (seeds 0-8) and 190
of 199 frames of the 1024x768 one once the hand's digits were shortened by 7-9 mm (generator
version 6), where the nominal filter lost none.

Pooled over frames (``noise_memory``, 0.99 by default): the residuals' lag product sums and
mean square that set ``R_true`` are pooled over the past frames, each weighted by
``noise_memory`` per frame (:class:`trackers.hand.edge_measurement.NoiseHistory`; 0.99: about
100 frames), not taken from one frame alone. One frame's estimate scatters (16-437 px^2 over
consecutive frames of the report's sequence, once 28,000), the error covariance
``K R_true K^T`` follows it, and the frames where it came out low (the rotation's standard
deviation 0.1 degree between frames of 0.7) made the NEES's mean: 30 on the realistic hand
where its median was 10. The NEES of the report's white-background sequence (1024x768, 199
frames; the interval of the mean 5.5-6.5 counting the frames as independent, which the verdicts
below are against; the scorer now widens it by their correlation, to 4.97-7.13 and 4.90-7.21 for
the two runs at 0.99: :func:`trackers.filters.consistency.time_average_bounds`) against the memory, realistic hand / model's look,
without the NIS scaling: 21.7 / 6.3 at 0.9, 11.4 / 6.1 at 0.95, 7.1 / 6.0 at 0.98,
6.25 / 6.04 at 0.99 (consistent, both); with the NIS scaling 7.5 / 3.2 at 0.9, 3.9 / 3.0 at 0.95,
2.5 / 3.0 at 0.98 (the model's look underconfident at every memory). The memory was chosen on those two runs (the model's look is
6.0-6.3 at every memory from 0.9 on; the realistic hand's pooled estimate needs the longer
window). On the study's other two sequences at 1024x768 it moves the NEES of the frames tracked
from 26.0 to 19.6 (clutter, 52 frames tracked) and from 26.6 to 73 (the cup grasp, 17 frames
before the closing fingers lose the rigid hand: the per-frame NIS scaling had widened those); on bench_hand_trackers' curve sequence (the cylinder
grasp, model's look, 22 frames tracked) from 63 to 46.

**Since the edge samples are anchored** (:mod:`trackers.hand.outline`, "Anchored samples"):
every figure above was measured while an ellipse's outline samples could jump across it
between the reference pose and a sigma point (the palm's by 150-160 px at 1024x768), which the
post-fit residuals carried as a few huge offsets. Those offsets made most of the pooled mean
square, and the consistency above was partly theirs. Without them, on the same two runs
(memory 0.99, not chosen again): palm error 2.5 mm (5.0 before) and 1.5 mm (1.7), keypoints
1.6 and 1.4 mm (2.8 and 1.6); NEES 19.5, overconfident (position 6.0, rotation 12.0), and 3.0,
underconfident (0.8 / 2.0). On the model's look the rotation's reported spread matches its error
(0.86, 1.19, 0.48 degrees about the left camera's axes against 0.81, 1.10, 0.47 rms), and the
position's is twice its error across the view and 1.5 times along it; on the realistic hand the
errors are 1.4-2.3 times the reported spread, and much of the depth error is its mean (1.6 mm
of 2.5 rms): the bias the post-fit residuals cannot show (above). With the tracker's hand given
a forearm: 16.0 (palm 0.8 mm). Before clutter it now loses 8 frames of 199 instead of 147
(NEES 9.2). Setting the mean square's floor (``sigma^2``) to 0 changes neither run: the pooled
mean square is above it.

The innovations' own scale (``inflate_nis``, off by default): the reported covariance times
the frame's NIS per degree of freedom when it is above 1 (``info.cov_scale``), the reduced
chi-square scaling of a least-squares fit whose noise scale is unknown. With the pooled noise
it counts the residuals' size twice (the inflated noise's mean square is it already) and makes
both looks underconfident (above); before the pooling it was on, and gave 6.1 with the
model's look and 30 on the realistic hand. Tried and not kept: the frame's NIS over its pooled
value (the surprise alone): 5.4 / 4.3, and the cup grasp's 60.

Part by part (``inflate_parts``, off here and in :mod:`trackers.hand.ukf_hand`): the inflated
noise computed over each part's residuals alone (the palm, each digit:
:func:`trackers.hand.edge_measurement.inflated_noise_by_part`) and the NIS scaling taken from
the palm's residuals alone (:func:`trackers.hand.edge_measurement.part_nis`). On the same
sequence (one frame's statistics, with the NIS scaling) it moved the NEES the wrong way with the model's look, 6.1 to 13.3 (15.6 instead of
30.3 on the realistic hand; with the palm's NIS alone 8.8 and 15.5): here the digits are held
at their first angles and carry the pose, and their well-fitted residuals counted on their own
claim more information than they hold. It is off.

Lost track: when fewer than ``lost_fraction`` of the kept samples find an edge, or when the
normalised innovation (NIS per degree of freedom, of the nominal update) stays above
``lost_nis``, or the post-fit residuals' robust spread (1.4826 times their median absolute
value) above ``lost_residual_px``, for ``lost_frames`` frames, the tracker returns :class:`trackers.protocol.Lost`; so it does when
the estimate has run into the camera (a diverged filter: the camera inside the model, where
no outline exists). Once lost it claims the hand again only after ``lost_frames`` frames in a
row that fit, and frames without edges keep the last pose with no velocity
(:mod:`trackers.hand.track_health`).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..filters.kalman import Gaussian
from ..filters.ukf import error_covariance, julier_weights, sigma_points, ukf_predict, ukf_update
from ..geometry.quadric import GeometryError
from ..protocol import Estimate, Lost
from ..registry import register
from .edge_measurement import (NoiseHistory, EdgeMeasurement, FrameToFrameCorrelation, inflated_noise, inflated_noise_by_part,
                               measure_edges, part_nis, predict_offsets, residual_groups)
from .autoinit import SelfInitialising
from .model import QuadricHand, checked_forearm
from .track_health import TrackHealth

N_POSE = 6


def pose_matrix(pose6, R0=None) -> np.ndarray:
    """world_from_hand (..., 4, 4) of (..., 6) [x, y, z, theta_x, theta_y, theta_z], the angles
    relative to the orientation ``R0`` (identity by default)."""
    p = np.asarray(pose6, float)
    W = np.zeros(p.shape[:-1] + (4, 4))
    R = Rotation.from_euler("XYZ", p[..., 3:6].reshape(-1, 3)).as_matrix().reshape(p.shape[:-1] + (3, 3))
    W[..., :3, :3] = R if R0 is None else np.asarray(R0) @ R
    W[..., :3, 3] = p[..., :3]
    W[..., 3, 3] = 1
    return W


def pose_vector(W, R0=None) -> np.ndarray:
    """(..., 6) of world_from_hand (..., 4, 4): the inverse of :func:`pose_matrix`."""
    W = np.asarray(W, float)
    R = W[..., :3, :3] if R0 is None else np.asarray(R0).T @ W[..., :3, :3]
    angles = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_euler("XYZ").reshape(R.shape[:-2] + (3,))
    return np.concatenate([W[..., :3, 3], angles], axis=-1)


def ca_transition(dt: float) -> np.ndarray:
    """(18, 18) constant-acceleration transition for 6 coordinates."""
    F = np.eye(3 * N_POSE)
    I = np.eye(N_POSE)
    F[:N_POSE, N_POSE:2 * N_POSE] = dt * I
    F[:N_POSE, 2 * N_POSE:] = 0.5 * dt * dt * I
    F[N_POSE:2 * N_POSE, 2 * N_POSE:] = dt * I
    return F


def ca_noise(dt: float, q_translation: float, q_rotation: float) -> np.ndarray:
    """(18, 18) white-jerk process noise (module docstring)."""
    B = np.array([[dt ** 5 / 20, dt ** 4 / 8, dt ** 3 / 6], [dt ** 4 / 8, dt ** 3 / 3, dt ** 2 / 2],
                  [dt ** 3 / 6, dt ** 2 / 2, dt]])
    q = np.array([q_translation] * 3 + [q_rotation] * 3)
    Q = np.zeros((3 * N_POSE, 3 * N_POSE))
    for c in range(N_POSE):
        idx = [c, N_POSE + c, 2 * N_POSE + c]
        Q[np.ix_(idx, idx)] = q[c] * B
    return Q


@register("ukf-rigid-hand")
class RigidHandUKF(SelfInitialising):
    """See the module docstring; the parameters are its named constants."""

    kind = "hand"
    needs = "hand"
    #: parameters added after studies were run, at their as-before values (:func:`sim.harness.study._settings_key`)
    KEY_NEUTRAL = {"forearm_m": 0.0, "inflate_parts": False}

    def __init__(self, kappa: float = 0.0, edge_sigma_px: float = 2.0, search_m: float = 0.006, *, dog_sigma_px: float = 1.5,
                 min_response: float = 6.0, max_points: int = 120, q_translation: float = 2.0, q_rotation: float = 40.0,
                 init_sigma_m: float = 0.002, init_sigma_rad: float = 0.02, lost_fraction: float = 0.2,
                 lost_nis: float = 25.0, lost_frames: int = 3, inflate: bool = True, lost_residual_px: float = 4.0,
                 reacquire_fraction: float = 0.5, max_lag: int = 25, init_size: bool = True, inflate_time: bool = True,
                 forearm_m: float = 0.0, inflate_nis: bool = False, inflate_parts: bool = False,
                 noise_memory: float = 0.99):
        self.params = dict(kappa=kappa, edge_sigma_px=edge_sigma_px, search_m=search_m, dog_sigma_px=dog_sigma_px,
                           min_response=min_response, max_points=max_points, q_translation=q_translation,
                           q_rotation=q_rotation, init_sigma_m=init_sigma_m, init_sigma_rad=init_sigma_rad,
                           lost_fraction=lost_fraction, lost_nis=lost_nis, lost_frames=lost_frames, inflate=bool(inflate),
                           lost_residual_px=lost_residual_px, reacquire_fraction=reacquire_fraction, max_lag=int(max_lag),
                           init_size=bool(init_size), inflate_time=bool(inflate_time), forearm_m=float(forearm_m),
                           inflate_nis=bool(inflate_nis), inflate_parts=bool(inflate_parts),
                           noise_memory=float(noise_memory))
        NoiseHistory(self.params["noise_memory"])  # a memory outside [0, 1) is refused here, not at the first frame
        self.weights = julier_weights(3 * N_POSE, kappa)
        self.model = QuadricHand(forearm_m=checked_forearm("ukf-rigid-hand", forearm_m))

    def reset(self, rig, init):
        """``rig``: the calibrated stereo rig (:class:`models.camera.StereoRig`); ``init``:
        ``world_from_hand`` (4, 4), ``joints_rad`` (20,) and ``time_s`` of the first frame (a
        manual initialisation, the report's), or for ``--init none`` only ``skin_model``, a
        learned skin histogram with which the first steps find the hand
        (:class:`trackers.hand.autoinit.SelfInitialising`; the joints stay at the posture
        found); with neither, a ValueError."""
        if self._wait_for_hand(rig, init):  # --init none: the first steps find the hand
            return
        self.cams = list(rig.cameras)
        self.joints = np.asarray(init["joints_rad"], float)
        x = np.zeros(3 * N_POSE)
        self.R0 = np.asarray(init["world_from_hand"], float)[:3, :3].copy()
        x[:N_POSE] = pose_vector(init["world_from_hand"], self.R0)
        p = self.params
        P = np.diag([p["init_sigma_m"] ** 2] * 3 + [p["init_sigma_rad"] ** 2] * 3 + [0.05 ** 2] * 3 + [0.5 ** 2] * 3
                    + [0.5 ** 2] * 3 + [5.0 ** 2] * 3)
        self.g = Gaussian(x, P)
        self.coast_var = np.diag(P) * np.r_[[25.0] * N_POSE, [1.0] * 2 * N_POSE]  # trackers.hand.track_health
        self.P_err = P.copy()  # the estimate's error covariance under the inflated noise (module docstring)
        self.t = float(init["time_s"])
        self.health = TrackHealth(p["lost_frames"], p["reacquire_fraction"])
        self.frame_corr = FrameToFrameCorrelation()
        self.noise = NoiseHistory(p["noise_memory"])  # the residuals' statistics over frames
        self.cov_scale = 1.0  # the last update's NIS per degree of freedom, at least 1 (``inflate_nis``)

    def _observe(self, frame) -> EdgeMeasurement:
        """The edge measurement at the predicted mean (:mod:`trackers.hand.edge_measurement`)."""
        p = self.params
        cams = frame.rig.cameras if frame.rig is not None else self.cams  # the head's odometry where declared
        return measure_edges(self.model, cams, list(frame.images.values()), joints_rad=self.joints,
                             world_from_hand=pose_matrix(self.g.mean[:N_POSE], self.R0), max_points=p["max_points"],
                             search_m=p["search_m"], dog_sigma_px=p["dog_sigma_px"], min_response=p["min_response"])

    def step(self, frame):
        if self.auto is not None:
            return self._auto_step(frame)
        p = self.params
        dt = float(frame.time_s) - self.t
        self.t = float(frame.time_s)
        F, Q = ca_transition(dt), ca_noise(dt, p["q_translation"], p["q_rotation"])
        blocks = (3, 3 + N_POSE, 3 + 2 * N_POSE)
        self.P_err = reanchor(self.R0, Gaussian(self.g.mean, self.P_err), blocks)[1].cov
        self.R0, self.g = reanchor(self.R0, self.g, blocks)
        g, _ = ukf_predict(self.g, lambda X: X @ F.T, Q, w=self.weights)
        self.g = g
        self.P_err = F @ self.P_err @ F.T + Q  # the motion model is linear: exact
        try:
            return self._update(frame, g, p)
        except GeometryError as e:  # the estimate ran into the camera: a divergence, reported as lost
            self.health.judge(False)
            return Lost(f"diverged: {e}")

    def _update(self, frame, g, p):
        m = self._observe(frame)
        kept, tried = m.found, m.searched
        if tried == 0 or kept < p["lost_fraction"] * tried or kept < 6:
            self.g = self.health.without_measurement(self.g, N_POSE, self.coast_var)
            return Lost(f"only {kept} of {tried} outline samples found an edge")

        def h(X):
            W = pose_matrix(X[..., :N_POSE], self.R0)
            return predict_offsets(self.model, m, joints_rad=np.broadcast_to(self.joints, (len(W), 20)), world_from_hand=W)

        z = m.z
        R = np.eye(len(z)) * p["edge_sigma_px"] ** 2
        X = sigma_points(g, self.weights, "ukf-rigid-hand: predicted covariance")
        Z = h(X)
        self.g, inn = ukf_update(g, z, lambda X: Z, R=R, w=self.weights)
        nis = float(inn.v @ np.linalg.solve(inn.S, inn.v))
        groups = residual_groups(self.model, m) if p["inflate_parts"] else None
        palm_nis = part_nis(inn.v, inn.S, groups) if groups is not None else None
        self.cov_scale = max(1.0, nis / len(z) if palm_nis is None else palm_nis) if p["inflate_nis"] else 1.0
        residual = z - h(self.g.mean[None])[0]
        var, tau, spread = inflated_noise(m, residual, p["edge_sigma_px"], p["max_lag"],
                                          history=None if groups is not None else self.noise)
        rho, mem = self.frame_corr.noise_factor(m, residual, g.cov, self.g.cov, N_POSE)
        mem = mem if p["inflate_time"] else 1.0
        var = var * mem
        R_true = (np.diag(inflated_noise_by_part(m, residual, p["edge_sigma_px"], groups, p["max_lag"],
                                                  history=self.noise) * mem)
                  if groups is not None else np.eye(len(z)) * var)
        if p["inflate"]:  # the error covariance of the same gain under the residuals' correlation and size
            self.P_err = error_covariance(self.P_err, g, X, Z, R=R, R_true=R_true, w=self.weights)
        else:
            self.P_err = self.g.cov
        fits = nis / len(z) <= p["lost_nis"] and spread <= p["lost_residual_px"]
        if not self.health.judge(fits, kept / tried):
            return Lost(self.health.why_lost(f"NIS/dof {nis / len(z):.1f}, residual spread {spread:.1f} px, "
                                             f"edges along {kept} of {tried} samples"))
        return Estimate(pose_matrix(self.g.mean[:N_POSE], self.R0), self.joints.copy(), self._pose_cov(), nis, len(z),
                        {"edges": int(kept), "samples": int(tried), "residual_spread_px": spread, "correlation_time": tau,
                         "frame_correlation": rho, "memory_factor": mem, "cov_scale": self.cov_scale})

    def _pose_cov(self) -> np.ndarray:
        return pose_covariance(self.g.mean[3:6], self.P_err[:N_POSE, :N_POSE]) * self.cov_scale


def euler_jacobian(theta) -> np.ndarray:
    """(3, 3) the rotation vector, in the rotated frame, of small increments of the intrinsic
    x-y-z Euler angles at ``theta`` (numerical; the identity at zero)."""
    R = Rotation.from_euler("XYZ", theta)
    J = np.zeros((3, 3))
    for k in range(3):
        d = np.zeros(3)
        d[k] = 1e-6
        J[:, k] = (R.inv() * Rotation.from_euler("XYZ", np.asarray(theta) + d)).as_rotvec() / 1e-6
    return J


def pose_covariance(theta, cov6) -> np.ndarray:
    """A (6, 6) covariance over ``[x, y, z, theta_x, theta_y, theta_z]`` (the state's
    relative Euler angles ``theta``) carried to the protocol's coordinates (position and the
    rotation vector of the error in the estimated hand frame) by the Jacobian of the Euler
    angles' increments."""
    T = np.eye(N_POSE)
    T[3:, 3:] = euler_jacobian(theta)
    return T @ cov6 @ T.T


def reanchor(R0, g: Gaussian, rotation_blocks) -> tuple[np.ndarray, Gaussian]:
    """Move the Euler angles' reference orientation to the estimate's: ``R0 <- R0 R(theta)``,
    the mean's angles (at ``rotation_blocks[0]``) to zero, and every block of three rotation
    coordinates (the angles, their rates, their accelerations: the start indices
    ``rotation_blocks``) carried by :func:`euler_jacobian` (the rates' values too, to first
    order). The angles so stay small whatever way the hand turns: the x-y-z Euler angles are
    singular at ``theta_y = +-90 degrees``, which a hand turned onto its side for a grasp
    reaches (relative to its start) within a second."""
    x, P = g.mean.copy(), g.cov
    a = rotation_blocks[0]
    theta = x[a:a + 3].copy()
    J = euler_jacobian(theta)
    T = np.eye(len(x))
    for b in rotation_blocks:
        T[b:b + 3, b:b + 3] = J
    x = T @ x
    x[a:a + 3] = 0.0
    return np.asarray(R0) @ Rotation.from_euler("XYZ", theta).as_matrix(), Gaussian(x, T @ P @ T.T)
