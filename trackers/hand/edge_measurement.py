"""The edge measurement of the report's hand trackers (section 3.1.2.2), shared by the rigid
and the articulated UKF.

At a reference pose (the filter's predicted mean) the quadric hand is projected in each
camera; of its visible outline samples at most ``max_points`` per camera are kept (evenly
along the sample order), and along each kept sample's normal
:func:`trackers.observation.edges.search_edges` finds the strongest edge within ``search_m``
(metres at the hand's depth, turned into pixels per camera). The measurement is the edge's
offset ``s`` along the normal; the prediction for another pose (a sigma point) is
``n^T (x_i - x_ref)``: the same sample of that pose's projection relative to the reference's,
along the reference's normal (the report's innovation ``n^T (e - x)``). The measurement
vector so has one fixed size for all sigma points, set by the reference pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..filters.consistency import tau_of_lag_sums
from ..observation.edges import search_edges
from .outline import hand_outline, sample_owner


@dataclass(frozen=True)
class EdgeMeasurement:
    """One frame's measurement: ``z`` (M,) the edge offsets (px), and per camera the camera,
    the kept sample indices, their reference positions (K, 2) and normals (K, 2) and how many
    samples were searched."""

    z: np.ndarray
    per_camera: list  # of (camera, keep (K,), uv_ref (K, 2), normal_ref (K, 2), searched)

    @property
    def found(self) -> int:
        return sum(len(c[1]) for c in self.per_camera)

    @property
    def searched(self) -> int:
        return sum(c[4] for c in self.per_camera)

    def subset(self, keep) -> "EdgeMeasurement":
        """The measurement with only the offsets where ``keep`` (M,) bool is true, in the same
        order (the camera entries keep their searched counts)."""
        keep = np.asarray(keep, bool)
        per, k = [], 0
        for cam, idx, uv0, n0, searched in self.per_camera:
            sel = keep[k:k + len(idx)]
            per.append((cam, idx[sel], uv0[sel] if uv0 is not None else None, n0[sel] if n0 is not None else None,
                        searched))
            k += len(idx)
        return EdgeMeasurement(self.z[keep], per)


def measure_edges(model, cameras, images, *, joints_rad, world_from_hand, max_points: int, search_m: float,
                  dog_sigma_px: float, min_response: float) -> EdgeMeasurement:
    """Search every camera's image for the edges of the hand at the reference pose (module
    docstring). ``images``: RGB arrays in the cameras' order."""
    z, per = [], []
    for cam, img in zip(cameras, images):
        o = hand_outline(model, cam, joints_rad, world_from_hand=world_from_hand, anchored=True)
        idx = np.flatnonzero(o.visible[0])
        if len(idx) > max_points:
            idx = idx[np.linspace(0, len(idx) - 1, max_points).round().astype(int)]
        depth = float(np.median(o.depth_m[0, idx])) if len(idx) else 1.0
        search_px = max(3.0, search_m * cam.K[0, 0] / depth)
        uv = o.uv_px[0, idx]
        # grey levels (the mean of R, G, B) only in the box the searches can reach
        reach = search_px + 4 * dog_sigma_px + 2
        h_img, w_img = img.shape[:2]
        u0, v0 = (np.maximum(np.floor(uv.min(0) - reach), 0).astype(int) if len(uv) else (0, 0))
        u1, v1 = (np.minimum(np.ceil(uv.max(0) + reach), [w_img - 1, h_img - 1]).astype(int) if len(uv) else (1, 1))
        gray = np.asarray(img[v0:v1 + 1, u0:u1 + 1], np.float32).mean(axis=2)
        off, found, _ = search_edges(gray, uv - [u0, v0], o.normal_px[0, idx], half_length_px=search_px,
                                     sigma_px=dog_sigma_px, min_response=min_response)
        keep = idx[found]
        z.append(off[found])
        per.append((cam, keep, o.uv_px[0, keep], o.normal_px[0, keep], len(idx)))
    return EdgeMeasurement(np.concatenate(z) if z else np.zeros(0), per)


def predict_offsets(model, m: EdgeMeasurement, *, joints_rad, world_from_hand) -> np.ndarray:
    """(N, M) the measurement predicted for N poses (joints (N, 20), world_from_hand (N, 4,
    4)): each kept sample's displacement from its reference position along the reference
    normal. A sample a pose cannot show predicts no change (0)."""
    out = []
    for cam, keep, uv0, n0, _ in m.per_camera:
        o = hand_outline(model, cam, joints_rad, world_from_hand=world_from_hand, occlusion=False, subset=keep,
                         anchored=True)
        d = np.einsum("spi,pi->sp", o.uv_px - uv0, n0)
        out.append(np.where(o.valid, d, 0.0))
    return np.concatenate(out, axis=1) if out else np.zeros((len(world_from_hand), 0))


def lag_sums(residuals, lengths, max_lag: int = 25) -> np.ndarray:
    """(max_lag + 1,) the lag-k product sums ``sum_i r_i r_(i+k)`` of edge residuals along the
    outline, k = 0 .. ``max_lag``: ``residuals`` (M,) in the measurement's order, ``lengths``
    the number of them per camera (runs that are not correlated with each other, summed
    separately)."""
    r = np.asarray(residuals, float)
    runs = np.split(r, np.cumsum(lengths)[:-1]) if len(lengths) else []
    return np.array([sum(float(x[:len(x) - k] @ x[k:]) for x in runs if len(x) > k) for k in range(max_lag + 1)])


def correlation_time(residuals, lengths, max_lag: int = 25) -> float:
    """The integrated autocorrelation ``tau = 1 + 2 sum_k rho_k`` of edge residuals along the
    outline: ``residuals`` (M,) in the measurement's order, ``lengths`` the number of them per
    camera (runs that are not correlated with each other). ``rho_k`` is the lag-k product sum
    over the lag-0 one, the residuals' mean not removed (a shared offset is an error every
    sample makes: fully correlated); the sum stops at the first ``rho_k <= 0`` or at
    ``max_lag`` (Geyer's initial positive sequence). 1 for independent residuals, about the
    number of samples one error spans otherwise."""
    return tau_of_lag_sums(lag_sums(residuals, lengths, max_lag))


class NoiseHistory:
    """The residuals' statistics of :func:`inflated_noise` pooled over frames: each frame's lag
    product sums (:func:`lag_sums`) and residual count added to the past's, which is weighted by
    ``memory`` (0: this frame alone, the statistics of one frame), separately per ``key`` (the
    whole measurement, a part of the hand).

    Why: one frame's few hundred residuals give a noisy correlation time and mean square (on
    the report's white-background sequence the inflated variance of consecutive frames of
    ``ukf-rigid-hand`` ranged over 16-437 px^2, once 28,000), and the error covariance it sets,
    ``K R_true K^T``, follows it frame by frame: the frames where the estimate came out low
    (the rotation's standard deviation 0.1 degree between frames of 0.7) made the NEES's
    mean (30; its median 10). The noise a frame's edges really have changes with the pose
    slowly, as the errors do (their lag-1 correlation over frames is 0.9 there)."""

    def __init__(self, memory: float = 0.9):
        if not 0.0 <= memory < 1.0:
            raise ValueError(f"noise_memory must lie in [0, 1), not {memory}")
        self.memory = float(memory)
        self.sums: dict = {}

    def pool(self, key, sums, count) -> tuple[np.ndarray, float]:
        """Add one frame's lag sums (K,) and residual count under ``key``; the pooled pair."""
        sums = np.asarray(sums, float)
        past = self.sums.get(key)
        if past is not None and len(past[0]) == len(sums):
            sums, count = self.memory * past[0] + sums, self.memory * past[1] + count
        self.sums[key] = (sums, float(count))
        return sums, float(count)


def inflated_noise(m: EdgeMeasurement, residuals, sigma_px: float, max_lag: int = 25, *,
                   history: NoiseHistory | None = None, key="all") -> tuple[float, float, float]:
    """The edge noise variance an honest update uses, from the post-fit residuals of a first
    update with ``sigma_px``: ``tau * max(sigma_px^2, mean(r^2))`` (:func:`correlation_time`:
    ``M`` residuals correlated over ``tau`` samples carry the information of ``M / tau``
    independent ones); with a ``history`` both from this frame's statistics pooled with the
    past frames' under ``key`` (:class:`NoiseHistory`). Returns (variance, tau, robust spread
    of this frame's residuals: 1.4826 times their median absolute value, which edges of other
    surfaces do not move)."""
    r = np.asarray(residuals, float)
    sums = lag_sums(r, [len(c[1]) for c in m.per_camera], max_lag)
    count = float(len(r))
    if history is not None:
        sums, count = history.pool(key, sums, count)
    tau = tau_of_lag_sums(sums)
    ms = float(sums[0] / count) if count > 0 else 0.0
    return tau * max(sigma_px ** 2, ms), tau, float(1.4826 * np.median(np.abs(r))) if len(r) else 0.0


#: a part of the hand with fewer edge residuals than this takes the whole measurement's statistics
MIN_PART_SAMPLES = 8


def residual_groups(model, m: EdgeMeasurement) -> np.ndarray:
    """(M,) the part of the hand of every residual of ``m``, in its order: 0 the palm (with the
    forearm), ``1 + k`` digit ``k`` (:attr:`trackers.hand.model.QuadricHand.groups`)."""
    of_sample = model.groups[sample_owner(model)]
    return np.concatenate([of_sample[c[1]] for c in m.per_camera]) if m.per_camera else np.zeros(0, int)


def part_nis(v, S, groups, part: int = 0) -> float | None:
    """The NIS per degree of freedom of the residuals of one part of the hand alone (``v``
    (M,) the innovation, ``S`` (M, M) its covariance, ``groups`` (M,) from
    :func:`residual_groups`): the marginal of those components. None with fewer than
    :data:`MIN_PART_SAMPLES`."""
    sel = np.asarray(groups) == part
    n = int(sel.sum())
    if n < MIN_PART_SAMPLES:
        return None
    vp = np.asarray(v)[sel]
    return float(vp @ np.linalg.solve(np.asarray(S)[np.ix_(sel, sel)], vp)) / n


def inflated_noise_by_part(m: EdgeMeasurement, residuals, sigma_px: float, groups, max_lag: int = 25, *,
                           history: NoiseHistory | None = None) -> np.ndarray:
    """(M,) per residual the variance of :func:`inflated_noise`, computed over the residuals of
    its own part of the hand alone (``groups`` from :func:`residual_groups`): a digit whose
    edges the estimate misses does not then widen the noise of the palm's edges. A part with
    fewer than :data:`MIN_PART_SAMPLES` residuals takes the whole measurement's variance. With
    a ``history`` each part's statistics are pooled over frames under its own key (a part
    with too few residuals in a frame adds none)."""
    r = np.asarray(residuals, float)
    out = np.full(len(r), inflated_noise(m, r, sigma_px, max_lag, history=history)[0])
    groups = np.asarray(groups)
    for g in np.unique(groups):
        sel = groups == g
        if sel.sum() >= MIN_PART_SAMPLES:
            out[sel] = inflated_noise(m.subset(sel), r[sel], sigma_px, max_lag, history=history, key=int(g))[0]
    return out


class FrameToFrameCorrelation:
    """How much of one frame's edge residuals the next frame repeats: the lag-1 correlation
    ``rho`` of the post-fit residuals of the same outline sample (camera and sample index) in
    consecutive frames, the residuals' mean not removed (as :func:`correlation_time`), its
    product sums averaged over the frames with weight ``memory`` on the past (about ten
    frames: one frame's few hundred residuals give a noisy estimate).

    A filter that weighs every frame's edges as new information, while a shading bias or the
    model's mismatch with the rendered hand moves the same samples the same way frame after
    frame, averages fewer independent errors than it counts: :func:`memory_factor` says by how
    much."""

    def __init__(self, memory: float = 0.9):
        self.memory = float(memory)
        self.keys = np.zeros(0, np.int64)
        self.values = np.zeros(0)
        self.num = self.den = 0.0

    def update(self, m: EdgeMeasurement, residuals) -> float:
        """Count this frame's residuals (in ``m``'s order); ``rho`` so far (0 before two frames)."""
        r = np.asarray(residuals, float)
        keys = (np.concatenate([ci * (1 << 32) + np.asarray(c[1], np.int64) for ci, c in enumerate(m.per_camera)])
                if m.per_camera else np.zeros(0, np.int64))
        _, a, b = np.intersect1d(keys, self.keys, assume_unique=True, return_indices=True)
        if len(a):
            x, y = r[a], self.values[b]
            self.num = self.memory * self.num + float(x @ y)
            self.den = self.memory * self.den + float(np.sqrt((x @ x) * (y @ y)))
        self.keys, self.values = keys, r
        return self.num / self.den if self.den > 0 else 0.0

    def noise_factor(self, m: EdgeMeasurement, residuals, prior_cov, posterior_cov, n_pose: int) -> tuple[float, float]:
        """Count this frame's residuals (:meth:`update`) and return ``(rho, f)``: ``f`` the
        :func:`memory_factor` of a filter whose update took the pose coordinates' variances
        (the first ``n_pose`` of the state) from ``prior_cov`` to ``posterior_cov`` (the share
        kept, averaged over them)."""
        rho = self.update(m, residuals)
        retained = float(np.mean(np.diag(posterior_cov)[:n_pose] / np.diag(prior_cov)[:n_pose]))
        return rho, memory_factor(rho, retained)


def memory_factor(rho: float, retained: float) -> float:
    """The variance of a filter's estimate under measurement errors that repeat from frame to
    frame (AR(1), lag-1 correlation ``rho``) over its variance under independent ones, for
    a filter that keeps the share ``retained`` of its estimate at every update (an
    exponentially weighted average, ``retained = 1 - K``): with weights ``K a^k`` (``a =
    retained``) the sums are geometric, and the ratio is ``(1 + a rho) / (1 - a rho)``. A filter
    with no memory (``a = 0``) is not affected (1); one with a long memory (``a -> 1``) by the
    sequence's whole correlation time ``(1 + rho) / (1 - rho)``. 1 for ``rho <= 0``. A
    multi-dimensional filter is not one weighted average; the trackers take ``a`` as the mean
    over the pose coordinates of the update's variance ratio, posterior over prior."""
    if rho <= 0:
        return 1.0
    ar = min(max(retained, 0.0), 1.0) * min(rho, 0.999)
    return (1 + ar) / (1 - ar)
