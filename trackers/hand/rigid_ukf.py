"""The report's stereo hand tracker (section 3.1.4): a UKF over the palm's 6 DOF with the
edge observation model of section 3.1.2.2, the digits held at their initial angles.

State (3.136): ``[x, y, z, theta_x, theta_y, theta_z]`` (the palm's position in metres and
its rotation as intrinsic x-y-z Euler angles), their rates and their accelerations: 18
numbers. The angles are taken relative to the initial orientation, ``R = R_0 Rx Ry Rz``, so
they start at zero and stay far from the Euler angles' singularity at 90 degrees whatever
way the hand faces (a hand pointing up, as in the report's experiment, is exactly there in
world-frame angles). Dynamics: constant acceleration driven by white jerk, per coordinate the
discretised block ``q [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2,
dt]]`` with spectral densities ``q_translation`` (m^2/s^5) and ``q_rotation`` (rad^2/s^5).

Observation, per camera and frame. The hand model (nominal spec, the init's digit angles)
is projected at the predicted mean; of its visible outline samples at most
``max_points`` per camera are kept (evenly along the sample order); along each kept
sample's normal :func:`trackers.observation.edges.search_edges` finds the strongest edge
within ``search_m`` (6 mm at the hand's depth, in pixels: 12 px at 1024x768 and 0.55 m;
a fixed pixel range reaches the neighbouring finger's edges in smaller images).
The measurement is its offset ``s`` along the normal; the model's prediction for a sigma
point is ``n^T (x_i - x_mean)``, the same sample of the sigma point's projection relative to
the mean's, along the mean's normal: the report's innovation ``n^T (e - x)``. The
observation vector thus has a fixed size for all sigma points (the report's requirement),
set by the mean pose. Noise: ``edge_sigma_px`` per component. Sigma points: the report's
weights (3.116) with ``kappa``.

Lost track: when fewer than ``lost_fraction`` of the kept samples find an edge, or when the
normalised innovation (NIS per degree of freedom) stays above ``lost_nis`` for
``lost_frames`` frames, the tracker returns :class:`trackers.protocol.Lost`; so it does when
the estimate has run into the camera (a diverged filter: the camera inside the model, where
no outline exists). It keeps predicting from its last state after a loss.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..filters.kalman import Gaussian
from ..filters.ukf import julier_weights, ukf_predict, ukf_update
from ..geometry.quadric import GeometryError
from ..observation.edges import search_edges
from ..protocol import Estimate, Lost
from ..registry import register
from .model import QuadricHand
from .outline import hand_outline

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
    W = np.asarray(W, float)
    R = W[:3, :3] if R0 is None else np.asarray(R0).T @ W[:3, :3]
    return np.concatenate([W[:3, 3], Rotation.from_matrix(R).as_euler("XYZ")])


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
class RigidHandUKF:
    """See the module docstring; the parameters are its named constants."""

    kind = "hand"
    needs = "hand"

    def __init__(self, kappa: float = 0.0, edge_sigma_px: float = 2.0, search_m: float = 0.006, *, dog_sigma_px: float = 1.5,
                 min_response: float = 6.0, max_points: int = 120, q_translation: float = 2.0, q_rotation: float = 40.0,
                 init_sigma_m: float = 0.002, init_sigma_rad: float = 0.02, lost_fraction: float = 0.2,
                 lost_nis: float = 25.0, lost_frames: int = 3):
        self.params = dict(kappa=kappa, edge_sigma_px=edge_sigma_px, search_m=search_m, dog_sigma_px=dog_sigma_px,
                           min_response=min_response, max_points=max_points, q_translation=q_translation,
                           q_rotation=q_rotation, init_sigma_m=init_sigma_m, init_sigma_rad=init_sigma_rad,
                           lost_fraction=lost_fraction, lost_nis=lost_nis, lost_frames=lost_frames)
        self.weights = julier_weights(3 * N_POSE, kappa)
        self.model = QuadricHand()

    def reset(self, rig, init):
        """``rig``: the calibrated stereo rig (:class:`models.camera.StereoRig`); ``init``: ``world_from_hand`` (4, 4), ``joints_rad``
        (20,) and ``time_s`` of the first frame (a manual initialisation). The report's tracker
        is initialised by hand; without an init it refuses (ValueError) rather than guess."""
        if not init or not {"world_from_hand", "joints_rad", "time_s"} <= set(init):
            raise ValueError(f"{self.name} needs the first frame's pose as its declared init "
                             "(--init first-frame-truth); it has no automatic initialisation")
        self.cams = list(rig.cameras)
        self.joints = np.asarray(init["joints_rad"], float)
        x = np.zeros(3 * N_POSE)
        self.R0 = np.asarray(init["world_from_hand"], float)[:3, :3].copy()
        x[:N_POSE] = pose_vector(init["world_from_hand"], self.R0)
        p = self.params
        P = np.diag([p["init_sigma_m"] ** 2] * 3 + [p["init_sigma_rad"] ** 2] * 3 + [0.05 ** 2] * 3 + [0.5 ** 2] * 3
                    + [0.5 ** 2] * 3 + [5.0 ** 2] * 3)
        self.g = Gaussian(x, P)
        self.t = float(init["time_s"])
        self.bad = 0

    def _observe(self, frame):
        """Measurement vector and the function h of sigma points (module docstring)."""
        p = self.params
        W0 = pose_matrix(self.g.mean[:N_POSE], self.R0)
        z, sel = [], []
        cams = frame.rig.cameras if frame.rig is not None else self.cams  # the head's odometry where declared
        for cam, img in zip(cams, frame.images.values()):
            o = hand_outline(self.model, cam, self.joints, world_from_hand=W0)
            idx = np.flatnonzero(o.visible[0])
            if len(idx) > p["max_points"]:
                idx = idx[np.linspace(0, len(idx) - 1, p["max_points"]).round().astype(int)]
            depth = float(np.median(o.depth_m[0, idx])) if len(idx) else 1.0
            search_px = max(3.0, p["search_m"] * cam.K[0, 0] / depth)
            uv = o.uv_px[0, idx]
            # grey levels (the mean of R, G, B) only in the box the searches can reach
            reach = search_px + 4 * p["dog_sigma_px"] + 2
            h_img, w_img = img.shape[:2]
            u0, v0 = (np.maximum(np.floor(uv.min(0) - reach), 0).astype(int) if len(uv) else (0, 0))
            u1, v1 = (np.minimum(np.ceil(uv.max(0) + reach), [w_img - 1, h_img - 1]).astype(int) if len(uv) else (1, 1))
            gray = np.asarray(img[v0:v1 + 1, u0:u1 + 1], np.float32).mean(axis=2)
            off, found, _ = search_edges(gray, uv - [u0, v0], o.normal_px[0, idx], half_length_px=search_px, sigma_px=p["dog_sigma_px"],
                                         min_response=p["min_response"])
            keep = idx[found]
            z.append(off[found])
            sel.append((cam, keep, o.uv_px[0, keep], o.normal_px[0, keep], len(idx)))
        return np.concatenate(z) if z else np.zeros(0), sel

    def step(self, frame):
        p = self.params
        dt = float(frame.time_s) - self.t
        self.t = float(frame.time_s)
        F, Q = ca_transition(dt), ca_noise(dt, p["q_translation"], p["q_rotation"])
        g, _ = ukf_predict(self.g, lambda X: X @ F.T, Q, w=self.weights)
        self.g = g
        try:
            return self._update(frame, g, p)
        except GeometryError as e:  # the estimate ran into the camera: a divergence, reported as lost
            return Lost(f"diverged: {e}")

    def _update(self, frame, g, p):
        z, sel = self._observe(frame)
        kept = sum(len(s[1]) for s in sel)
        tried = sum(s[4] for s in sel)
        if tried == 0 or kept < p["lost_fraction"] * tried or kept < 6:
            return Lost(f"only {kept} of {tried} outline samples found an edge")

        def h(X):
            out = []
            W = pose_matrix(X[..., :N_POSE], self.R0)
            for cam, keep, uv0, n0, _ in sel:
                o = hand_outline(self.model, cam, np.broadcast_to(self.joints, (len(W), 20)), world_from_hand=W, occlusion=False,
                                 subset=keep)  # only the samples the mean chose
                d = np.einsum("spi,pi->sp", o.uv_px - uv0, n0)
                out.append(np.where(o.valid, d, 0.0))  # a sample a sigma point cannot show: no change
            return np.concatenate(out, axis=1)

        R = np.eye(len(z)) * p["edge_sigma_px"] ** 2
        self.g, inn = ukf_update(g, z, h, R=R, w=self.weights)
        nis = float(inn.v @ np.linalg.solve(inn.S, inn.v))
        self.bad = self.bad + 1 if nis / len(z) > p["lost_nis"] else 0
        if self.bad >= p["lost_frames"]:
            return Lost(f"innovation too large for {self.bad} frames (NIS/dof {nis / len(z):.1f})")
        return Estimate(pose_matrix(self.g.mean[:N_POSE], self.R0), self.joints.copy(), self._pose_cov(), nis, len(z),
                        {"edges": int(kept), "samples": int(tried)})

    def _pose_cov(self) -> np.ndarray:
        """The state's pose covariance carried to the protocol's coordinates (position and
        the rotation vector of the error in the estimated hand frame) by the Jacobian of
        the Euler angles' increments, taken numerically."""
        th = self.g.mean[3:6]
        R = Rotation.from_euler("XYZ", th)
        J = np.zeros((3, 3))
        for k in range(3):
            d = np.zeros(3)
            d[k] = 1e-6
            J[:, k] = (R.inv() * Rotation.from_euler("XYZ", th + d)).as_rotvec() / 1e-6
        T = np.eye(N_POSE)
        T[3:, 3:] = J
        return T @ self.g.cov[:N_POSE, :N_POSE] @ T.T
