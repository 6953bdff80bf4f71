"""Layer 3 (report section 2.3.3): from blobs to hypotheses, which are tracked over time.

Each hypothesis carries a Kalman filter over its image position and velocity (constant
velocity, :func:`trackers.filters.kalman.kf_predict`/``kf_update``) and the pixels it was
given last. Per frame:

1. every hypothesis is predicted; its pixels are *propagated* by the predicted displacement
   of its centre, and their density is spread by the uncertainty of the prediction: the
   propagated pixels are accumulated into an image and blurred by a Gaussian whose sd is
   the root of the predicted position covariance's mean eigenvalue (at least
   ``min_spread_px``), normalised to unit mass, so predictable hypotheses have
   concentrated, high densities (the report's Figures 2.10-2.11);
2. in every blob, each hypothesis' share is its density summed over the blob's pixels; a
   hypothesis takes part only in the blob where its share is largest, and only if that
   share is at least ``min_share`` of its mass. Each pixel of the blob goes to the taking
   part hypothesis of highest density there (a pixel no density reaches goes to the one
   with the nearest predicted centre). This is what lets several hypotheses share one
   merged blob and separate again;
3. a blob no hypothesis takes part in starts a new hypothesis (at rest, with a velocity
   uncertainty of ``init_speed_px_s``);
4. each hypothesis that got pixels is updated with their centroid; one that got none stays
   predicted, keeps its propagated pixels and is removed after ``max_missed`` frames;
5. **duplicates** (our rule; the report has none): a blob that splits for a frame or two (a
   far person's forearm against a sleeve's skin-like shading) starts a second hypothesis,
   which then shares the blob with the first for as long as the object lives: one false
   positive per frame (measured on ``two_people_distance.yaml``: 125 of the 180 frames at
   2 m). So when two hypotheses have taken part in the same blob in every frame for
   ``merge_after_s`` seconds and the younger has had a blob to itself for less than
   ``solo_min_s`` seconds of its life, the younger is removed (the older keeps its id and
   gets the whole blob). The second condition keeps two real objects that meet in one blob
   apart however long they stay together (a hand over the face: on ``face_hands.yaml`` the
   hand shares the face's blob for 1.1 s after 29 frames on its own; the duplicates measured
   had 1 to 10 frames on their own, 0.03-0.33 s). ``merge_after_s = 0`` turns the rule off.

**Depth scaling** (``blob_scale`` of :meth:`HypothesisTracker.step`, from the tracker's stereo
depths): a part at depth Z looks ``s = Z_ref / Z`` times the size it has at the reference
depth; a hypothesis keeps the ``s`` of the last blob it had to itself with a measured depth
(a merged blob's depth is a mixture), and its density's minimum spread (``min_spread_px``) and
a new hypothesis' speed uncertainty (``init_speed_px_s``) are scaled by it. The process noise
(``accel_px_s2``) is not: a far person's waving hand still moves 30 px a frame at 2.5 m, and
with the noise scaled by its ``s`` of 0.5 its hypothesis lost the hand in every frame and a
new one was started (measured on ``two_people_distance.yaml``: MOTA 0.89 against 0.94 at
2.5 m). **Depth gate**: where several hypotheses take part in one blob of measured depth,
those whose own depth differs from the blob's by more than the ratio ``depth_gate`` (1.5)
are left out of it as long as another one's agrees. This is what keeps a far person's hand
that passes behind a near face from taking the face's pixels (at 4 m: 11 frames of a
mislocated hypothesis without it, none with it). A blob's depth alone is not enough to
refuse a hypothesis: the stereo depth of one hand jumps by a factor 1.6 between two frames
at the image border (``face_hands.yaml``), so a hypothesis alone in its blob keeps it
whatever the depths say. Without depths every ``s`` is 1 and there is no gate: the report's
fixed pixel values.

**Camera motion**: :meth:`HypothesisTracker.move` carries every hypothesis' centre and pixels
through the image motion between two frames (:mod:`.motion`), before the prediction.

95 % uncertainty ellipses (chi-square, 2 dof: 5.991) of location and speed come from the
filter's covariance blocks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..filters.kalman import Gaussian, kf_predict, kf_update

CHI2_95_2DOF = 5.991


@dataclass
class Hypothesis:
    id: int
    g: Gaussian  # state (x, y, vx, vy), pixels and pixels per second
    pixels: np.ndarray  # (K, 2) (u, v) given at the last update, propagated while unsupported
    missed: int = 0
    age: int = 0
    centre_at_pixels: np.ndarray = field(default=None)  # the centre the pixels belong to
    scale: float = 1.0  # image size of the hypothesis' part against the reference depth's (depth scaling)
    solo_s: float = 0.0  # seconds of its life in which it was the only hypothesis of its blob
    scale_known: bool = False  # whether ``scale`` was measured (a blob with a stereo depth)

    def ellipse(self, which: str = "position") -> tuple[np.ndarray, np.ndarray, float]:
        """95 % ellipse: centre (2,), semi-axes (2,), angle of the first axis (rad)."""
        sl = slice(0, 2) if which == "position" else slice(2, 4)
        w, V = np.linalg.eigh(self.g.cov[sl, sl])
        axes = np.sqrt(np.maximum(w, 0) * CHI2_95_2DOF)
        return self.g.mean[sl].copy(), axes, float(np.arctan2(V[1, 0], V[0, 0]))


class HypothesisTracker:
    def __init__(self, accel_px_s2: float = 2000.0, centroid_sigma_px: float = 3.0, init_speed_px_s: float = 300.0,
                 *, max_missed: int = 15, min_spread_px: float = 1.5, min_share: float = 0.05, max_pixels: int = 3000,
                 merge_after_s: float = 1.0, solo_min_s: float = 0.5, depth_gate: float = 1.5):
        if not merge_after_s >= 0:
            raise ValueError(f"merge_after_s: expected seconds >= 0 (0: never merge), got {merge_after_s!r}")
        if not solo_min_s >= 0:
            raise ValueError(f"solo_min_s: expected seconds >= 0, got {solo_min_s!r}")
        if not (depth_gate == 0 or depth_gate >= 1):
            raise ValueError(f"depth_gate: expected a depth ratio >= 1 (0: no gate), got {depth_gate!r}")
        self.params = dict(accel_px_s2=accel_px_s2, centroid_sigma_px=centroid_sigma_px,
                           init_speed_px_s=init_speed_px_s, max_missed=max_missed, min_spread_px=min_spread_px,
                           min_share=min_share, max_pixels=max_pixels, merge_after_s=merge_after_s,
                           solo_min_s=solo_min_s, depth_gate=depth_gate)
        self.hyps: list[Hypothesis] = []
        self.together_s: dict[tuple[int, int], float] = {}  # (id, id) -> seconds in one blob without a break
        self.next_id = 1
        self.t = None
        self.rng = np.random.default_rng(0)  # only for subsampling a hypothesis' pixels (fixed seed)

    def _models(self, dt):
        A = np.eye(4)
        A[0, 2] = A[1, 3] = dt
        q = self.params["accel_px_s2"] ** 2
        B = np.array([[dt ** 4 / 4, dt ** 3 / 2], [dt ** 3 / 2, dt ** 2]]) * q
        Q = np.zeros((4, 4))
        for i in range(2):
            Q[np.ix_([i, i + 2], [i, i + 2])] = B
        return A, Q

    def _keep(self, pix):
        m = self.params["max_pixels"]
        if len(pix) > m:
            pix = pix[self.rng.choice(len(pix), m, replace=False)]
        return pix.astype(float)

    def move(self, mapping):
        """Carry every hypothesis into the current view: ``mapping`` takes (n, 2) pixels of
        the previous image to the current one (NaN: behind the camera). The centre is mapped;
        the pixels move with the centre their density is drawn around (over a hand's extent
        the image motion of a head's turn is close to a shift). The velocity is kept."""
        if not self.hyps:
            return
        pts = mapping(np.vstack([np.vstack([h.g.mean[:2], h.centre_at_pixels]) for h in self.hyps]))
        keep = []
        for k, h in enumerate(self.hyps):
            mean, at = pts[2 * k], pts[2 * k + 1]
            if not (np.isfinite(mean).all() and np.isfinite(at).all()):  # turned behind the camera: dropped
                continue
            keep.append(h)
            h.g = Gaussian(np.r_[mean, h.g.mean[2:]], h.g.cov)
            h.pixels = h.pixels + (at - h.centre_at_pixels)
            h.centre_at_pixels = at
        self.hyps = keep

    def density(self, h: Hypothesis, shape):
        """The propagated pixels' density (step 1), unit mass: the window ``(u0, v0)`` and
        the (h, w) float32 array of it (the density is zero outside: 4 sd beyond the pixels)."""
        H, W = shape
        shift = h.g.mean[:2] - h.centre_at_pixels
        p = np.rint(h.pixels + shift).astype(int)
        sd = max(self.params["min_spread_px"] * h.scale, float(np.sqrt(np.linalg.eigvalsh(h.g.cov[:2, :2]).mean())))
        pad = int(np.ceil(4 * sd)) + 1
        u0, v0 = max(int(p[:, 0].min()) - pad, 0), max(int(p[:, 1].min()) - pad, 0)
        u1, v1 = min(int(p[:, 0].max()) + pad, W - 1), min(int(p[:, 1].max()) + pad, H - 1)
        if u1 < u0 or v1 < v0:
            return (0, 0), np.zeros((0, 0), np.float32)
        ok = (p[:, 0] >= u0) & (p[:, 0] <= u1) & (p[:, 1] >= v0) & (p[:, 1] <= v1)
        img = np.zeros((v1 - v0 + 1, u1 - u0 + 1), np.float32)
        np.add.at(img, (p[ok, 1] - v0, p[ok, 0] - u0), 1.0)
        img = cv2.GaussianBlur(img, (0, 0), sd, borderType=cv2.BORDER_CONSTANT)
        return (u0, v0), img / max(len(p), 1)

    @staticmethod
    def _at(dens, pix):
        """A density window's values at pixels (n, 2) (u, v); zero outside the window."""
        (u0, v0), img = dens
        u, v = pix[:, 0] - u0, pix[:, 1] - v0
        ok = (u >= 0) & (v >= 0) & (u < img.shape[1]) & (v < img.shape[0])
        out = np.zeros(len(pix), np.float32)
        out[ok] = img[v[ok], u[ok]]
        return out

    def step(self, labels: np.ndarray, n_blobs: int, time_s: float, blob_scale=None) -> np.ndarray:
        """Assign the blobs of ``labels`` (H, W; 0 none, 1..n) to hypotheses; returns the
        hypothesis-id image (H, W) int32 (0: no hypothesis). ``blob_scale`` (n,): each blob's
        size against the reference depth's (module docstring; default 1)."""
        p = self.params
        dt = 0.0 if self.t is None else float(time_s) - self.t
        self.t = float(time_s)
        scales = np.ones(n_blobs) if blob_scale is None else np.asarray(blob_scale, float)
        known = np.isfinite(scales)
        scales = np.where(known, scales, 1.0)
        if dt > 0:
            A, Q = self._models(dt)
            for h in self.hyps:
                h.g = kf_predict(h.g, A, Q)
        shape = labels.shape
        dens = [self.density(h, shape) for h in self.hyps]
        out = np.zeros(shape, np.int32)
        # every blob's pixels (u, v) from one pass over the image
        flat = np.flatnonzero(labels)
        lab_of = labels.ravel()[flat]
        order = np.argsort(lab_of, kind="stable")
        flat, lab_of = flat[order], lab_of[order]
        cuts = np.searchsorted(lab_of, np.arange(1, n_blobs + 2))
        W = labels.shape[1]
        blob_pix = [np.stack([flat[a:b] % W, flat[a:b] // W], 1) for a, b in zip(cuts[:-1], cuts[1:])]
        # each hypothesis' share per blob
        share = np.zeros((len(self.hyps), n_blobs))
        for k, d in enumerate(dens):
            for b, pix in enumerate(blob_pix):
                share[k, b] = self._at(d, pix).sum()
        takes = {b: [] for b in range(n_blobs)}
        for k in range(len(self.hyps)):
            if n_blobs and share[k].max() >= p["min_share"]:
                takes[int(share[k].argmax())].append(k)
        if blob_scale is not None and p["depth_gate"] > 0:
            self._gate_by_depth(takes, scales, known)
        removed = self._merge_duplicates(takes, dt)
        for ks in takes.values():
            if len(ks) == 1:
                self.hyps[ks[0]].solo_s += dt
        assigned = {k: [] for k in range(len(self.hyps))}
        for b, pix in enumerate(blob_pix):
            ks = takes[b]
            if not ks:
                sc = float(scales[b])
                h = Hypothesis(self.next_id, Gaussian(np.array([*pix.mean(0), 0.0, 0.0]),
                                                      np.diag([p["centroid_sigma_px"] ** 2] * 2
                                                              + [(p["init_speed_px_s"] * sc) ** 2] * 2)),
                               self._keep(pix), centre_at_pixels=pix.mean(0), scale=sc, scale_known=bool(known[b]))
                self.next_id += 1
                self.hyps.append(h)
                out[pix[:, 1], pix[:, 0]] = h.id
                continue
            if len(ks) == 1:
                assigned[ks[0]].append(pix)
                if known[b]:
                    self.hyps[ks[0]].scale, self.hyps[ks[0]].scale_known = float(scales[b]), True
                continue
            D = np.stack([self._at(dens[k], pix) for k in ks])  # (len(ks), n)
            best = D.argmax(0)
            none = D.max(0) <= 0
            if none.any():
                centres = np.stack([self.hyps[k].g.mean[:2] for k in ks])
                best[none] = np.linalg.norm(pix[none][:, None] - centres[None], axis=2).argmin(1)
            for j, k in enumerate(ks):
                assigned[k].append(pix[best == j])
        R = np.eye(2) * p["centroid_sigma_px"] ** 2
        H = np.hstack([np.eye(2), np.zeros((2, 2))])
        keep = []
        for k, h in enumerate(self.hyps[:len(dens)]):
            pix = np.concatenate(assigned[k]) if assigned[k] else np.zeros((0, 2), int)
            if len(pix):
                h.g = kf_update(h.g, pix.mean(0), H, R=R)[0]
                h.pixels, h.centre_at_pixels = self._keep(pix), pix.mean(0)
                h.missed = 0
                out[pix[:, 1], pix[:, 0]] = h.id
            else:
                h.missed += 1
            h.age += 1
            if h.missed <= p["max_missed"] and k not in removed:
                keep.append(h)
        self.hyps = keep + self.hyps[len(dens):]
        return out

    def _gate_by_depth(self, takes: dict, scales, known):
        """Where several hypotheses take part in one blob of measured depth, drop those whose
        own depth differs from the blob's by more than ``depth_gate`` (as a ratio) while
        another one's agrees (module docstring; in place)."""
        gate = self.params["depth_gate"]
        for b, ks in takes.items():
            if len(ks) < 2 or not known[b]:
                continue
            fits = {k: not self.hyps[k].scale_known
                    or max(scales[b], self.hyps[k].scale) / min(scales[b], self.hyps[k].scale) <= gate for k in ks}
            if any(fits.values()):
                ks[:] = [k for k in ks if fits[k]]

    def _merge_duplicates(self, takes: dict, dt: float) -> set:
        """Step 5 of the module docstring: count the time each pair of hypotheses has shared a
        blob, drop the younger of a pair past ``merge_after_s`` that has been alone for less
        than ``solo_min_s`` from its blob's takers (in place) and return the indices to remove."""
        limit, solo_min = self.params["merge_after_s"], self.params["solo_min_s"]
        if limit <= 0:
            return set()
        together = {}
        for ks in takes.values():
            for i, a in enumerate(ks):
                for b in ks[i + 1:]:
                    pair = tuple(sorted((self.hyps[a].id, self.hyps[b].id)))
                    together[pair] = self.together_s.get(pair, 0.0) + dt
        self.together_s = together  # a pair apart in this frame starts again from 0
        removed = set()
        for ks in takes.values():
            for a in list(ks):
                for b in list(ks):
                    if a == b or a in removed or b in removed:
                        continue
                    ha, hb = self.hyps[a], self.hyps[b]
                    if together.get(tuple(sorted((ha.id, hb.id))), 0.0) >= limit:
                        young = a if (ha.age, -ha.id) < (hb.age, -hb.id) else b
                        if self.hyps[young].solo_s < solo_min:
                            removed.add(young)
            ks[:] = [k for k in ks if k not in removed]
        return removed

    def supported(self) -> list[Hypothesis]:
        """Hypotheses that got pixels this frame."""
        return [h for h in self.hyps if h.missed == 0]
