"""The head tracker of the body tracker ([FHD09] Sec. III): skin colour in both rectified
views and stereo depth, the only stereo part of the method.

- **Skin** (:class:`SkinChroma`): a Gaussian in normalised (r, g) chromaticity. Before a head
  is found it is a generic prior covering the skin tones of the testbed's persons and the
  literature's skin locus (mean (0.415, 0.318), standard deviations 0.035 and 0.016; our
  choice, stated here); once the head is found it is refitted to the head's own pixels and
  then follows them with a forgetting factor (:data:`SKIN_FORGETTING`), its deviations kept
  at least :data:`SKIN_MIN_SIGMA` so that it cannot collapse.
- **Detection** (:func:`detect_head`): skin pixels that the background frame does not explain,
  in connected components (half resolution); the topmost component of a head's size is the
  head; its depth from a correlation search along the rectified rows in the right view.
- **Tracking** (:class:`HeadTracker`): a particle filter of :data:`HEAD_PARTICLES` particles
  over the head centre (world), a random walk with the last frame's velocity; each particle
  is scored by the mean skin probability on a disc of the head's projected radius in both
  views less half that on a ring around it (so that a disc inside a larger skin region does
  not win). The paper found the filter's depth too imprecise ("not precise enough for a robust
  3D localization of the head"), and so do we at a 90 mm baseline: the filter's mean is
  re-placed at the depth of the face patch's stereo correspondence (normalised
  cross-correlation, sub-pixel parabola) plus one head radius (the correlation finds the
  face's front surface, the head point is the head's centre), which moves the particles
  with it.
"""

from __future__ import annotations

import cv2
import numpy as np

from trackers.filters.particle import normalise_log_weights, resample_systematic

HEAD_PARTICLES = 100
SKIN_PRIOR_MEAN = np.array([0.415, 0.318])
SKIN_PRIOR_SIGMA = np.array([0.035, 0.016])
SKIN_MIN_SIGMA = np.array([0.010, 0.006])
SKIN_FORGETTING = 0.9
FOREGROUND_THRESHOLD = 25  # grey levels (any channel) against the background frame
HEAD_WALK_M = 0.02  # per frame, per axis
HEAD_KAPPA = 25.0
LOST_SCORE = 0.12  # the filter's best disc score under this for LOST_FRAMES frames: head lost
LOST_FRAMES = 10


class SkinChroma:
    """Skin probability from normalised rg chromaticity (module docstring)."""

    def __init__(self):
        self.mean = SKIN_PRIOR_MEAN.copy()
        self.sigma = SKIN_PRIOR_SIGMA.copy()

    def prob(self, rgb) -> np.ndarray:
        f = rgb.astype(np.float32)
        r, g = f[..., 0], f[..., 1]
        s = r + g + f[..., 2] + 1.0  # (exact in float32, and 3.5x faster than ``f.sum(-1)``)
        dr = (r / s - self.mean[0]) / self.sigma[0]
        dg = (g / s - self.mean[1]) / self.sigma[1]
        p = np.exp(-0.5 * (dr * dr + dg * dg))
        p[s < 60] = 0.0  # too dark to have a chromaticity
        return p.astype(np.float32)

    def fit(self, pixels, forgetting: float | None = None):
        """Refit to skin ``pixels`` (M, 3) RGB: replace (``forgetting`` None) or blend."""
        if len(pixels) < 20:
            return
        f = pixels.astype(np.float64)
        s = f.sum(-1) + 1.0
        rg = np.column_stack([f[:, 0] / s, f[:, 1] / s])
        m, sd = rg.mean(0), np.maximum(rg.std(0), SKIN_MIN_SIGMA)
        if forgetting is None:
            self.mean, self.sigma = m, sd
        else:
            self.mean = forgetting * self.mean + (1 - forgetting) * m
            self.sigma = np.maximum(forgetting * self.sigma + (1 - forgetting) * sd, SKIN_MIN_SIGMA)


def foreground(rgb, background) -> np.ndarray:
    return (cv2.absdiff(rgb, background).max(-1) > FOREGROUND_THRESHOLD)


def stereo_depth(pair, left, right, uv, radius_px, d_guess=None, search_px: int = 8):
    """Depth (m) of the patch around rectified-left pixel ``uv`` from its correspondence along the
    same row of the rectified right image (NCC, sub-pixel), or None. ``d_guess``: expected
    disparity (searched +-``search_px``), else the range for 1-8 m."""
    h, w = left.shape[:2]
    half = int(max(4, min(40, radius_px * 0.8)))
    u, v = int(round(uv[0])), int(round(uv[1]))
    if u - half < 0 or v - half < 0 or u + half >= w or v + half >= h:
        return None
    gl = cv2.cvtColor(left[v - half:v + half + 1, u - half:u + half + 1], cv2.COLOR_RGB2GRAY)
    if d_guess is None:
        d0, d1 = int(pair.baseline_px / 8.0), int(pair.baseline_px / 1.0) + 1
    else:
        d0, d1 = int(max(1, d_guess - search_px)), int(d_guess + search_px) + 1
    x0, x1 = u - half - d1, u + half - d0 + 1
    if x0 < 0:
        x0 = 0
    if x1 - x0 < 2 * half + 3:
        return None
    strip = cv2.cvtColor(right[v - half:v + half + 1, x0:x1], cv2.COLOR_RGB2GRAY)
    if gl.std() < 2.0:
        return None
    r = cv2.matchTemplate(strip, gl, cv2.TM_CCOEFF_NORMED)[0]
    k = int(np.argmax(r))
    if r[k] < 0.5:
        return None
    off = 0.0
    if 0 < k < len(r) - 1:
        den = r[k - 1] - 2 * r[k] + r[k + 1]
        off = 0.5 * (r[k - 1] - r[k + 1]) / den if den < 0 else 0.0
    d = u - half - (x0 + k + off)
    if d <= 0.5:
        return None
    return pair.baseline_px / d


#: Hand depth by stereo (``hand_stereo``, our addition): the skin pixels within
#: HAND_WINDOW hand radii of the predicted hand must cover HAND_MIN_SKIN of a hand's disc; the
#: disparity's error is taken as HAND_DISPARITY_SIGMA_PX (the correlation's sub-pixel peak on a
#: small, weakly textured patch), the depth's standard deviation then z^2 sigma_d / (f B), at
#: least HAND_MIN_SIGMA_M; the hand's centre lies HAND_HALF_THICKNESS_M behind the surface
#: that the correlation finds.
HAND_WINDOW = 2.0
HAND_MIN_SKIN = 0.3
HAND_DISPARITY_SIGMA_PX = 0.5
HAND_MIN_SIGMA_M = 0.10
HAND_HALF_THICKNESS_M = 0.015
HEAD_MARGIN = 1.3


def hand_depth(pair, rect_from_world, left, right, skin: SkinChroma, hand_m, hand_radius_m: float,
               head=None):
    """Depth (m, rectified left camera) of the hand predicted at ``hand_m`` (world) and its
    standard deviation, from the stereo correspondence of the skin pixels around its
    projection (constants above); None where there is not enough skin or no correspondence.
    ``head``: (world centre, radius m) of the head, whose skin (within HEAD_MARGIN of its
    radius) is left out, so that a hand raised beside the face does not take the face's depth."""
    uv, z_pred = pair.project(rect_from_world, np.asarray(hand_m, float))
    if not (np.all(np.isfinite(uv)) and z_pred > 0.3):
        return None
    r_px = pair.fx * hand_radius_m / z_pred
    half = int(np.ceil(HAND_WINDOW * r_px))
    h, w = left.shape[:2]
    u0, v0 = int(uv[0]) - half, int(uv[1]) - half
    if u0 < 0 or v0 < 0 or u0 + 2 * half >= w or v0 + 2 * half >= h:
        return None
    win = left[v0:v0 + 2 * half + 1, u0:u0 + 2 * half + 1]
    p = skin.prob(win)
    if head is not None:
        huv, hz = pair.project(rect_from_world, np.asarray(head[0], float))
        if np.all(np.isfinite(huv)) and hz > 0.3:
            yy, xx = np.mgrid[v0:v0 + 2 * half + 1, u0:u0 + 2 * half + 1]
            p[(xx - huv[0]) ** 2 + (yy - huv[1]) ** 2 < (HEAD_MARGIN * pair.fx * head[1] / hz) ** 2] = 0
    ys, xs = np.nonzero(p > 0.3)
    if len(xs) < HAND_MIN_SKIN * np.pi * r_px ** 2:
        return None
    z = stereo_depth(pair, left, right, (u0 + xs.mean(), v0 + ys.mean()), r_px)
    if z is None:
        return None
    z += HAND_HALF_THICKNESS_M
    return z, max(HAND_MIN_SIGMA_M, z * z * HAND_DISPARITY_SIGMA_PX / pair.baseline_px)


def detect_head(pair, rect_from_world, left, right, fg, skin: SkinChroma, head_radius_m: float):
    """The head as the topmost head-sized skin component of the foreground (module docstring):
    (world position, its skin pixels) or None."""
    small = cv2.resize(left, (left.shape[1] // 2, left.shape[0] // 2), interpolation=cv2.INTER_AREA)
    fgs = cv2.resize(fg.astype(np.uint8), (small.shape[1], small.shape[0]), interpolation=cv2.INTER_NEAREST) > 0
    mask = ((skin.prob(small) > 0.1) & fgs).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
    n, lab, stats, cent = cv2.connectedComponentsWithStats(mask, connectivity=8)
    order = sorted(range(1, n), key=lambda i: cent[i][1])
    for i in order:
        area = stats[i, cv2.CC_STAT_AREA]
        if area < 15:
            continue
        uv = 2 * cent[i] + 0.5
        rad = np.sqrt(area / np.pi) * 2
        z = stereo_depth(pair, left, right, uv, rad)
        if z is None:
            continue
        expect = pair.fx * head_radius_m / z
        if not 0.35 * expect < rad < 2.0 * expect:  # not the size of a head at that depth
            continue
        X = pair.ray(rect_from_world, uv, z + head_radius_m)  # the face's front -> the head's centre
        ys, xs = np.nonzero(lab == i)
        pix = small[ys, xs]
        return X, pix
    return None


def _disc_pattern(n_rings: int = 3):
    pts = [(0.0, 0.0)]
    for k in range(1, n_rings + 1):
        r = k / (n_rings + 0.5)
        m = 6 * k
        pts += [(r * np.cos(2 * np.pi * j / m), r * np.sin(2 * np.pi * j / m)) for j in range(m)]
    return np.array(pts)


_DISC = _disc_pattern()
_RING = np.array([(1.7 * np.cos(a), 1.7 * np.sin(a)) for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)])


class HeadTracker:
    """Particle filter over the head centre with stereo depth (module docstring)."""

    def __init__(self, pair, head_radius_m: float, skin: SkinChroma, rng, particles: int = HEAD_PARTICLES):
        self.pair, self.radius, self.skin, self.rng, self.n = pair, head_radius_m, skin, rng, particles
        self.particles = None
        self.velocity = np.zeros(3)
        self.position = None
        self.weak = 0

    def start(self, position):
        self.position = np.asarray(position, float)
        self.particles = self.position + self.rng.normal(0, HEAD_WALK_M, (self.n, 3))
        self.velocity = np.zeros(3)
        self.weak = 0

    def _scores(self, rect_from_world, views, X):
        """(N,) disc-minus-ring skin score of head centres X (N, 3) in both views, and the mean
        disc score; ``views`` the two rectified images."""
        total = np.zeros(len(X))
        best_disc = np.zeros(len(X))
        for view, img in enumerate(views):
            T = rect_from_world if view == 0 else self._right_from_world(rect_from_world)
            uv, z = self.pair.project(T, X)
            rad = self.pair.fx * self.radius / np.maximum(z, 0.1)
            h, w = img.shape[:2]
            # the skin probability on the box that the particles' discs and rings can reach
            reach = 1.8 * rad.max() + 2
            x0 = int(max(0, np.floor(np.nanmin(uv[:, 0]) - reach)))
            x1 = int(min(w, np.ceil(np.nanmax(uv[:, 0]) + reach) + 1))
            y0 = int(max(0, np.floor(np.nanmin(uv[:, 1]) - reach)))
            y1 = int(min(h, np.ceil(np.nanmax(uv[:, 1]) + reach) + 1))
            if x1 <= x0 or y1 <= y0:
                continue
            prob = self.skin.prob(img[y0:y1, x0:x1])
            ph, pw = prob.shape

            def look(pattern):
                p = uv[:, None, :] + rad[:, None, None] * pattern[None] - (x0, y0)
                iu = np.clip(np.round(p[..., 0]).astype(int), 0, pw - 1)
                iv = np.clip(np.round(p[..., 1]).astype(int), 0, ph - 1)
                inside = (p[..., 0] >= 0) & (p[..., 0] < pw) & (p[..., 1] >= 0) & (p[..., 1] < ph)
                return np.where(inside, prob[iv, iu], 0.0).mean(1)

            disc = look(_DISC)
            total += disc - 0.5 * look(_RING)
            best_disc += disc / 2
        return total, best_disc

    def _right_from_world(self, rect_from_world):
        """The rectified right camera: the left's rectified frame shifted by the baseline."""
        T = rect_from_world.copy()
        T[0, 3] -= self.pair.baseline_px / self.pair.fx
        return T

    def step(self, rect_from_world, left, right):
        """Track one frame; returns the head position (world) or None when the head is lost."""
        x = self.particles + self.velocity + self.rng.normal(0, HEAD_WALK_M, self.particles.shape)
        s, disc = self._scores(rect_from_world, (left, right), x)
        logw = normalise_log_weights(HEAD_KAPPA * s)
        w = np.exp(logw)
        mean = w @ x
        best = float(disc.max())
        uv, z = self.pair.project(rect_from_world, mean[None])
        rad = self.pair.fx * self.radius / max(float(z[0]), 0.1)
        zs = stereo_depth(self.pair, left, right, uv[0], rad, d_guess=self.pair.baseline_px / max(float(z[0]), 0.1))
        if zs is not None:
            zs += self.radius  # the correlation finds the face's front; the centre is a radius behind it
        if zs is not None and abs(zs - z[0]) < 0.5:
            refined = self.pair.ray(rect_from_world, uv[0], zs)
            x = x + (refined - mean)
            mean = refined
        self.particles = x[resample_systematic(w, self.rng)]
        self.velocity = 0.5 * self.velocity + 0.5 * (mean - self.position)
        self.position = mean
        self.weak = self.weak + 1 if best < LOST_SCORE else 0
        # adapt the skin model to the face's pixels (the central disc in the left view)
        pts = (uv[0] + 0.6 * rad * _DISC).round().astype(int)
        h, w_ = left.shape[:2]
        ok = (pts[:, 0] >= 0) & (pts[:, 0] < w_) & (pts[:, 1] >= 0) & (pts[:, 1] < h)
        pix = left[pts[ok, 1], pts[ok, 0]]
        p = self.skin.prob(pix[None])[0]
        self.skin.fit(pix[p > 0.3], SKIN_FORGETTING) if (p > 0.3).sum() >= 20 else None
        return None if self.weak >= LOST_FRAMES else mean
