"""Hands seen as skin (``hand_proposal``, our addition to [FHD09]): the arms' filters draw part
of their particles from the skin blobs that could be a hand, so that a forearm the particles
have lost (laid over the torso, where a patterned top gives edges of its own; or left behind
by a fast raise) is found again where the image shows its hand.

Detection (:func:`hand_candidates`), once a frame in the rectified left image at half
resolution: pixels whose skin probability (the head tracker's :class:`trackers.body.head.SkinChroma`,
fitted to the face) exceeds :data:`SKIN_P`, less the head's disc and the neck below it
(:data:`trackers.body.head.HEAD_MARGIN` head radii around the segment from the head point to the neck point),
in connected components of at least :data:`MIN_AREA` of a hand's disc at the person's depth.
A short sleeve leaves the forearm's skin joined to the hand's, so a component is not taken
whole: per arm, its pixel farthest from the arm's shoulder (in the image) is the hand's far end
(the finger tips of an arm held away from the body) and the hand is the component's pixels
within a hand's length (the model's extension of the forearm over the hand) of it; their centroid, at the
depth of the stereo correspondence there (the limbs' disparity map with ``limb_stereo``, the
median of its valid pixels over the hand; without the map, or where it has fewer than three
there, the head tracker's correlation search),
plus half a hand's thickness, is a candidate hand centre in the world. A component without a
depth gives no candidate.

Proposal (:func:`propose`): each particle of an arm's filter is, with probability ``share``,
replaced after the motion model by one whose hand centre (:func:`trackers.body.limbs.hand_centre`)
lies on a candidate within the arm's reach of its shoulder (chosen at random among those),
plus Gaussian noise of :data:`PROPOSAL_SIGMA_M`: its shoulder stays, and the elbow goes to the
point nearest the particle's own from which the bones reach the candidate (:func:`reach_arm`,
two-bone inverse kinematics; moving the wrist alone left the bones to the model's constraints,
which split the stretched forearm and put the hand 0.16 m off the candidate on a fast raise).
The model's constraints (:func:`trackers.body.model.solve`) then apply as to every particle. The
particles keep the likelihood as their weight: the jump to a seen hand is a component of the
motion model's mixture (as the paper's depth-noise component is), not an importance density
whose ratio to the prior would be corrected for (ICONDENSATION, Isard and Blake 1998, corrects
it; our choice keeps the filter's weights those of its likelihood). A candidate that is not a
hand (a skin-coloured object, the other hand) is left to the likelihood: its particles score
low and are resampled away.
"""

from __future__ import annotations

import cv2
import numpy as np

from . import model as mdl
from .head import HAND_HALF_THICKNESS_M, HEAD_MARGIN, stereo_depth

SKIN_P = 0.3
MIN_AREA = 0.25
HAND_RADIUS = 1.2  # the hand's radius over the forearm's (``hand_stereo`` takes the same)
PROPOSAL_SIGMA_M = 0.02
REACH_MARGIN = 1.1


def _segment_distance(px, a, b):
    """Distance (pixels) of pixel coordinates ``px`` (M, 2) from the image segment a-b."""
    ab = b - a
    t = np.clip(((px - a) @ ab) / max(float(ab @ ab), 1e-9), 0.0, 1.0)
    return np.linalg.norm(px - (a + t[:, None] * ab), axis=1)


def hand_candidates(pair, rect_from_world, left, skin, X, body: mdl.BodyModel, disparity=None, right=None) -> dict:
    """Per arm (``arm_left``, ``arm_right``), a list of candidate hand centres (3,) world from the
    skin of the rectified left image ``left`` (module docstring). ``X``: the model state (its head,
    neck and shoulders place the exclusion and the reach); ``disparity``: the limbs' disparity
    map, or None (then ``right``, the rectified right image, gives the depth by correlation)."""
    s = 2
    small = cv2.resize(left, (left.shape[1] // s, left.shape[0] // s), interpolation=cv2.INTER_AREA)
    mask = (skin.prob(small) > SKIN_P).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3)))  # centred: no shift
    (hu, nu), (hz, _) = pair.project(rect_from_world, X[[mdl.HEAD, mdl.NECK]])
    if not (np.all(np.isfinite(hu)) and np.all(np.isfinite(nu)) and hz > 0.3):
        return {"arm_left": [], "arm_right": []}
    r_head = pair.fx * body.radii["head"] / hz / s
    r_hand = pair.fx * HAND_RADIUS * body.radii["forearm_left"] / hz / s
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    comps = []
    for i in range(1, n):
        if stats[i, cv2.CC_STAT_AREA] < MIN_AREA * np.pi * r_hand ** 2:
            continue
        x0, y0, bw, bh = stats[i, :4]
        ys, xs = np.nonzero(lab[y0:y0 + bh, x0:x0 + bw] == i)
        px = np.column_stack([xs + x0, ys + y0]).astype(float) + 0.5
        keep = _segment_distance(px, (hu + 0.5) / s, (nu + 0.5) / s) > HEAD_MARGIN * r_head
        if keep.sum() >= MIN_AREA * np.pi * r_hand ** 2:
            comps.append(px[keep])
    out = {}
    for arm in ("arm_left", "arm_right"):
        k = list(mdl.LIMBS).index(arm)
        sh = X[mdl.LIMBS[arm][0]]
        reach = REACH_MARGIN * (body.limb_lengths[k].sum() + 0.5 * body.end_extension[k])
        su, _ = pair.project(rect_from_world, sh)
        su = (su + 0.5) / s  # pixel centres at integers -> the half-resolution image's continuous coordinates
        hand_px = pair.fx * body.end_extension[k] / hz / s  # the hand's length
        cands = []
        for px in comps:
            far = px[np.argmax(np.linalg.norm(px - su, axis=1))]
            hand = px[np.linalg.norm(px - far, axis=1) <= hand_px]
            uv = s * hand.mean(0) - 0.5  # the full-resolution rectified pixel (centres at integers)
            z = None
            if disparity is not None:
                ds = left.shape[1] // disparity.shape[1]
                iu = np.clip((s * hand[:, 0] / ds).astype(int), 0, disparity.shape[1] - 1)
                iv = np.clip((s * hand[:, 1] / ds).astype(int), 0, disparity.shape[0] - 1)
                d = disparity[iv, iu]
                d = d[d > 0]
                if len(d) >= 3:
                    z = pair.baseline_px / float(np.median(d))
            if z is None and right is not None:  # no map, or the matcher found nothing on the hand
                z = stereo_depth(pair, left, right, uv, s * r_hand)
            if z is None:
                continue
            c = pair.ray(rect_from_world, uv, z + HAND_HALF_THICKNESS_M)
            if np.linalg.norm(c - sh) < reach:
                cands.append(c)
        out[arm] = cands
    return out


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def reach_arm(shoulder, elbow_near, target, upper: float, forearm: float, extension: float):
    """Two-bone inverse kinematics for hand centres: (elbow, wrist) arrays (M, 3) with the
    bones ``upper`` and ``forearm`` long and the hand centre (``extension / 2`` past the wrist
    along the forearm) on ``target``; of the circle of such elbows (where the sphere of radius
    ``upper`` about the shoulder meets the sphere of radius ``forearm + extension / 2`` about
    the target) the point nearest ``elbow_near``. A target beyond the arm's reach gets the arm
    straight toward it; one nearer the shoulder than the bones allow gets the elbow in the
    direction of ``elbow_near`` and the forearm pointing at the target."""
    S, En, C = (np.asarray(x, float) for x in (shoulder, elbow_near, target))
    R = forearm + 0.5 * extension
    v = C - S
    d = np.linalg.norm(v, axis=-1, keepdims=True)
    u = _unit(v)
    a = (upper * upper - R * R + d * d) / (2.0 * np.maximum(d, 1e-12))  # along u, to the circle's centre
    h = np.sqrt(np.maximum(upper * upper - a * a, 0.0))
    w = En - S
    w = w - (w * u).sum(-1, keepdims=True) * u  # the old elbow's direction off the shoulder-target axis
    small = np.linalg.norm(w, axis=-1) < 1e-9
    if small.any():  # on the axis: any perpendicular will do
        alt = np.cross(u[small], np.array([0.0, 0.0, 1.0]))
        bad = np.linalg.norm(alt, axis=-1) < 1e-9
        alt[bad] = np.cross(u[small][bad], np.array([1.0, 0.0, 0.0]))
        w[small] = alt
    E = S + a * u + h * _unit(w)
    far = (d[:, 0] >= upper + R)
    E[far] = S[far] + upper * u[far]
    near = (d[:, 0] <= abs(upper - R))
    E[near] = S[near] + upper * _unit(En[near] - S[near])
    W = E + forearm * _unit(C - E)
    return E, W


def propose(particles, candidates, share: float, lengths, extension: float, rng) -> np.ndarray:
    """Particles (N, 3, 3) of an arm (shoulder, elbow, wrist) with, for each one with probability
    ``share``, the arm bent by :func:`reach_arm` so that its hand centre lies on one of
    ``candidates`` (chosen at random) plus noise (module docstring), its shoulder the particle's
    own and its elbow the nearest to the particle's that does it. ``lengths``: the arm's two
    bones (:attr:`trackers.body.model.BodyModel.limb_lengths`); ``extension``: its
    :attr:`trackers.body.model.BodyModel.end_extension`."""
    p = np.array(particles, float)
    if not len(candidates) or share <= 0:
        return p
    pick = np.nonzero(rng.random(len(p)) < share)[0]
    if not len(pick):
        return p
    C = np.asarray(candidates, float)[rng.integers(0, len(candidates), len(pick))]
    C = C + rng.normal(0, PROPOSAL_SIGMA_M, C.shape)
    p[pick, 1], p[pick, 2] = reach_arm(p[pick, 0], p[pick, 1], C, lengths[0], lengths[1], extension)
    return p
