"""Layer 1 (report section 2.3.1): the probability ``P(H | C = c, F = f)`` that a pixel shows
a hand or a face, given its colour ``c`` and whether it is foreground (``f``).

Colour: the chroma of YCrCb (``Cr``, ``Cb``; brightness left out) quantised into
``bins x bins`` cells. Foreground: :class:`BackgroundModel`, a per-pixel Gaussian of the
grey level learned from the first frames and adapted with rate ``alpha`` where the pixel
is background; a pixel is foreground when it differs from the mean by more than ``k``
standard deviations (and ``min_sigma`` grey levels).

Combination rule (the report leaves it open). :class:`SkinModel` learns the probability
directly, as the share of skin pixels in each (colour cell, foreground flag) bin of
training frames with their skin masks, with Laplace smoothing ``(n_skin + a) / (n + 2a)``:
``P(H | c, f) = N(H, c, f) / N(c, f)``. No independence between colour and motion is
assumed; a colour seen on background pixels counts only as much as the training frames
say it should.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


def chroma_bins(rgb, bins: int) -> np.ndarray:
    """(H, W) int: the (Cr, Cb) cell of every pixel, ``cr * bins + cb``."""
    ycc = cv2.cvtColor(np.ascontiguousarray(rgb, np.uint8), cv2.COLOR_RGB2YCrCb)
    q = (ycc[..., 1:].astype(np.int32) * bins) >> 8
    return q[..., 0] * bins + q[..., 1]


def _crcb_key(rgb) -> np.ndarray:
    """(H, W) int32: ``cr << 8 | cb`` of every pixel (the unquantised chroma, a table index)."""
    ycc = cv2.cvtColor(np.ascontiguousarray(rgb, np.uint8), cv2.COLOR_RGB2YCrCb)
    key = ycc[..., 1].astype(np.int32) << 8
    key |= ycc[..., 2]
    return key


class BackgroundModel:
    """Per-pixel running Gaussian of the grey level (module docstring).

    Each pixel counts the frames it has been learned over (``age``): a pixel is *settled*
    once it has ``learn_frames`` of them; until then it learns at the averaging rate
    ``1 / (age + 1)`` and is never foreground. A still camera starts every pixel at 0 on the
    first frame, which is the report's learning phase. A moving camera (:mod:`.motion`) moves
    the model with the image (:meth:`warp`: pixels that come into view start at 0) or, where
    the motion is only detected, forgets it (:meth:`forget`)."""

    def __init__(self, alpha: float = 0.02, k: float = 3.0, min_sigma: float = 6.0, *, learn_frames: int = 5):
        self.alpha, self.k, self.min_sigma, self.learn_frames = alpha, k, min_sigma, learn_frames
        self.mean = self.var = None
        self.age = None
        self._settled_all = False
        self._relearning = False
        self.seen = 0

    def settled(self) -> np.ndarray:
        """(H, W) bool: pixels learned over ``learn_frames`` frames."""
        return self.age >= self.learn_frames

    def known(self):
        """Where the model knows the background after a camera motion: None while no pixel is
        relearning after :meth:`warp` or :meth:`forget` (the first frames' learning phase is the
        report's: the model is taken as known there), else :meth:`settled`."""
        if not self._relearning or self._settled_all:
            self._relearning = False
            return None
        return self.settled()

    #: how far (pixels) a warped model may sit from the image: the rotation-only mapping, the
    #: interpolation, and the blur that repeated bilinear resampling adds to the mean
    MISREGISTRATION_PX = 0.5

    def warp(self, map_x, map_y):
        """Resample the model into the current view: pixel (u, v) takes the model at
        (``map_x``, ``map_y``) of the previous view (bilinear); pixels mapped from outside it
        start learning again. A misplacement of :data:`MISREGISTRATION_PX` changes the grey
        level by about that times the gradient, so the variance grows by its square: edges of
        the background do not turn into foreground while the camera turns (the added variance
        decays again at the adaptation rate once it stops)."""
        if self.mean is None:
            return
        h, w = self.mean.shape
        inside = (map_x >= 0) & (map_x <= w - 1) & (map_y >= 0) & (map_y <= h - 1)
        self.mean = cv2.remap(self.mean, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        self.var = cv2.remap(self.var, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        age = cv2.remap(self.age, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        self.age = np.where(inside, age, 0).astype(np.float32)
        gx = cv2.Sobel(self.mean, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
        gy = cv2.Sobel(self.mean, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
        self.var += np.float32(self.MISREGISTRATION_PX ** 2) * (gx * gx + gy * gy)
        self.var[~inside] = self.min_sigma ** 2
        self._settled_all = bool(self.age.min() >= self.learn_frames)
        self._relearning = self._relearning or not self._settled_all

    def forget(self):
        """Every pixel starts learning again (the view changed in an unknown way)."""
        if self.age is not None:
            self.age[:] = 0
            self.var[:] = self.min_sigma ** 2
            self._settled_all = False
            self._relearning = True

    def apply(self, rgb) -> np.ndarray:
        """Foreground mask (H, W) bool of this frame, then adapt the model."""
        g = cv2.cvtColor(np.ascontiguousarray(rgb, np.uint8), cv2.COLOR_RGB2GRAY).astype(np.float32)
        if self.mean is None:
            self.mean, self.var = g.copy(), np.full(g.shape, self.min_sigma ** 2, np.float32)
            self.age = np.zeros(g.shape, np.float32)
        sigma = np.maximum(np.sqrt(self.var), self.min_sigma)
        fg = np.abs(g - self.mean) > self.k * sigma
        d = g - self.mean
        if self._settled_all:
            w = self.alpha * (~fg).astype(np.float32)  # the adaptation rate where the model learns, 0 elsewhere
        else:
            learning = self.age < self.learn_frames  # these average the frames they have seen and are never foreground
            fg &= ~learning
            w = np.where(learning, 1.0 / (self.age + 1), self.alpha * (~fg)).astype(np.float32)
        self.mean += w * d
        self.var += w * (d * d - self.var)
        if not self._settled_all:
            self.age = np.minimum(self.age + 1, self.learn_frames)
            self._settled_all = bool(self.age.min() >= self.learn_frames)
        self.seen += 1
        return fg


@dataclass
class SkinModel:
    """``P(H | c, f)`` table (2, bins * bins): row 0 background, row 1 foreground; and
    ``colour`` (bins * bins,), ``P(H | c)`` with the foreground unknown (where the background
    model is still learning after the camera moved: the tracker falls back to colour alone).
    :meth:`fit` learns it from the same counts with the foreground flag left out; a model
    saved without it takes the mean of the two rows."""

    table: np.ndarray
    bins: int
    colour: np.ndarray | None = None

    def __post_init__(self):
        if self.colour is None:
            self.colour = np.asarray(self.table, float).mean(0)

    @classmethod
    def fit(cls, frames, skin_masks, foreground_masks, *, bins: int = 32, a: float = 1.0) -> SkinModel:
        """Learn from training frames (RGB), their skin masks and foreground masks."""
        n = np.zeros((2, bins * bins))
        s = np.zeros((2, bins * bins))
        for rgb, skin, fg in zip(frames, skin_masks, foreground_masks):
            c = chroma_bins(rgb, bins)
            f = np.asarray(fg, bool).astype(int)
            idx = f * bins * bins + c
            n += np.bincount(idx.ravel(), minlength=2 * bins * bins).reshape(2, -1)
            s += np.bincount(idx.ravel(), weights=np.asarray(skin, bool).ravel().astype(float),
                             minlength=2 * bins * bins).reshape(2, -1)
        if n.sum() == 0:
            raise ValueError("a skin model needs at least one training frame")
        return cls((s + a) / (n + 2 * a), bins, (s.sum(0) + a) / (n.sum(0) + 2 * a))

    @classmethod
    def fit_locus(cls, frames, skin_masks, *, bins: int = 64, a: float = 1.0, inflate: float = 1.5) -> SkinModel:
        """A colour-only model (no foreground: both rows alike) that generalises across skin
        tones: ``p(c | skin)`` a Gaussian over the chroma of the training frames' skin pixels
        (the skin locus; its covariance times ``inflate ** 2``, so that a tone between or just
        beyond the training ones is still skin), ``p(c | not skin)`` the histogram of the other
        pixels with ``a`` added to every cell (a colour never seen is unlikely, not
        impossible), and ``P(H)`` the skin pixels' share; the table is Bayes' rule per cell.
        Against :meth:`fit`'s ratio of counts, an unseen colour (a red cup) is not skin, where
        the ratio gives it 1/2, and a participant whose tone lies between the training
        participants' cells is skin, where the ratio gives 1/2 too."""
        skin_c, bg = [], np.zeros(bins * bins)
        for rgb, skin in zip(frames, skin_masks):
            ycc = cv2.cvtColor(np.ascontiguousarray(rgb, np.uint8), cv2.COLOR_RGB2YCrCb)[..., 1:].astype(float)
            m = np.asarray(skin, bool)
            skin_c.append(ycc[m])
            bg += np.bincount(chroma_bins(rgb, bins)[~m].ravel(), minlength=bins * bins)
        x = np.concatenate(skin_c) if skin_c else np.zeros((0, 2))
        if len(x) < 3:
            raise ValueError(f"a skin locus needs at least 3 skin pixels, got {len(x)}")
        mean, cov = x.mean(0), np.cov(x.T) * inflate ** 2 + np.eye(2)
        step = 256 / bins
        centre = (np.arange(bins) + 0.5) * step
        cr, cb = np.meshgrid(centre, centre, indexing="ij")  # cell cr * bins + cb, as chroma_bins
        d = np.stack([cr.ravel(), cb.ravel()], -1) - mean
        p_skin = np.exp(-0.5 * np.einsum("ni,ij,nj->n", d, np.linalg.inv(cov), d)) * step ** 2 \
            / (2 * np.pi * np.sqrt(np.linalg.det(cov)))
        p_bg = (bg + a) / (bg.sum() + a * bins * bins)
        prior = len(x) / (len(x) + bg.sum())
        table = p_skin * prior / (p_skin * prior + p_bg * (1 - prior))
        return cls(np.stack([table, table]), bins, table.copy())

    def probability(self, rgb, foreground, known=None) -> np.ndarray:
        """``P(H | C, F)`` (H, W) float32 of a frame; where ``known`` (H, W bool) is False,
        ``P(H | C)`` (the background model does not know the pixel yet)."""
        key = _crcb_key(rgb)
        if known is not None:
            row = np.where(np.asarray(known, bool), np.asarray(foreground, bool), 2)  # 2: the colour-alone row
            key += row.astype(np.int32) << 16
        else:
            key += np.asarray(foreground, bool) * np.int32(1 << 16)  # row 1 of the table: foreground
        return self._lut()[key]

    def colour_probability(self, rgb) -> np.ndarray:
        """``P(H | C)`` (H, W) float32 of a frame (colour alone)."""
        key = _crcb_key(rgb)
        key += np.int32(2 << 16)
        return self._lut()[key]

    def _flat32(self) -> np.ndarray:
        cached = getattr(self, "_flat", None)
        if cached is None:  # rows: background, foreground, colour alone
            cached = self._flat = np.concatenate([self.table.astype(np.float32).ravel(),
                                                  np.asarray(self.colour, np.float32).ravel()])
        return cached

    def _lut(self) -> np.ndarray:
        """The three rows of :meth:`_flat32` indexed by the full 16-bit (Cr, Cb) pair of a pixel
        (``row << 16 | cr << 8 | cb``): one gather per pixel instead of quantising each frame
        (4x faster at 640x480; the same values, as the table is learned once)."""
        cached = getattr(self, "_lut16", None)
        if cached is None:
            q = (np.arange(256) * self.bins) >> 8
            cell = (q[:, None] * self.bins + q[None, :]).ravel()  # (cr << 8 | cb) -> its cell
            cached = self._lut16 = np.ascontiguousarray(self._flat32().reshape(3, -1)[:, cell]).ravel()
        return cached

    def save(self, path):
        np.savez(path, table=self.table, bins=self.bins, colour=self.colour)

    @classmethod
    def load(cls, path) -> SkinModel:
        with np.load(path) as z:
            return cls(z["table"].copy(), int(z["bins"]), z["colour"].copy() if "colour" in z else None)
