"""Automatic initialisation of the hand trackers (``--init none``; report section 3.1.5: the
tracker "is initialised manually"; the detection scheme is Stenger et al.'s hierarchical
search over model templates, scored by the tracking likelihood itself).

What it is given: the calibrated rig, the first frame's images and a skin-colour table learned
from *training* sequences (:meth:`trackers.blobs.layer1.SkinModel.fit_locus`: the blob
tracker's layer 1 without the foreground, which a hand tracker does not have on its first
frame). Nothing of the tracked sequence's truth.

1. **Find the hand in each view** (the blob tracker's layers 1-2): the skin probability,
   hysteresis blobs (:func:`trackers.blobs.layer2.blobs`), the ``blobs_per_view`` largest (a
   skin-coloured object may be larger than the hand; the likelihood tells them apart). A
   blob's principal axis gives two ends (the mean of its pixels in the last ``end_share``
   along the axis at each end): with a forearm in view, one is the fingertips and the other
   the arm's end or the image border; without, the fingertips and the wrist. Each pair of
   blobs across the views whose ends lie within ``pair_px`` per end of each other's epipolar
   lines is a candidate.
2. **Triangulate**: the ends are paired across the views and triangulated
   (:meth:`models.camera.StereoRig.triangulate`): a 3D segment along the hand. A hand that
   lies along the epipolar lines (a horizontal hand before a horizontal rig) leaves the
   pairing open, so both pairings whose summed epipolar distance is within ``pairing_px`` of
   the better one are kept (and must triangulate in front of both cameras, at most
   ``max_segment_m`` apart: a hand and a forearm; the wrong pairing of a horizontal hand
   triangulates metres away); the likelihood chooses between them.
3. **Template bank, coarse** (:data:`POSTURES_DEG`: the tracker's own generic postures, not the
   scene's): for each end taken as the fingertips' end, each posture, each roll about the
   segment (``rolls``), each tilt of the hand's axis off the segment (``tilts_deg`` about the
   two other axes) and each shift along it (``shifts_m``), the wrist is placed so that the
   posture's farthest point from the wrist along the hand's axis lies at the end. Every
   template is scored in both views by a *wide* version of the tracker's fused likelihood
   (:class:`trackers.hand.likelihood.HandLikelihood` with the chamfer truncated at
   ``wide_tau_px2`` and ``wide_sigma_px``): a template is tens of millimetres and degrees off,
   and under the tracker's own truncation (10 px) every such template costs the same.
4. **Fine**: the ``keep`` best distinct templates (``distinct_m`` / ``distinct_deg`` apart) seed an
   annealed, partitioned particle search (the palm by the whole hand's likelihood, then each
   digit by its own; the noise shrinks by ``shrink`` per layer; the exponent keeps half of the
   particles' effective size, :func:`trackers.filters.particle.annealing_exponent`; the
   first half of the layers on the wide likelihood, the rest on the tracker's). Each seed has
   its own ``particles / keep`` particles, resampled among themselves: one set for all let the
   first layer's leader take every particle, and a hand turned palm-down for palm-up (whose
   outline is nearly the same) won over the right seed before it was refined. The best
   hypothesis is the trackers' start (handing ``pf-hand`` the whole final particle set, every
   seed's, made its first estimates a blend of modes: 46-117 mm at the fingertips over the
   participant-1 grasps, against 18-99 mm from the true first pose).
5. **Polish** (:meth:`AutoInitialiser._polish`): every hypothesis climbs the wide likelihood,
   then its palm the tracker's, by a compass search; the ``polish_top`` leading ones (in the
   order of step 6) then climb over all 26 coordinates. The particles leave the pose a few
   steps of their noise from the peak, along the depth most (the stereo pair's weakest
   direction), which a 1 mm step resolves.
6. **Rank by the symmetric chamfer** (:func:`reverse_chamfer`): the hypotheses are ordered by
   the tracker's log-likelihood minus the reverse chamfer term, ``w_edge * sum_c R_c / (2
   sigma^2)`` with the likelihood's own ``w_edge``, ``sigma`` and truncation, where ``R_c`` is
   the mean truncated squared distance from every image edge pixel inside the hypotheses'
   region (the union of their silhouettes, dilated by ``reverse_dilate_px``: the same pixels for
   all of them) to the nearest visible outline sample of the hypothesis. The forward chamfer
   alone asks only that the model's outline lie on image edges, never that the image's edges
   be explained, so a hypothesis that hides a part wins: the study's start pose shows the
   palm with the thumb in front of it, and the hand turned over, its thumb behind the palm,
   fits the outer outline as well with fewer predicted edges to misplace (measured on the
   realistic hands of participants 2, 4 and 5: the turned hand 168-179 degrees off led the
   right one by 1-19 log-units, and the truth scored below it too; the reverse term, 1.4-6
   px^2 lower for the right hand (the cameras' mean), the thumb's edges, puts it first). It is worked out for the
   final hypotheses alone (a few outlines at full density), not per particle.
7. **Focus** (:meth:`AutoInitialiser._focus`, ``focus``): the search of step 4 is run once
   more with all its particles on the leading hypothesis (step 4 gives each of the ``keep``
   seeds an eighth of them, too few to settle the palm's depth), and its best particle
   polished as in step 5; it replaces the leader when it is likelier.
8. **Size** (:meth:`AutoInitialiser._size`, ``sizes``): the leader is refitted with the quadric
   hand scaled to each of ``sizes`` (:func:`trackers.hand.shape.shaped_model`, all lengths and
   radii: a similarity of the nominal hand about its wrist), first moved so that the hand's
   middle stays put, then polished as in step 5, and the fits are ranked as in step 6 with the
   reverse chamfer taken over the union of all their silhouettes (the same pixels for each
   size: a hand too small leaves the image's edges unexplained, one too large puts its own
   outline off them; by the forward likelihood alone the smaller sizes won, 0.96 for a hand
   of 1.04). The participants differ from the tracker's hand by up to 8.5 % in size, and the
   nominal hand, fitted to a larger or smaller hand's image, sits 25-50 mm off in depth, the
   stereo pair's weakest direction (measured on the study's start pose: participant 2, 0.92,
   50 mm; participant 3, 1.085, 31 mm; at the true size 12-15 and 6 mm). The grid (default
   0.88-1.12 in steps of 0.04, the participants' 0.92-1.085 and a step beyond) is coarse: the
   likelihood's peak over size is flat within a step (the girth and the digits' lengths are
   not searched; the shape calibration, :mod:`trackers.hand.shape`, starts from this size).
   The result's ``scale`` and ``info["scale"]`` record it (for the best hypothesis alone: the
   others, their log-likelihoods and the particle set are the nominal hand's), with each
   size's rank in ``info["size_scores"]``; the pose is the scaled hand's wrist, and the hand
   trackers go on with the hand of that size (:class:`SelfInitialising`, ``init_size``).

What remains hard to tell apart: a flat, open hand seen face-on and the same hand turned
palm-up about its long axis (the digits' angles adjusted) have nearly the same outline,
silhouette and interior edges in both views; there the ranking can still pick the turned one.

Failure is a result: no skin blob in one of the views, or ends that do not triangulate in
front of both cameras, raise :class:`InitialisationFailed` (the tracker reports Lost and
tries again on the next frame).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from models.hand.kinematics import forward_kinematics
from models.hand.spec import DIGITS, JOINT_NAMES

from ..blobs.layer2 import blobs
from ..filters.particle import RESAMPLERS, annealing_exponent, normalise_log_weights
from ..observation.chamfer import edge_map
from .likelihood import HandLikelihood, frame_evidence, grey_image

#: The template bank's postures (degrees: abduction, flexion0..2 per digit; thumb first). Generic
#: hand shapes of reaching and grasping, the tracker's prior knowledge: a flat hand, a relaxed
#: one, a cylindrical and a spherical pre-shape half closed, a pinch pre-shape.
POSTURES_DEG = {
    "flat": {"thumb": (40, 0, 0, 0), "finger": (0, 0, 0, 0)},
    "relaxed": {"thumb": (25, 15, 10, 10), "finger": (0, 20, 25, 10)},
    "cylinder": {"thumb": (30, 20, 20, 15), "finger": (0, 35, 40, 20)},
    "sphere": {"thumb": (35, 15, 15, 10), "finger": (0, 25, 35, 20)},
    "pinch": {"thumb": (30, 25, 20, 20), "finger": (0, 30, 35, 20), "index": (0, 40, 40, 25)},
}


class InitialisationFailed(RuntimeError):
    """The hand was not found in this frame (no blob in a view, or ends that do not triangulate)."""


def posture(name: str, limits_rad) -> np.ndarray:
    """(20,) radians of a :data:`POSTURES_DEG` posture, clipped to ``limits_rad`` (20, 2)."""
    table = POSTURES_DEG[name]
    deg = {}
    for d in DIGITS:
        vals = table.get(d, table["thumb" if d == "thumb" else "finger"])
        for j, v in zip(("abduction", "flexion0", "flexion1", "flexion2"), vals):
            deg[f"{d}_{j}"] = v
    q = np.radians([deg[n] for n in JOINT_NAMES])
    return np.clip(q, limits_rad[:, 0], limits_rad[:, 1])


@dataclass
class Initialisation:
    """The initialisation's answer: ``world_from_hand`` (K, 4, 4) and ``joints_rad`` (K, 20) of
    the hypotheses, best first, their ``loglik`` (K,); the final particle set (``particles_W``,
    ``particles_q``); ``info`` (blob areas, templates scored, time); ``scale``: the size of the
    best hypothesis's hand (step 8; the rest are of the nominal hand)."""

    world_from_hand: np.ndarray
    joints_rad: np.ndarray
    loglik: np.ndarray
    particles_W: np.ndarray
    particles_q: np.ndarray
    info: dict = field(default_factory=dict)
    scale: float = 1.0


def largest_blobs(prob, n: int, *, t_max: float = 0.6, t_min: float = 0.3, min_area: int = 150) -> list[np.ndarray]:
    """The ``n`` largest hysteresis blobs (layer 2) of a skin probability image, as masks,
    largest first (fewer when there are fewer)."""
    lab, k = blobs(prob, t_max, t_min, min_area=min_area)
    areas = np.bincount(lab.ravel(), minlength=k + 1)[1:]
    return [lab == 1 + int(i) for i in np.argsort(-areas)[:n]]


def blob_ends(mask, end_share: float = 0.04) -> np.ndarray:
    """(2, 2) pixel (u, v) of the two ends of a blob along its principal axis: the mean of its
    pixels in the first and the last ``end_share`` of their order along the axis."""
    v, u = np.nonzero(mask)
    pts = np.column_stack([u, v]).astype(float)
    c = pts.mean(0)
    w, V = np.linalg.eigh(np.cov((pts - c).T))
    s = (pts - c) @ V[:, -1]
    order = np.argsort(s)
    k = max(3, int(end_share * len(s)))
    return np.stack([pts[order[:k]].mean(0), pts[order[-k:]].mean(0)])


def epipolar_px(rig, uv_left, uv_right) -> np.ndarray:
    """Distance (px, in the right image's normalised plane times its focal length) of right pixels
    from the epipolar lines of left pixels, (..., 2) each."""
    T = rig.right_from_left
    t = T[:3, 3]
    E = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]]) @ T[:3, :3]
    xl = np.column_stack([rig.left.rays_from_pixels(np.reshape(uv_left, (-1, 2))), np.ones(np.size(uv_left) // 2)])
    xr = np.column_stack([rig.right.rays_from_pixels(np.reshape(uv_right, (-1, 2))), np.ones(np.size(uv_right) // 2)])
    line = xl @ E.T
    return np.abs((line * xr).sum(1)) / np.linalg.norm(line[:, :2], axis=1) * rig.right.K[0, 0]


def reverse_chamfer(model, cameras, edges, world_from_hand, joints_rad, *, tau_px2: float, dilate_px: int) -> np.ndarray:
    """(K, cams) the reverse chamfer of K poses (module docstring, step 6) of ``model`` (one
    quadric hand, or a sequence of K: each pose its own hand, as the sizes of step 8): per camera, the mean
    of ``min(d^2, tau_px2)`` over the edge pixels of ``edges`` (per camera (H, W) bool) inside
    the union of the K poses' silhouettes dilated by ``dilate_px``, ``d`` the distance (px) to
    the nearest visible sample of the pose's outline (at full sample density, rounded to its
    pixel: the samples lie about a pixel apart, a bias the same for every pose). ``tau_px2``
    where the region holds no edge pixel."""
    import cv2

    from ..observation.chamfer import distance_transform
    from .outline import hand_outline, silhouette_mask

    W = np.asarray(world_from_hand, float).reshape(-1, 4, 4)
    q = np.asarray(joints_rad, float).reshape(-1, 20)
    models = list(model) if isinstance(model, (list, tuple)) else [model] * len(q)
    out = np.full((len(q), len(cameras)), float(tau_px2))
    kernel = np.ones((2 * dilate_px + 1, 2 * dilate_px + 1), np.uint8)
    for c, (cam, E) in enumerate(zip(cameras, edges)):
        region = np.zeros(E.shape, np.uint8)
        for k in range(len(q)):
            region |= silhouette_mask(models[k], cam, q[k], world_from_hand=W[k]).astype(np.uint8)
        pix = np.argwhere(E & (cv2.dilate(region, kernel) > 0))
        if not len(pix):
            continue
        h, w = E.shape
        one = all(m is models[0] for m in models)  # one hand: its outlines in one batch
        batch = hand_outline(models[0], cam, q, world_from_hand=W) if one else None
        for k in range(len(q)):
            o, j = (batch, k) if one else (hand_outline(models[k], cam, q[k:k + 1], world_from_hand=W[k:k + 1]), 0)
            uv = np.rint(o.uv_px[j][o.visible[j]]).astype(int)
            canvas = np.zeros((h, w), bool)
            canvas[uv[:, 1], uv[:, 0]] = True  # visible samples lie inside the image (hand_outline)
            d = distance_transform(canvas)[pix[:, 0], pix[:, 1]]
            out[k, c] = float(np.minimum(d.astype(float) ** 2, tau_px2).mean())
    return out


def polish_directions(cameras, point) -> np.ndarray:
    """(4, 3) the compass search's translation directions at ``point`` (world): along each of
    the first two cameras' rays through it, and the first camera's image axes. Along a ray
    the hand stays put in that camera's image and moves by the disparity in the other's: the
    ridge of the stereo likelihood, which steps along the world's axes (each of which moves
    the hand in both images at once) climb only in zigzags, stopping tens of millimetres short
    in depth (measured on the study's start pose: 26 mm with the world's axes)."""
    out = []
    for cam in cameras[:2]:
        R, t = cam.cam_from_world[:3, :3], cam.cam_from_world[:3, 3]
        d = np.asarray(point, float) + R.T @ t  # point minus the camera's centre
        out.append(d / np.linalg.norm(d))
    R0 = cameras[0].cam_from_world[:3, :3]
    return np.array(out + [R0[0], R0[1]])


def _likelihood_like(lik: HandLikelihood, model, **override) -> HandLikelihood:
    """A likelihood of ``model`` with the weights, truncation and stride of ``lik`` (``override``
    replaces some: ``tau_px2``, ``sigma_px``)."""
    kw = dict(tau_px2=lik.tau, sigma_px=lik.sigma, w_edge=lik.w_edge, w_silhouette=lik.w_sil, stride=lik.stride)
    return HandLikelihood(model, **(kw | override))


def _turn_deg(Wa, Wb) -> float:
    """The angle (degrees) between two poses' orientations ((4, 4) each)."""
    return float(np.degrees(np.linalg.norm(Rotation.from_matrix(Wa[:3, :3].T @ Wb[:3, :3]).as_rotvec())))


def _frame_with_x_along(d) -> np.ndarray:
    """A rotation whose first column is the unit vector ``d`` (the other two: any completion)."""
    d = d / np.linalg.norm(d)
    a = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(a, d)
    y /= np.linalg.norm(y)
    return np.column_stack([d, y, np.cross(d, y)])


class AutoInitialiser:
    """The search of the module docstring; its parameters are its named constants, with
    ``likelihood`` the tracker's own (:class:`HandLikelihood`) and ``skin_table`` the learned
    skin histogram. ``init(rig cameras, images, rng)`` -> :class:`Initialisation`."""

    def __init__(self, likelihood: HandLikelihood, skin_table, *, rolls: int = 12, tilts_deg=(-20.0, 0.0, 20.0),
                 shifts_m=(-0.02, 0.0, 0.02), keep: int = 8, particles: int = 128, layers: int = 8,
                 sigma_m: float = 0.01, sigma_rad: float = 0.12, sigma_joint_rad: float = 0.12, shrink: float = 0.75,
                 distinct_m: float = 0.02, distinct_deg: float = 20.0, factor: int = 4, roi_margin_px: int = 24,
                 pivot_m: float = 0.045, pairing_px: float = 10.0, pair_px: float = 30.0, blobs_per_view: int = 2,
                 max_segment_m: float = 0.7, t_max: float = 0.6, t_min: float = 0.3, min_area: int = 150,
                 polish_m: float = 0.004, polish_rad: float = 0.04, polish_halvings: int = 3, polish_rounds: int = 12,
                 polish_top: int = 3, wide_tau_px2: float = 400.0, wide_sigma_px: float = 6.0,
                 reverse_dilate_px: int = 2, symmetric: bool = True, focus: bool = True,
                 sizes=(0.88, 0.92, 0.96, 1.0, 1.04, 1.08, 1.12), batch: int = 512):
        self.likelihood, self.skin = likelihood, skin_table
        self.model = likelihood.model
        #: the wide likelihood of the coarse bank and the first half of the search (module docstring)
        self.wide = _likelihood_like(likelihood, self.model, tau_px2=wide_tau_px2, sigma_px=wide_sigma_px)
        self._sized: dict = {}
        self.limits = self.model.spec.limits_rad
        self.p = dict(rolls=int(rolls), tilts_deg=tuple(tilts_deg), shifts_m=tuple(shifts_m), keep=int(keep),
                      particles=int(particles), layers=int(layers), sigma_m=sigma_m, sigma_rad=sigma_rad,
                      sigma_joint_rad=sigma_joint_rad, shrink=shrink, distinct_m=distinct_m, distinct_deg=distinct_deg,
                      factor=int(factor), roi_margin_px=int(roi_margin_px), pivot_m=pivot_m, pairing_px=pairing_px, pair_px=pair_px,
                      blobs_per_view=int(blobs_per_view), max_segment_m=max_segment_m, t_max=t_max, t_min=t_min,
                      min_area=int(min_area), polish_m=polish_m, polish_rad=polish_rad,
                      polish_halvings=int(polish_halvings), polish_rounds=int(polish_rounds),
                      polish_top=int(polish_top), reverse_dilate_px=int(reverse_dilate_px), symmetric=bool(symmetric),
                      focus=bool(focus), sizes=tuple(float(x) for x in sizes), batch=int(batch))
        if not self.p["sizes"] or min(self.p["sizes"]) <= 0:
            raise ValueError(f"AutoInitialiser: sizes must be positive scale factors, got {sizes!r}")
        self.postures = {n: posture(n, self.limits) for n in POSTURES_DEG}
        self._last_reverse: dict = {}
        self._last_sizes: dict = {}
        self._size_evaluations = 0
        # the farthest point of each posture from the wrist along the hand's x axis (tips, joints; + a tip's radius)
        self.reach = {n: float(forward_kinematics(self.model.spec, q)["points"][:, 0].max()) + 0.008
                      for n, q in self.postures.items()}

    # -- step 1-2 -------------------------------------------------------------------------------
    def locate(self, rig, images):
        """Per camera the mask of the blobs used, the 3D segments (2, 3) between paired ends of
        every pair of blobs (the ``blobs_per_view`` largest in each view) that the epipolar
        geometry admits, and the best pairing's epipolar distance (px)."""
        p = self.p
        per_view = []
        for cam, img in zip(rig.cameras, images):
            prob = self.skin.probability(img, np.zeros(np.asarray(img).shape[:2], bool))
            found = largest_blobs(prob, p["blobs_per_view"], t_max=p["t_max"], t_min=p["t_min"], min_area=p["min_area"])
            if not found:
                raise InitialisationFailed(f"no skin blob of {p['min_area']} px or more in camera {cam.name}")
            per_view.append(found)
        segments, used, best = [], [np.zeros_like(per_view[0][0]), np.zeros_like(per_view[1][0])], np.inf
        for ml in per_view[0]:
            for mr in per_view[1]:
                el, er = blob_ends(ml), blob_ends(mr)
                errors = [float(epipolar_px(rig, el, er).sum()), float(epipolar_px(rig, el, er[::-1]).sum())]
                if min(errors) > 2 * p["pair_px"]:
                    continue  # not the same object
                best = min(best, min(errors))
                for pairing, err in zip((er, er[::-1]), errors):
                    if err > min(errors) + p["pairing_px"]:
                        continue  # clearly off the epipolar lines
                    ends = rig.triangulate(el, pairing)
                    length = float(np.linalg.norm(ends[1] - ends[0]))
                    if all((cam.to_cam(ends)[:, 2] > 0.05).all() for cam in rig.cameras) and length <= p["max_segment_m"]:
                        segments.append(ends)
                        used[0] |= ml
                        used[1] |= mr
        if not segments:
            raise InitialisationFailed("no skin blobs pair across the views into a segment in front of both cameras, "
                                       f"at most {p['max_segment_m']} m long")
        return used, segments, best

    def evidence(self, rig, images, masks):
        """The cameras' evidence for the search (:func:`trackers.hand.likelihood.frame_evidence`
        with the skin table), each view cut to its blobs' box (``masks``, from :meth:`locate`)
        widened by ``roi_margin_px``."""
        r = self.p["roi_margin_px"]
        rois = []
        for m in masks:
            v, u = np.nonzero(m)
            rois.append((u.min() - r, v.min() - r, u.max() + r, v.max() + r))
        return frame_evidence(images, rig.cameras, skin=None, background=None, skin_table=self.skin,
                              factor=self.p["factor"], rois=rois)

    # -- step 3 ---------------------------------------------------------------------------------
    def templates(self, segments) -> tuple[np.ndarray, np.ndarray, list]:
        """The coarse bank (module docstring, step 3) along each 3D segment (2, 3):
        world_from_hand (N, 4, 4), joints (N, 20), and the posture name of each."""
        p = self.p
        Ws, qs, names = [], [], []
        rolls = np.arange(p["rolls"]) * 2 * np.pi / p["rolls"]
        tilts = np.radians(p["tilts_deg"])
        ends_pairs = [(e[1], e[0]) for e in segments] + [(e[0], e[1]) for e in segments]
        for tip, base in ends_pairs:
            R_axis = _frame_with_x_along(tip - base)
            for name, q in self.postures.items():
                for roll in rolls:
                    for ty in tilts:
                        for tz in tilts:
                            R = R_axis @ Rotation.from_euler("XYZ", [roll, ty, tz]).as_matrix()
                            for s in p["shifts_m"]:
                                W = np.eye(4)
                                W[:3, :3] = R
                                W[:3, 3] = tip - R[:, 0] * (self.reach[name] + s)
                                Ws.append(W)
                                qs.append(q)
                                names.append(name)
        return np.array(Ws), np.array(qs), names

    def _score(self, ev, W, q, part=None, wide: bool = False, liks=None) -> np.ndarray:
        """Log-likelihoods of the poses ``W`` (N, 4, 4), ``q`` (N, 20), in batches; ``liks``: the
        (tracker's, wide) likelihood pair of another hand size (:meth:`_likelihoods`), default
        the nominal hand's."""
        b = self.p["batch"]
        tracker_lik, wide_lik = liks or (self.likelihood, self.wide)
        if liks is not None:  # step 8's
            self._size_evaluations += len(q)
        lik = wide_lik if wide else tracker_lik
        return np.concatenate([lik.loglik(ev, q[i:i + b], W[i:i + b], part=part) for i in range(0, len(q), b)])

    def _distinct(self, W, order) -> list[int]:
        p = self.p
        kept = []
        for i in order:
            ok = True
            for j in kept:
                dp = np.linalg.norm(W[i, :3, 3] - W[j, :3, 3])
                ang = _turn_deg(W[i], W[j])
                if dp < p["distinct_m"] and ang < p["distinct_deg"]:
                    ok = False
                    break
            if ok:
                kept.append(int(i))
            if len(kept) == p["keep"]:
                break
        return kept

    # -- step 4 ---------------------------------------------------------------------------------
    def _refine(self, ev, W, q, rng):
        """The annealed, partitioned search from seeds ``W`` (K, 4, 4), ``q`` (K, 20) (module
        docstring, step 4): the final particles and their log-likelihoods."""
        p = self.p
        K = len(W)
        n = max(2, p["particles"] // K)
        N = n * K
        group = np.arange(N) // n  # particle i refines seed group[i]; resampled within its group
        W, q = W[group].copy(), q[group].copy()
        c = np.array([p["pivot_m"], 0.0, 0.0])
        parts = [(None, None)] + [(1 + k, 4 * k + np.arange(4)) for k in range(5)]
        ll = None
        for m in range(p["layers"]):
            scale = p["shrink"] ** m
            for part, dims in parts:
                if part is None:  # the palm: a rotation about its middle, then a shift
                    dR = Rotation.from_rotvec(rng.normal(size=(N, 3)) * p["sigma_rad"] * scale).as_matrix()
                    R = W[:, :3, :3] @ dR
                    W[:, :3, 3] += np.einsum("nij,j->ni", W[:, :3, :3] - R, c) + rng.normal(size=(N, 3)) * p["sigma_m"] * scale
                    W[:, :3, :3] = R
                else:
                    q[:, dims] += rng.normal(size=(N, 4)) * p["sigma_joint_rad"] * scale
                    q = np.clip(q, self.limits[:, 0], self.limits[:, 1])
                ll = self._score(ev, W, q, part, wide=m < p["layers"] // 2)
                keep = np.empty(N, int)
                for g in range(K):
                    sel = np.flatnonzero(group == g)
                    logw = normalise_log_weights(annealing_exponent(ll[sel], 0.5) * ll[sel])
                    keep[sel] = sel[RESAMPLERS["systematic"](np.exp(logw), rng)]
                W, q, ll = W[keep], q[keep], ll[keep]
        return W, q, self._score(ev, W, q)

    def _polish(self, ev, W, q, joints: bool = True, wide: bool = False, liks=None):
        """A compass search from one pose (module docstring, step 5): per round, every
        coordinate of the palm (translation along :func:`polish_directions`, rotation about the
        palm's three axes through its middle) and every joint angle one step up and down, in one
        batch; the best move
        is taken while it raises the likelihood, else the steps halve, from ``polish_m`` /
        ``polish_rad`` for ``polish_halvings`` halvings."""
        p = self.p
        c = np.array([p["pivot_m"], 0.0, 0.0])
        best = float(self._score(ev, W[None], q[None], wide=wide, liks=liks)[0])
        s_m, s_rad = p["polish_m"], p["polish_rad"]
        for _ in range(p["polish_halvings"] + 1):
            for _ in range(p["polish_rounds"]):
                Ws, qs = [], []
                for axis in polish_directions([e.camera for e in ev], W[:3, 3]):
                    for sign in (-1.0, 1.0):
                        Wt = W.copy()
                        Wt[:3, 3] += sign * s_m * axis
                        Ws.append(Wt)
                        qs.append(q)
                for axis in range(3):
                    for sign in (-1.0, 1.0):
                        dR = Rotation.from_rotvec(np.eye(3)[axis] * sign * s_rad).as_matrix()
                        Wr = W.copy()
                        Wr[:3, :3] = W[:3, :3] @ dR
                        Wr[:3, 3] += (W[:3, :3] - Wr[:3, :3]) @ c
                        Ws.append(Wr)
                        qs.append(q)
                for j in range(20 if joints else 0):
                    for sign in (-1.0, 1.0):
                        qj = q.copy()
                        qj[j] = np.clip(q[j] + sign * 2 * s_rad, self.limits[j, 0], self.limits[j, 1])
                        Ws.append(W)
                        qs.append(qj)
                ll = self._score(ev, np.array(Ws), np.array(qs), wide=wide, liks=liks)
                k = int(np.argmax(ll))
                if ll[k] <= best:
                    break
                best, W, q = float(ll[k]), Ws[k], qs[k]
            s_m, s_rad = s_m / 2, s_rad / 2
        return W, q, best

    def _focus(self, ev, W, q, ll, rng):
        """Step 7 (module docstring): the search of step 4 again with every particle on the
        leading hypothesis alone, its best particle polished; the leader is replaced when that
        is likelier and within ``distinct_deg`` of it (the same orientation's mode)."""
        FW, Fq, fll = self._refine(ev, W[None], q[None], rng)
        k = int(np.argmax(fll))
        FWk, Fqk, _ = self._polish(ev, FW[k], Fq[k], wide=True)
        FWk, Fqk, fk = self._polish(ev, FWk, Fqk)
        return (FWk, Fqk, fk) if fk > ll and _turn_deg(W, FWk) < self.p["distinct_deg"] else (W, q, ll)

    def _likelihoods(self, scale: float):
        """The (tracker's, wide) likelihood pair of the hand ``scale`` times the nominal size
        (:func:`trackers.hand.shape.shaped_model`; the same weights and truncations), cached."""
        if scale not in self._sized:
            from .shape import shaped_model

            model = shaped_model(self.model, scale, {})
            self._sized[scale] = (_likelihood_like(self.likelihood, model), _likelihood_like(self.wide, model))
        return self._sized[scale]

    def _size(self, rig, edges, ev, W, q, ll):
        """Step 8 (module docstring): the leader refitted at each size of ``sizes``, scaled
        about the hand's middle and polished (palm, then all 26 coordinates), the fits ranked
        as in step 6 (the reverse chamfer over the union of all the fits' silhouettes: a hand
        too small leaves image edges unexplained, one too large misplaces its own). Returns
        the winner's scale, pose and log-likelihood (the nominal hand's fit as given)."""
        mid = np.array([0.5 * self.model.spec.hand_length_m, 0.0, 0.0])
        fits = [(1.0, W, q, ll)]
        self._size_evaluations = 0
        for s in self.p["sizes"]:
            if s == 1.0:
                continue
            liks = self._likelihoods(s)
            Ws = W.copy()
            Ws[:3, 3] += (1.0 - s) * (W[:3, :3] @ mid)
            Ws, qs, _ = self._polish(ev, Ws, q, joints=False, liks=liks)
            fits.append((s, *self._polish(ev, Ws, qs, liks=liks)))
        score = np.array([f[3] for f in fits])
        if self.p["symmetric"]:
            lik = self.likelihood
            models = [self.model if f[0] == 1.0 else self._likelihoods(f[0])[0].model for f in fits]
            rc = reverse_chamfer(models, list(rig.cameras), edges, np.array([f[1] for f in fits]),
                                 np.array([f[2] for f in fits]), tau_px2=lik.tau, dilate_px=self.p["reverse_dilate_px"])
            score = score - lik.w_edge * rc.sum(1) / (2 * lik.sigma ** 2)
        self._last_sizes = {f[0]: float(v) for f, v in zip(fits, score)}
        k = int(np.argmax(score))
        self._size_reverse = float(rc[k].mean()) if self.p["symmetric"] else None
        return fits[k]

    def _ranking(self, rig, edges, W, q, ll, which) -> dict:
        """Per hypothesis index in ``which``: its log-likelihood minus the reverse chamfer
        term (module docstring, step 6; the log-likelihood alone with ``symmetric=False``, the
        ablation); the reverse costs kept for the result's info."""
        lik = self.likelihood
        if not self.p["symmetric"]:
            return {i: float(ll[i]) for i in which}
        rc = reverse_chamfer(self.model, list(rig.cameras), edges, W[which], q[which], tau_px2=lik.tau,
                             dilate_px=self.p["reverse_dilate_px"])
        self._last_reverse = {i: float(r.mean()) for i, r in zip(which, rc)}
        return {i: float(ll[i]) - lik.w_edge * float(r.sum()) / (2 * lik.sigma ** 2) for i, r in zip(which, rc)}

    def init(self, rig, images, rng) -> Initialisation:
        t0 = time.perf_counter()
        p = self.p
        masks, segments, epi = self.locate(rig, images)
        ev = self.evidence(rig, images, masks)
        W, q, names = self.templates(segments)
        ll = self._score(ev, W, q, wide=True)
        seeds = self._distinct(W, np.argsort(-ll))
        t_coarse = time.perf_counter() - t0
        PW, Pq, pll = self._refine(ev, W[seeds], q[seeds], rng)
        order = np.argsort(-pll)
        best = self._distinct(PW, order)
        for i in best:  # every hypothesis polished by the compass search on the wide likelihood, then its palm on
            PW[i], Pq[i], _ = self._polish(ev, PW[i], Pq[i], wide=True)  # the tracker's, then the leaders' 26 DOF
            PW[i], Pq[i], pll[i] = self._polish(ev, PW[i], Pq[i], joints=False)
        edges = [edge_map(grey_image(img)) for img in images]
        rank = self._ranking(rig, edges, PW, Pq, pll, best)
        best = sorted(best, key=lambda i: -rank[i])
        for i in best[:p["polish_top"]]:
            PW[i], Pq[i], pll[i] = self._polish(ev, PW[i], Pq[i])
        rank = self._ranking(rig, edges, PW, Pq, pll, best)
        best = sorted(best, key=lambda i: -rank[i])
        if p["focus"]:
            PW[best[0]], Pq[best[0]], pll[best[0]] = self._focus(ev, PW[best[0]], Pq[best[0]], pll[best[0]], rng)
        scale = 1.0
        if p["sizes"] != (1.0,):
            scale, PW[best[0]], Pq[best[0]], pll[best[0]] = self._size(rig, edges, ev, PW[best[0]], Pq[best[0]],
                                                                       pll[best[0]])
            if self._size_reverse is not None:
                self._last_reverse[best[0]] = self._size_reverse
        info = {"blob_px": [int(m.sum()) for m in masks], "ends_epipolar_px": epi, "pairings": len(segments),
                "templates": len(W),
                "seed_postures": [names[i] for i in seeds], "coarse_best_loglik": float(ll[seeds[0]]),
                "coarse_s": t_coarse, "init_s": time.perf_counter() - t0,
                "best_reverse_chamfer_px2": self._last_reverse.get(best[0]), "scale": scale,
                "size_scores": {f"{k:.2f}": v for k, v in self._last_sizes.items()},
                "evaluations": len(W) + (1 + p["focus"]) * (p["particles"] * p["layers"] * 6 + p["particles"])
                + self._size_evaluations}
        return Initialisation(PW[best], Pq[best], pll[best], PW, Pq, info, scale)


def has_declared_pose(init) -> bool:
    """Whether ``init`` declares the first frame's pose (``world_from_hand``, ``joints_rad``,
    ``time_s``): a manual initialisation; without one a hand tracker initialises itself."""
    return bool(init) and {"world_from_hand", "joints_rad", "time_s"} <= set(init)


def skin_table_of(name: str, init) -> object:
    """The learned skin histogram a tracker's ``--init none`` needs (``init["skin_model"]``), or
    a ValueError that says how to give one."""
    if not init or init.get("skin_model") is None:
        raise ValueError(f"{name} --init none finds the hand by skin colour: give a training sequence of its "
                         "skin-colour histogram (--train)")
    return init["skin_model"]


def try_initialise(auto: AutoInitialiser, cams, images, rng):
    """The initialisation on one frame for a tracker: an :class:`Initialisation`, or
    :class:`trackers.protocol.Lost` saying why the hand was not found (the tracker tries
    again on the next frame)."""
    from models.camera import StereoRig

    from ..geometry.quadric import GeometryError
    from ..protocol import Lost

    try:
        return auto.init(StereoRig(*cams), images, rng)
    except (InitialisationFailed, GeometryError) as e:
        return Lost(f"initialising: {e}")


class SelfInitialising:
    """What the UKF hand trackers add for ``--init none`` (they carry ``model``, ``name``,
    ``reset`` and a Gaussian state ``g`` whose first 6 coordinates are the palm pose):
    :meth:`_wait_for_hand` in ``reset`` when no pose is declared, :meth:`_auto_step` as the
    step until the hand is found, which then resets the filter at the best hypothesis (its
    declared initial covariance around it) and returns that pose as the frame's estimate.
    With the tracker's ``init_size`` parameter (default on) the filter goes on with the hand
    of the size found (step 8), reported as the estimate's ``info.shape`` (scale, digit
    factors 1), through which the scores take the keypoints; the nominal hand is back on
    the next ``reset``.
    The tracker gives ``_pose_cov()``, its palm covariance in the protocol's coordinates (this
    module cannot import :func:`trackers.hand.rigid_ukf.pose_covariance`: rigid_ukf imports it)."""

    def _wait_for_hand(self, rig, init) -> bool:
        """True when ``init`` declares a pose; else prepares the search and returns False."""
        self.auto = None
        self.model = self.__dict__.setdefault("nominal_model", self.model)  # a size found is the sequence's
        if has_declared_pose(init):
            return False
        self.auto = AutoInitialiser(HandLikelihood(self.model), skin_table_of(self.name, init))
        self.auto_rng = np.random.default_rng(0)
        self.cams = list(rig.cameras)
        return True

    def _auto_step(self, frame):
        from models.camera import StereoRig

        from ..protocol import Estimate

        cams = frame.rig.cameras if frame.rig is not None else self.cams
        res = try_initialise(self.auto, cams, list(frame.images.values()), self.auto_rng)
        if not isinstance(res, Initialisation):
            return res
        self.reset(StereoRig(*cams), {"world_from_hand": res.world_from_hand[0], "joints_rad": res.joints_rad[0],
                                      "time_s": float(frame.time_s)})
        shape = None
        if self.params["init_size"] and res.scale != 1.0:  # the filter goes on with the hand of the size found
            from .shape import shaped_model

            self.model = shaped_model(self.nominal_model, res.scale, {})
            shape = {"scale": float(res.scale), "digit_length": {d: 1.0 for d in DIGITS}}
        joints = getattr(self, "joints", None)
        joints = res.joints_rad[0] if joints is None else joints
        cov = self._pose_cov()
        info = {"initialisation": res.info | {"hypotheses": len(res.loglik), "best_loglik": float(res.loglik[0])}}
        if shape:
            info["shape"] = shape
        return Estimate(res.world_from_hand[0], np.asarray(joints, float).copy(), cov, None, None, info)
