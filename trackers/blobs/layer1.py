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


class BackgroundModel:
    """Per-pixel running Gaussian of the grey level (module docstring)."""

    def __init__(self, alpha: float = 0.02, k: float = 3.0, min_sigma: float = 6.0, *, learn_frames: int = 5):
        self.alpha, self.k, self.min_sigma, self.learn_frames = alpha, k, min_sigma, learn_frames
        self.mean = self.var = None
        self.seen = 0

    def apply(self, rgb) -> np.ndarray:
        """Foreground mask (H, W) bool of this frame, then adapt the model."""
        g = cv2.cvtColor(np.ascontiguousarray(rgb, np.uint8), cv2.COLOR_RGB2GRAY).astype(np.float32)
        if self.mean is None:
            self.mean, self.var = g.copy(), np.full(g.shape, self.min_sigma ** 2, np.float32)
        sigma = np.maximum(np.sqrt(self.var), self.min_sigma)
        fg = np.abs(g - self.mean) > self.k * sigma
        if self.seen < self.learn_frames:  # learning: every pixel updates, at a rate that averages the frames
            a = 1.0 / (self.seen + 1)
            upd = np.ones_like(fg)
            fg[:] = False
        else:
            a = self.alpha
            upd = ~fg
        d = g - self.mean
        w = a * upd.astype(np.float32)  # the adaptation rate where the model learns, 0 elsewhere
        self.mean += w * d
        self.var += w * (d * d - self.var)
        self.seen += 1
        return fg


@dataclass
class SkinModel:
    """``P(H | c, f)`` table (2, bins * bins): row 0 background, row 1 foreground."""

    table: np.ndarray
    bins: int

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
        return cls((s + a) / (n + 2 * a), bins)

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
        return cls(np.stack([table, table]), bins)

    def probability(self, rgb, foreground) -> np.ndarray:
        """``P(H | C, F)`` (H, W) float32 of a frame."""
        idx = chroma_bins(rgb, self.bins)
        idx[np.asarray(foreground, bool)] += self.bins * self.bins  # row 1 of the table: foreground
        return self._flat32()[idx]

    def _flat32(self) -> np.ndarray:
        cached = getattr(self, "_flat", None)
        if cached is None:
            cached = self._flat = self.table.astype(np.float32).ravel()
        return cached

    def save(self, path):
        np.savez(path, table=self.table, bins=self.bins)

    @classmethod
    def load(cls, path) -> SkinModel:
        with np.load(path) as z:
            return cls(z["table"].copy(), int(z["bins"]))
