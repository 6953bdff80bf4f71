"""The fused image likelihood of the hand's particle filter (report sections 3.1.2.3-3.1.2.6):
the oriented chamfer cost with truncation (3.61-3.62) and the skin-silhouette term
(3.63-3.64), in every camera, for a stack of poses at once.

Per frame (:func:`frame_evidence`), per camera: Canny edges split by gradient orientation
into ``channels`` bins and distance-transformed (:func:`trackers.observation.chamfer.oriented_transforms`),
and the skin log-ratio image ``log p_skin - log p_bg`` (:mod:`trackers.observation.skin`),
clipped to ``+-ratio_clip`` (one saturated pixel must not outweigh a finger) and summed over
blocks of ``factor x factor`` pixels: the reduced-resolution silhouette image.

Per pose (:meth:`HandLikelihood.loglik`), per camera:

- chamfer: the quadric hand's outline with self-occlusion (:func:`trackers.hand.outline.hand_outline`)
  at every ``stride``-th sample (the coarser samples a chamfer needs); each visible sample
  reads the transform of its normal's orientation bin bilinearly, ``min(DT^2, tau)``;
  the cost is the mean over the visible samples (``tau`` when none is);
- silhouette: the ray through the centre of every block in the outline's box is cast
  against the primitives' truncated solids (the same entry test as the occlusion test,
  :func:`trackers.geometry.quadric.entry_scalar`); the block's summed log-ratio counts when
  it hits. At ``factor = 1`` this is :func:`trackers.hand.outline.silhouette_mask` exactly
  (tested).

Fusion (3.1.2.6): ``log L = - w_edge * cost / (2 sigma^2) + w_silhouette * S / factor^2``
summed over the cameras, where ``S`` is the silhouette sum (so ``S / factor^2`` is a mean
log-ratio times the block count, independent of ``factor`` in expectation). The weights
stand for the pixels' dependence the cues ignore: ``w_edge`` is the number of independent
edge residuals per camera (about one per 1.5 cm of outline: ``w_edge = 40``), and
``w_silhouette = 0.02`` counts one independent pixel in fifty. Both were chosen so that, on
rendered grasps at 640x480, the likelihood along each DOF through the true pose peaks within
the probe test's tolerance and a 1 mm palm step changes ``log L`` by order one
(tests/test_hand_likelihood.py).

**Unmodelled occluders** (``occluded_px2``, off by default): the tracker has no model of the
grasped object, so at the true pose the outline of a digit the object hides is scored against
the object's surface and pays ``tau`` per sample, and a wrong pose that lays the digit along
the object's edges wins (in the hold of the grasps from above, the probe puts the thumb's and
the index's peaks 20 degrees or more off). With ``occluded_px2`` set, a sample whose pixel
``inset_px`` inside the outline has a colour neither the skin nor the background Gaussian
explains (:func:`occluder_mask`, computed by :func:`frame_evidence` with ``occluder_m2``)
costs ``occluded_px2`` instead (about a matched sample's cost: no evidence either way), and
those pixels count zero in the silhouette. Measured on participant 1's model-look trials of the
six grasp cases, 7 frames each (reach to hold): a local ascent of the likelihood started at the
true pose stays 2.0-2.3 mm (fingertips) from it with ``occluded_px2`` 4-15, 3.9 mm without
(12.5 in the cup's hold from above). It is not the default because the tracker does worse with
it: the mean fingertip error over the 12 trials (two per case) went from 18.8 to 24.0 mm with
``occluded_px2=4`` (64 particles x 3 layers: the estimate hid whole digits behind the cup,
where each sample costs only 4), and from 14.5 to 15.4 with ``occluded_px2=15`` (256 x 4).
With the fingers in four synergies (256 x 4), where a digit cannot hide on its own, it helps:
10.2 to 9.5 mm, the hidden tips of the spherical grasps from above 20-31 to 16-20 mm, 8 of the
12 trials within 10 mm instead of 7; the pinch gets worse (6.1 and 7.8 to 8.4 and 11.4 mm).
On the realistic look with the forearm (``forearm_m=0.15``), likewise: 10 of 12 within 15 mm
instead of 9, but one cylinder grasp from above fails (112 mm; the mean 19.9 against 12.6).
(Replacing (3.62)'s mean over the visible samples by a sum of per-sample log-ratios, so that a
pose gains nothing by hiding a poorly matched digit behind its own palm, was worse too: 20.1-21.7
mm against 18.8 at 64 x 3; it is not kept.)

**Why the silhouette weighs so little.** A heavier silhouette helps where the only skin in
view is the hand and hurts where it is not. Measured with pf-hand at its defaults (64 x 3) on
participant 1's 12 grasp trials (two per case), mean / median fingertip error in mm:

==================  ===========  ===========  ===========
look                0.02         0.1          0.3
==================  ===========  ===========  ===========
model               18.5 / 19.7  16.4 / 16.0  18.2 / 18.0
realistic           33.8 / 24.6  39.7 / 23.7  81.8 / 72.9
==================  ===========  ===========  ===========

With the model's look, 0.1 is better on 8 of the 12 trials (the estimate fills the hand's own
pixels, the visible tips' error falls from 15.8 to 12.6 mm). The realistic look renders the
forearm in skin colour, and the tracker's hand has no forearm: the silhouette then pays for
laying the fingers back along the forearm (the cylinder grasp from above, trial 1, ends 140 mm
off with 0.1, 18 mm with 0.02), and at 0.3 most trials go that way. 0.02 stays the default;
the bench's grasp table (bench/bench_hand_trackers.py) carries 0.1 as a row of its own. Given a
forearm (:class:`trackers.hand.model.QuadricHand` ``forearm_m``), the realistic trials improve
(21.8 mm at 0.02), but 0.1 still does not help them (23.1). With the model's look in the
synergies at 256 x 4 with the occluder term and the residual prior (:mod:`trackers.hand.pf_hand`,
"Synergies"), 0.1 brings 25 of the goal's 30 trials within 10 mm against 23 at 0.02.

The digits' partitions of the particle filter evaluate the likelihood of one digit alone
(``parts``): its own outline samples (still occluded by the whole hand) and its own
primitives' silhouette.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit

from models.camera import Camera

from ..geometry import quadric as qd
from ..geometry.occlusion import conservative_boxes
from ..observation.chamfer import edge_map, oriented_transforms
from ..observation.skin import ColourGaussian, log_ratio_image
from .model import QuadricHand
from .outline import distort_point, hand_outline, sample_owner, silhouette_mask

#: squared Mahalanobis distance beyond which a colour is explained by neither the skin nor the
#: background Gaussian (:func:`occluder_mask`): chi-square with 2 degrees of freedom at 99 %
OCCLUDER_M2 = 9.21


@dataclass(frozen=True)
class CameraEvidence:
    """One camera's evidence for one frame: ``dts`` (C, H, W) the oriented distance
    transforms; ``block_sum`` (Hb, Wb) the clipped log-ratio summed per block; ``block_rays``
    (Hb, Wb, 2) the ideal normalised ray of every block's centre; ``factor`` the block size;
    ``offset`` the image pixel of the transforms' first pixel (a region of interest)."""

    camera: Camera
    dts: np.ndarray
    block_sum: np.ndarray
    block_rays: np.ndarray
    factor: int
    offset: tuple = (0, 0)  # the transforms' pixel (0, 0) in the image
    occluder: np.ndarray | None = None  # (H, W) uint8 like dts[0]: 1 where the colour is neither skin nor background

    @cached_property
    def grid(self) -> np.ndarray:
        """:func:`ray_grid` of ``block_rays``, worked out once per evidence."""
        return ray_grid(self.block_rays)


def pooled(img, factor: int) -> np.ndarray:
    """(H // f, W // f) sums of ``img`` (H, W) over f x f blocks (a ragged border dropped)."""
    h, w = img.shape[0] // factor * factor, img.shape[1] // factor * factor
    return img[:h, :w].reshape(h // factor, factor, w // factor, factor).sum(axis=(1, 3))


def block_rays(camera: Camera, factor: int) -> np.ndarray:
    """The viewing rays (Hb, Wb, 2) of the blocks' centres (pixel ``(k + 0.5) f - 0.5``)."""
    w, h = camera.size_px
    u = (np.arange(w // factor) + 0.5) * factor - 0.5
    v = (np.arange(h // factor) + 0.5) * factor - 0.5
    uu, vv = np.meshgrid(u, v)
    return camera.rays_from_pixels(np.stack([uu, vv], -1))


_RAYS_CACHE: dict = {}


def _grid_of(ev: "CameraEvidence") -> np.ndarray:
    """The silhouette kernel's ray grid of one camera's evidence (:attr:`CameraEvidence.grid`)."""
    return ev.grid


def _cached_rays(camera: Camera, factor: int) -> np.ndarray:
    key = (camera.K.tobytes(), np.asarray(camera.dist, float).tobytes(), tuple(camera.size_px), factor)
    if key not in _RAYS_CACHE:
        _RAYS_CACHE[key] = block_rays(camera, factor)
    return _RAYS_CACHE[key]


def grey_image(rgb) -> np.ndarray:
    """(H, W) float32 grey level of an RGB image: the channels' float32 mean, summed in NumPy's
    order, without converting the whole image (the edges of the chamfer term)."""
    rgb = np.asarray(rgb)
    return (rgb[..., 0].astype(np.float32) + rgb[..., 1].astype(np.float32) + rgb[..., 2].astype(np.float32)) / np.float32(3)


def frame_evidence(images, cameras, *, skin: ColourGaussian | None, background: ColourGaussian | None,
                   channels: int = 6, canny=(40, 100), factor: int = 4, ratio_clip: float = 5.0,
                   rois=None, skin_table=None, occluder_m2: float | None = None) -> list[CameraEvidence]:
    """The per-frame precomputation (module docstring) for RGB ``images`` in the cameras'
    order. Without a skin model the silhouette term is zero. ``skin_table``: instead of the
    two Gaussians, a learned skin histogram (:class:`trackers.blobs.layer1.SkinModel`, the
    colour-only row: no foreground), whose log-odds ``log P / (1 - P)`` is the log-ratio
    (:func:`skin_log_odds`). ``rois``: per camera a pixel box
    ``(u0, v0, u1, v1)`` (or None: the whole image) to which the evidence is restricted (the
    region the particles can reach): the transforms are computed inside it alone (a sample
    outside it costs ``tau``, as one outside the image) and the silhouette's blocks outside it
    count zero. Block boundaries stay those of the whole image.

    ``occluder_m2``: with the two Gaussians (not with a skin table, which has no background
    model), the pixels whose chromaticity lies farther than this squared Mahalanobis distance
    from both the skin and the background Gaussian (:func:`occluder_mask`: an unmodelled
    occluder, the grasped object) make the ``occluder`` map, and their log-ratio counts zero in
    the silhouette (no evidence for either model); None: neither."""
    out = []
    for c, (cam, img) in enumerate(zip(cameras, images)):
        w, h = cam.size_px
        roi = None if rois is None else rois[c]
        if roi is None:
            u0, v0, u1, v1 = 0, 0, w, h
        else:  # snapped outwards to the block grid, clipped to the image
            u0, v0 = max(0, int(roi[0]) // factor * factor), max(0, int(roi[1]) // factor * factor)
            u1, v1 = min(w, -(-int(np.ceil(roi[2] + 1)) // factor) * factor), min(h, -(-int(np.ceil(roi[3] + 1)) // factor) * factor)
            if u1 - u0 < 2 * factor or v1 - v0 < 2 * factor:
                u0, v0, u1, v1 = 0, 0, w, h
        crop = np.asarray(img)[v0:v1, u0:u1]
        gray = grey_image(crop)
        dts = oriented_transforms(gray, edge_map(gray, *canny), channels).astype(np.float32)
        bs = np.zeros((h // factor, w // factor))
        lr, occ = None, None
        if skin_table is not None:
            lr = np.clip(skin_log_odds(skin_table, crop), -ratio_clip, ratio_clip)
        elif skin is not None and background is not None:
            lr = np.clip(log_ratio_image(crop, skin, background), -ratio_clip, ratio_clip)
            if occluder_m2 is not None:
                occ = occluder_mask(crop, skin, background, occluder_m2)
                lr[occ > 0] = 0.0
        if lr is not None:
            p = pooled(lr, factor)
            bs[v0 // factor:v0 // factor + p.shape[0], u0 // factor:u0 // factor + p.shape[1]] = p
        out.append(CameraEvidence(cam, dts, bs, _cached_rays(cam, factor), factor, (u0, v0), occ))
    return out


def occluder_mask(rgb, skin: ColourGaussian, background: ColourGaussian, m2: float | None = None) -> np.ndarray:
    """(H, W) uint8: 1 where the chromaticity's squared Mahalanobis distance exceeds ``m2``
    under both Gaussians (a colour neither model explains: the grasped object, in front of the
    fingers it hides), opened by a 3 x 3 square so that isolated pixels of a textured
    background do not count."""
    import cv2

    from ..observation.skin import rg_chromaticity

    m2 = OCCLUDER_M2 if m2 is None else m2
    c = rg_chromaticity(np.asarray(rgb))
    far = np.ones(c.shape[:2], bool)
    for g in (skin, background):
        d = c - np.asarray(g.mean, float)
        ci = np.linalg.inv(g.cov)
        far &= (d[..., 0] * (ci[0, 0] * d[..., 0] + ci[0, 1] * d[..., 1])
                + d[..., 1] * (ci[1, 0] * d[..., 0] + ci[1, 1] * d[..., 1])) > m2
    return cv2.morphologyEx(far.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))


def skin_log_odds(skin_table, rgb, floor: float = 0.01) -> np.ndarray:
    """(H, W) ``log P / (1 - P)`` of a learned skin histogram's colour-only probability
    (``foreground`` all False: a hand tracker has no background model), ``P`` kept in
    ``[floor, 1 - floor]``: the log-ratio ``log p(c | skin) - log p(c | not skin)`` up to the
    prior's constant, which is the same for every pose."""
    P = np.clip(skin_table.probability(rgb, np.zeros(np.asarray(rgb).shape[:2], bool)), floor, 1 - floor)
    return np.log(P / (1 - P))


def fit_colour_models(model: QuadricHand, cameras, images, *, joints_rad, world_from_hand, erode_px: int = 3,
                      margin_px: int = 12, gate: tuple | None = None,
                      background_model: QuadricHand | None = None) -> tuple[ColourGaussian, ColourGaussian]:
    """Skin and background colour Gaussians from the first frame, given the declared initial
    pose: the model's silhouette there, eroded by ``erode_px``, is the skin sample (the report
    segments it by hand); the pixels farther than ``margin_px`` from it are the background
    sample. Pools all cameras. ``gate``: the (skin, background) Gaussians in use, to re-fit
    them at an *estimated* pose: then the skin sample keeps only the pixels they call skin
    (log-ratio above 0) and the background sample only those they call background, so that a
    misplaced silhouette's table pixels, or the forearm outside the model's palm, do not teach
    the wrong colour. ``background_model``: the background sample keeps ``margin_px`` from
    this hand's silhouette instead (a hand with a forearm, whose skin is then left out of it:
    :func:`forearm_in_view`)."""
    import cv2

    skin_px, bg_px = [], []
    for cam, img in zip(cameras, images):
        m = silhouette_mask(model, cam, joints_rad, world_from_hand=world_from_hand).astype(np.uint8)
        mb = m if background_model is None else silhouette_mask(background_model, cam, joints_rad,
                                                                world_from_hand=world_from_hand).astype(np.uint8)
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * erode_px + 1,) * 2)
        inner = cv2.erode(m, k) > 0
        outer = cv2.dilate(mb, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * margin_px + 1,) * 2)) == 0
        img = np.asarray(img)
        if gate is not None:
            is_skin = log_ratio_image(img, *gate) > 0
            inner, outer = inner & is_skin, outer & ~is_skin
        skin_px.append(img[inner])
        bg_px.append(img[outer][::7])  # a thinned sample of the background is enough for two moments
    s, b = np.concatenate(skin_px), np.concatenate(bg_px)
    one = np.ones((len(s), 1), bool)
    return ColourGaussian.fit(s[:, None, :], one), ColourGaussian.fit(b[:, None, :], np.ones((len(b), 1), bool))


#: a forearm is in view when at least this share of its pixels away from the hand look like skin:
#: on the renderer's first frame of a grasp (tests/test_hand_appearance.py) 0.99 for the bare
#: forearm, 0.001 for the model's look (none), 0.58 for one in a sleeve from 5 cm behind the
#: wrist (the bare 5 cm and the arm's end are skin), which is better tracked without
FOREARM_SKIN_SHARE = 0.75
#: and it covers at least this many such pixels over the cameras (fewer: out of the images, not judged)
FOREARM_MIN_PX = 200


def forearm_in_view(hand: QuadricHand, with_forearm: QuadricHand, cameras, images, *, joints_rad, world_from_hand,
                    erode_px: int = 3, margin_px: int = 12) -> tuple[bool, float, int]:
    """Whether the first frame shows a bare forearm where ``with_forearm`` (the same hand with a
    forearm rigid with the palm) puts one, at the declared pose: the skin and background colour
    Gaussians are :func:`fit_colour_models`' (the hand's eroded silhouette, the pixels farther
    than ``margin_px`` from the forearm model's silhouette, so that a forearm in view does not
    teach the background skin), and the forearm's own pixels (its silhouette,
    eroded, farther than ``margin_px`` from the hand's) are the test: a forearm when at least
    :data:`FOREARM_SKIN_SHARE` of them have a skin log-ratio above 0, over at least
    :data:`FOREARM_MIN_PX` of them summed over the cameras (fewer, or too few hand or
    background pixels to fit the colours: not found, the share NaN). Returns (found, that share, the pixels
    tested). The testbed's realistic hand has its forearm in view, the model's look none:
    a forearm in the model then finds neither edges nor skin where it lies."""
    import cv2

    disk = lambda r: cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1,) * 2)  # noqa: E731
    arm = []
    for cam, img in zip(cameras, images):
        m_hand = silhouette_mask(hand, cam, joints_rad, world_from_hand=world_from_hand).astype(np.uint8)
        m_arm = silhouette_mask(with_forearm, cam, joints_rad, world_from_hand=world_from_hand).astype(np.uint8)
        arm.append(np.asarray(img)[(cv2.erode(m_arm, disk(erode_px)) > 0) & (cv2.dilate(m_hand, disk(margin_px)) == 0)])
    a = np.concatenate(arm)
    if len(a) < FOREARM_MIN_PX:
        return False, float("nan"), int(len(a))
    try:
        skin, background = fit_colour_models(hand, cameras, images, joints_rad=joints_rad,
                                             world_from_hand=world_from_hand, erode_px=erode_px, margin_px=margin_px,
                                             background_model=with_forearm)
    except ValueError:  # too few skin or background pixels for a Gaussian (ColourGaussian.fit)
        return False, float("nan"), int(len(a))
    share = float((log_ratio_image(a[:, None, :], skin, background) > 0).mean())
    return share >= FOREARM_SKIN_SHARE, share, int(len(a))


_NO_OCCLUDER = np.zeros((0, 0), np.uint8)


@njit(cache=True)
def _sample_cost(dts, u, v, nx, ny, tau, has_occ, occ, inset, occ_cost):
    """One sample's ``min(DT^2, tau)`` at pixel ``(u, v)`` of the distance images (already in
    their crop's coordinates), read in the channel of its normal ``(nx, ny)``'s orientation,
    bilinearly; outside the images ``tau``; on the occluder map (its pixel ``inset`` px inside
    the outline, against the outward normal, rounded) ``occ_cost``."""
    C, H, W = dts.shape
    if not (u >= 0 and u <= W - 1 and v >= 0 and v <= H - 1):
        return tau
    if has_occ:
        iu = int(np.floor(u - inset * nx + 0.5))
        iv = int(np.floor(v - inset * ny + 0.5))
        if iu >= 0 and iu < W and iv >= 0 and iv < H and occ[iv, iu]:
            return occ_cost
    a = np.arctan2(ny, nx) % np.pi
    b = min(int(a / np.pi * C), C - 1)
    u = min(u, W - 1.000001)
    v = min(v, H - 1.000001)
    u0, v0 = int(u), int(v)
    du, dv = u - u0, v - v0
    d = ((1 - du) * (1 - dv) * dts[b, v0, u0] + du * (1 - dv) * dts[b, v0, u0 + 1]
         + (1 - du) * dv * dts[b, v0 + 1, u0] + du * dv * dts[b, v0 + 1, u0 + 1])
    return min(d * d, tau)


@njit(cache=True)
def _chamfer_kernel(dts, uv, nrm, visible, tau, offset=(0.0, 0.0), occ=_NO_OCCLUDER, inset=0.0, occ_cost=0.0):
    """Per pose: the mean of :func:`_sample_cost` over its visible samples and how many there
    were. ``offset``: the distance images' top-left pixel in the image (their crop),
    subtracted from ``uv``. ``occ`` (H, W): the occluder map, or empty (none)."""
    C, H, W = dts.shape
    N, P = visible.shape
    has_occ = occ.shape[0] == H and occ.shape[1] == W
    cost = np.empty(N)
    count = np.zeros(N, np.int64)
    for n in range(N):
        s = 0.0
        c = 0
        for p in range(P):
            if not visible[n, p]:
                continue
            c += 1
            s += _sample_cost(dts, uv[n, p, 0] - offset[0], uv[n, p, 1] - offset[1], nrm[n, p, 0], nrm[n, p, 1], tau,
                              has_occ, occ, inset, occ_cost)
        count[n] = c
        cost[n] = s / c if c else tau
    return cost, count


@njit(cache=True)
def _silhouette_kernel(Q, planes, use, block_sum, rays, bounds, pbounds, grid):
    """Per pose: the summed block values whose centre ray hits any used primitive's
    truncated solid, and how many blocks hit. ``bounds`` (N, 4): the block index box
    ``[i0, j0, i1, j1]`` (inclusive) of the pose; ``pbounds`` (N, M, 4) each primitive's (a
    primitive is ray-tested only inside its own box, and a block only until a primitive hits).

    ``grid`` ``(x0, dx, y0, dy, regular)``: with ``regular`` (a lens without distortion,
    the rays an affine grid ``x = x0 + i dx``, ``y = y0 + j dy``) and the camera outside the
    primitive's quadric (``C > 0``), a ray that meets the quadric has ``B^2 >= A C``, which
    along a block row is a quadratic inequality in ``x``; where its solutions form an interval,
    only the row's blocks within it (and one more on each side, for rounding) are tested. The
    test of each block is the same either way, so the result is the same as testing them all
    (the full-resolution test against :func:`trackers.hand.outline.silhouette_mask` holds with
    and without distortion)."""
    N, M = Q.shape[0], Q.shape[1]
    total = np.zeros(N)
    hits = np.zeros(N, np.int64)
    Hb, Wb = block_sum.shape
    hit = np.zeros((Hb, Wb), np.bool_)
    gx0, gdx, gy0, gdy, regular = grid[0], grid[1], grid[2], grid[3], grid[4] > 0
    for n in range(N):
        i0, j0, i1, j1 = bounds[n, 0], bounds[n, 1], bounds[n, 2], bounds[n, 3]
        if i1 < i0 or j1 < j0:
            continue
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                hit[j, i] = False
        for m in range(M):
            if not use[m]:
                continue
            a0, b0 = max(i0, pbounds[n, m, 0]), max(j0, pbounds[n, m, 1])
            a1, b1 = min(i1, pbounds[n, m, 2]), min(j1, pbounds[n, m, 3])
            # the primitive's coefficients as scalars (kept in registers over its blocks)
            q00, q01, q02, q10, q11, q12 = Q[n, m, 0, 0], Q[n, m, 0, 1], Q[n, m, 0, 2], Q[n, m, 1, 0], Q[n, m, 1, 1], Q[n, m, 1, 2]
            q20, q21, q22, q30, q31, q32 = Q[n, m, 2, 0], Q[n, m, 2, 1], Q[n, m, 2, 2], Q[n, m, 3, 0], Q[n, m, 3, 1], Q[n, m, 3, 2]
            p00, p01, p02, p03 = planes[n, m, 0, 0], planes[n, m, 0, 1], planes[n, m, 0, 2], planes[n, m, 0, 3]
            p10, p11, p12, p13 = planes[n, m, 1, 0], planes[n, m, 1, 1], planes[n, m, 1, 2], planes[n, m, 1, 3]
            C = Q[n, m, 3, 3]
            for j in range(b0, b1 + 1):
                lo, hi = a0, a1
                if regular and C > 0:
                    # B^2 - A C along the row: d2 x^2 + d1 x + d0
                    y = gy0 + j * gdy
                    qa1 = (q01 + q10) * y + q02 + q20
                    qa0 = q11 * y * y + (q12 + q21) * y + q22
                    qb1, qb0 = q30, q31 * y + q32
                    d2 = qb1 * qb1 - C * q00
                    d1 = 2 * qb1 * qb0 - C * qa1
                    d0 = qb0 * qb0 - C * qa0
                    if d2 < 0:
                        D = d1 * d1 - 4 * d2 * d0
                        if D < -1e-9 * (d1 * d1 + 4 * abs(d2 * d0)):
                            continue  # no ray of this row meets the quadric
                        sq = np.sqrt(max(D, 0.0))
                        xa, xb = (-d1 + sq) / (2 * d2), (-d1 - sq) / (2 * d2)
                        ka = (min(xa, xb) - gx0) / gdx
                        kb = (max(xa, xb) - gx0) / gdx
                        if gdx < 0:
                            ka, kb = kb, ka
                        if kb < lo - 1 or ka > hi + 1:
                            continue
                        lo = max(lo, int(np.floor(ka)) - 1)
                        hi = min(hi, int(np.ceil(kb)) + 1)
                for i in range(lo, hi + 1):
                    if hit[j, i]:
                        continue
                    x, y = rays[j, i, 0], rays[j, i, 1]
                    # the ray t (x, y, 1) from the camera centre: A t^2 + 2 B t + C
                    A = (x * (q00 * x + q01 * y + q02) + y * (q10 * x + q11 * y + q12)
                         + (q20 * x + q21 * y + q22))
                    B = q30 * x + q31 * y + q32
                    if C > 0 and B * B < A * C:
                        continue  # the line misses the quadric (entry_scalar's answer, without its divisions)
                    t = qd.entry_scalar(A, B, C, p03, p00 * x + p01 * y + p02,
                                        p13, p10 * x + p11 * y + p12)
                    if t < np.inf:
                        hit[j, i] = True
                        total[n] += block_sum[j, i]
                        hits[n] += 1
    return total, hits


def ray_grid(rays) -> np.ndarray:
    """``(x0, dx, y0, dy, regular)`` of block rays (Hb, Wb, 2): ``regular`` 1.0 when they are
    the affine grid ``x = x0 + i dx``, ``y = y0 + j dy`` to 1e-12 (a camera without lens
    distortion or skew), else 0 (see :func:`_silhouette_kernel`)."""
    rays = np.asarray(rays, float)
    hb, wb = rays.shape[:2]
    if hb < 2 or wb < 2:
        return np.zeros(5)
    x0, y0 = rays[0, 0]
    dx, dy = (rays[0, -1, 0] - x0) / (wb - 1), (rays[-1, 0, 1] - y0) / (hb - 1)
    ok = (dx != 0 and dy != 0
          and np.abs(rays[..., 0] - (x0 + dx * np.arange(wb))[None, :]).max() <= 1e-12
          and np.abs(rays[..., 1] - (y0 + dy * np.arange(hb))[:, None]).max() <= 1e-12)
    return np.array([x0, dx, y0, dy, 1.0 if ok else 0.0])


@njit(cache=True)
def _valid_box(uv, valid):
    """Per pose the box (lo (N, 2), hi (N, 2)) of its valid samples; +inf / -inf without any."""
    N, P = valid.shape
    lo = np.full((N, 2), np.inf)
    hi = np.full((N, 2), -np.inf)
    for n in range(N):
        for p in range(P):
            if valid[n, p]:
                for k in range(2):
                    lo[n, k] = min(lo[n, k], uv[n, p, k])
                    hi[n, k] = max(hi[n, k], uv[n, p, k])
    return lo, hi


@njit(cache=True)
def _block_box(ulo, vlo, uhi, vhi, factor, hb, wb):
    """Inclusive block indices ``(i0, j0, i1, j1)`` whose centres can lie in the finite pixel
    box ``[ulo, uhi] x [vlo, vhi]``, plus one block on each side for the lens's bowing of box
    edges, clipped to the ``hb x wb`` grid (an empty range where the box lies outside it)."""
    i0 = np.ceil((ulo + 0.5) / factor - 0.5) - 1
    j0 = np.ceil((vlo + 0.5) / factor - 0.5) - 1
    i1 = np.floor((uhi + 0.5) / factor - 0.5) + 1
    j1 = np.floor((vhi + 0.5) / factor - 0.5) + 1
    return (int(min(max(i0, 0.0), wb - 1.0)), int(min(max(j0, 0.0), hb - 1.0)),
            int(min(max(i1, -1.0), wb - 1.0)), int(min(max(j1, -1.0), hb - 1.0)))


@njit(cache=True)
def _pose_blocks(lo, hi, factor, hb, wb):
    """(N, 4) each pose's block index box (:func:`_block_box`) of its pixel box ``lo``, ``hi``
    (N, 2) each; a pose whose box is not finite (no valid sample) gets an empty one."""
    out = np.empty((lo.shape[0], 4), np.int64)
    for n in range(lo.shape[0]):
        if np.isfinite(lo[n, 0]) and np.isfinite(lo[n, 1]) and np.isfinite(hi[n, 0]) and np.isfinite(hi[n, 1]):
            out[n, 0], out[n, 1], out[n, 2], out[n, 3] = _block_box(lo[n, 0], lo[n, 1], hi[n, 0], hi[n, 1], factor, hb, wb)
        else:
            out[n, 0], out[n, 1], out[n, 2], out[n, 3] = 1, 1, 0, 0  # nothing to scan
    return out


@njit(cache=True)
def _primitive_blocks(box, K, dist, max_radius, distorted, factor, hb, wb):
    """(N, M, 4) each primitive's block index box (:func:`_block_box`) of its conservative
    normalised box (N, M, 4): the box's corners and edge midpoints through the lens
    (:meth:`models.camera.Camera.lens_to_pixels`); where the box is unbounded or a point lies
    beyond the lens's ``max_radius``, the whole grid (the pose's box bounds it)."""
    N, M = box.shape[0], box.shape[1]
    out = np.empty((N, M, 4), np.int64)
    fx, s, cx, fy, cy = K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]
    xs = np.empty(3)
    ys = np.empty(3)
    for n in range(N):
        for m in range(M):
            x0, y0, x1, y1 = box[n, m, 0], box[n, m, 1], box[n, m, 2], box[n, m, 3]
            whole = not (np.isfinite(x0) and np.isfinite(y0) and np.isfinite(x1) and np.isfinite(y1))
            ulo, vlo, uhi, vhi = np.inf, np.inf, -np.inf, -np.inf
            if not whole:
                xs[0], xs[1], xs[2] = x0, (x0 + x1) / 2, x1
                ys[0], ys[1], ys[2] = y0, (y0 + y1) / 2, y1
                for a in range(3):
                    for b in range(3):
                        if a == 1 and b == 1:
                            continue  # the box's centre is not one of its eight points
                        x, y = xs[a], ys[b]
                        if distorted:
                            if np.hypot(x, y) > max_radius:
                                whole = True
                                break
                            x, y = distort_point(x, y, dist)
                        u, v = fx * x + s * y + cx, fy * y + cy
                        ulo, uhi, vlo, vhi = min(ulo, u), max(uhi, u), min(vlo, v), max(vhi, v)
                    if whole:
                        break
            if whole or not (np.isfinite(ulo) and np.isfinite(uhi) and np.isfinite(vlo) and np.isfinite(vhi)):
                out[n, m, 0], out[n, m, 1], out[n, m, 2], out[n, m, 3] = 0, 0, wb - 1, hb - 1
            else:
                out[n, m, 0], out[n, m, 1], out[n, m, 2], out[n, m, 3] = _block_box(ulo, vlo, uhi, vhi, factor, hb, wb)
    return out


class HandLikelihood:
    """The fused log-likelihood of stacks of hand poses (module docstring); the parameters
    are its named constants. ``model``: the tracker's quadric hand."""

    def __init__(self, model: QuadricHand, *, tau_px2: float = 100.0, sigma_px: float = 3.0, w_edge: float = 40.0,
                 w_silhouette: float = 0.02, stride: int = 3, occluded_px2: float | None = None, inset_px: float = 3.0):
        self.model = model
        self.occ_cost, self.inset = occluded_px2, inset_px
        self.tau, self.sigma, self.w_edge, self.w_sil, self.stride = tau_px2, sigma_px, w_edge, w_silhouette, stride
        owner = sample_owner(model)
        group = model.groups[owner]
        coarse = np.arange(len(owner)) % stride == 0
        #: per part (None: the whole hand, k: the palm group 0 or digit k's group), the coarse
        #: sample indices and the primitives it draws
        self._subset = {None: np.flatnonzero(coarse)}
        self._prims = {None: np.ones(len(model.primitives), bool)}
        for g in np.unique(model.groups):
            self._subset[int(g)] = np.flatnonzero(coarse & (group == g))
            self._prims[int(g)] = model.groups == g

    def samples(self, part: int | None = None) -> np.ndarray:
        """The coarse outline sample indices (:func:`trackers.hand.outline.sample_owner`
        order) the likelihood reads for ``part`` (None: the whole hand; 0 the palm, 1 + k
        digit k)."""
        return self._subset[part]

    def terms(self, evidence: list[CameraEvidence], joints_rad, world_from_hand, *, part: int | None = None) -> dict:
        """The terms per pose and camera: ``chamfer`` (N, cams) mean truncated squared
        distance (px^2), ``visible`` (N, cams) samples it averaged, ``silhouette`` (N, cams)
        summed log-ratio, ``blocks`` (N, cams) blocks inside the silhouette."""
        q = np.asarray(joints_rad, float).reshape(-1, 20)
        W = np.asarray(world_from_hand, float)
        W = np.broadcast_to(W, (len(q), 4, 4)) if W.ndim == 2 else W
        subset, use = self._subset[part], self._prims[part]
        N, K = len(q), len(evidence)
        out = {k: np.zeros((N, K)) for k in ("chamfer", "visible", "silhouette", "blocks")}
        bodies = self.model.body_poses(q, W)
        for c, ev in enumerate(evidence):
            cam = ev.camera
            cam_from_body = cam.cam_from_world @ bodies
            placed = self.model.placed(cam_from_body)
            box = conservative_boxes(placed[2], self.model.bound_m)  # (N, M, 4) normalised: occlusion and silhouette
            o = hand_outline(self.model, cam, q, world_from_hand=W, subset=subset, placed=placed, cam_from_body=cam_from_body,
                             boxes=box)
            occ = _NO_OCCLUDER if ev.occluder is None or self.occ_cost is None else ev.occluder
            cost, count = _chamfer_kernel(ev.dts, np.ascontiguousarray(o.uv_px), np.ascontiguousarray(o.normal_px),
                                          np.ascontiguousarray(o.visible), float(self.tau),
                                          (float(ev.offset[0]), float(ev.offset[1])), occ, float(self.inset),
                                          float(self.occ_cost or 0.0))
            out["chamfer"][:, c], out["visible"][:, c] = cost, count
            if self.w_sil:
                tot, hits = self.silhouette(ev, placed, o, use, box=box)
                out["silhouette"][:, c], out["blocks"][:, c] = tot, hits
        return out

    def silhouette(self, ev: CameraEvidence, placed, outline, use, box=None):
        """(summed log-ratio, blocks) per pose of the primitives ``use`` (M,) bool, for the
        poses' primitives ``placed`` in the camera (:meth:`QuadricHand.placed`) and their
        ``outline``."""
        cam = ev.camera
        Q, planes, centre = placed
        if box is None:
            box = conservative_boxes(centre, self.model.bound_m)  # (N, M, 4) normalised
        shape = ev.block_sum.shape
        margin = 3.0 + self.stride * 2.0  # the coarse samples' gaps (2 mm at the hand's depth is a few px)
        lo, hi = _valid_box(outline.uv_px, outline.valid)  # no valid sample: +-inf, not scanned
        lo, hi = lo - margin, hi + margin
        bounds = _pose_blocks(lo, hi, int(ev.factor), shape[0], shape[1])
        pb = _primitive_blocks(np.ascontiguousarray(box, float), np.ascontiguousarray(cam.K, float),
                               np.asarray(cam.dist, float), float(cam.max_radius) if cam.has_distortion else np.inf,
                               bool(cam.has_distortion), int(ev.factor), shape[0], shape[1])
        return _silhouette_kernel(np.ascontiguousarray(Q), np.ascontiguousarray(planes), use, ev.block_sum,
                                  ev.block_rays, bounds, pb, _grid_of(ev))

    def cues(self, t: dict, factor: int) -> tuple[np.ndarray, np.ndarray]:
        """The edge and the silhouette log-likelihood (N,) each, summed over the cameras, from
        :meth:`terms` (module docstring); their sum is :meth:`fuse`."""
        edge = -self.w_edge * t["chamfer"] / (2 * self.sigma ** 2)
        sil = self.w_sil * t["silhouette"] / factor ** 2
        return edge.sum(axis=1), sil.sum(axis=1)

    def fuse(self, t: dict, factor: int) -> np.ndarray:
        """log L (N,) from :meth:`terms` (module docstring)."""
        edge, sil = self.cues(t, factor)
        return edge + sil

    def loglik(self, evidence, joints_rad, world_from_hand, *, part: int | None = None) -> np.ndarray:
        return self.fuse(self.terms(evidence, joints_rad, world_from_hand, part=part), evidence[0].factor)
