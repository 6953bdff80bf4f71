"""The local contour descriptor and the non-uniform sampling of the report's shape matcher
(GRASP D3 report section 2.2). The report states the properties (totally scale and rotation
invariant, tolerant of articulation; sparser samples where the shape is less discriminative,
about the same number of samples under scale and rotation) and defers the details to a
publication; these are the choices made here.

**Descriptor.** At a contour point p(s) (arc length s) and for K = 8 support lengths
``sigma_k = f_k L`` (``f_k`` geometric from 1/128 to 1/6 of the reference length L, by default
the closed contour's perimeter), the signed turning angle between the chords p(s) - p(s -
sigma_k) and p(s + sigma_k) - p(s), in (-pi, pi]: positive where the contour turns towards its
inside (a convex bump), negative in a concavity. Angles between chords do not change under
rotation and translation, and supports proportional to L do not change under scaling, so the
descriptor is invariant by construction. Small supports see the local bend (a fingertip),
large ones the part's shape (a whole finger, an arm). Two descriptors differ by the mean over
the K supports of the wrapped angle difference, divided by pi (0 to 1).

**Open contours** (a part of a silhouette, e.g. an arm) take the descriptors computed on their
parent closed contour: the supports need the parent's length, so that an open prototype and
the closed contour it is matched against describe the same scale.

**Non-uniform sampling.** On a dense, even resampling (256 points), the saliency of a point
is its mean absolute turning over the K supports; the sample density is half uniform and half
proportional to the saliency, and the samples sit at equal steps of its cumulative sum (so
bends get more samples than straight runs). The number of samples follows the shape's
complexity, not its size: 16 per full turn of total absolute turning (a circle turns once: 32
samples at the minimum; an open hand about 5 times: ~90), clipped to 32..160. Both the
saliency and the turning are invariant, so scaled and rotated copies get about the same count
(tested: within 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contour import arc_length, at_arc, resample

SUPPORTS = tuple(float(f) for f in np.geomspace(1 / 128, 1 / 6, 8))
DENSE = 256
PER_TURN, MIN_SAMPLES, MAX_SAMPLES = 16, 32, 160


def turning_angles(points, positions, reference: float | None = None, supports=SUPPORTS) -> np.ndarray:
    """(len(positions), K) signed turning angles (module docstring) at arc ``positions`` of the
    closed contour ``points``; ``reference`` length L (default: its perimeter)."""
    p = np.asarray(points, float)
    s = np.asarray(positions, float)
    L = arc_length(p)[-1] if reference is None else float(reference)
    out = np.empty((len(s), len(supports)))
    here = at_arc(p, s)
    for k, f in enumerate(supports):
        back = here - at_arc(p, s - f * L)
        ahead = at_arc(p, s + f * L) - here
        cross = back[:, 0] * ahead[:, 1] - back[:, 1] * ahead[:, 0]
        dot = (back * ahead).sum(1)
        # counter-clockwise on the screen with y down: a turn towards the inside has cross < 0
        out[:, k] = np.arctan2(-cross, dot)
    return out


def descriptor_distance(a, b) -> np.ndarray:
    """Pairwise distances (len(a), len(b)) between descriptor rows, 0..1 (module docstring)."""
    d = np.abs(np.asarray(a, float)[:, None, :] - np.asarray(b, float)[None, :, :])
    d = np.minimum(d, 2 * np.pi - d)
    return d.mean(-1) / np.pi


@dataclass
class SampledContour:
    """A contour's samples: ``points`` (M, 2), their arc ``positions`` on the source contour,
    ``descriptors`` (M, K), the source's ``perimeter``, and ``closed``."""

    points: np.ndarray
    positions: np.ndarray
    descriptors: np.ndarray
    perimeter: float
    closed: bool = True

    def __len__(self) -> int:
        return len(self.points)


def sample(points, *, count: int | None = None, uniform: bool = False) -> SampledContour:
    """The non-uniform samples of a closed contour and their descriptors (module docstring);
    ``count`` fixes the number, ``uniform`` spaces them evenly instead (for the ablation)."""
    p = np.asarray(points, float)
    L = arc_length(p)[-1]
    if not L > 0:
        raise ValueError("sample: the contour has zero length")
    dense = np.linspace(0, L, DENSE, endpoint=False)
    theta = turning_angles(p, dense)
    sal = np.abs(theta).mean(1)
    # total absolute turning per support: sum |theta_k| ds / sigma_k, averaged over the supports
    turns = float(np.mean([np.abs(theta[:, k]).sum() * (L / DENSE) / (f * L) for k, f in enumerate(SUPPORTS)]) / (2 * np.pi))
    m = count if count is not None else int(np.clip(round(PER_TURN * turns), MIN_SAMPLES, MAX_SAMPLES))
    if uniform:
        pos = np.linspace(0, L, m, endpoint=False)
    else:
        rho = 0.5 * sal.mean() + 0.5 * sal
        cum = np.concatenate([[0.0], np.cumsum(rho)])
        levels = (np.arange(m) + 0.5) / m * cum[-1]
        pos = np.interp(levels, cum, np.concatenate([dense, [L]]))
    return SampledContour(at_arc(p, pos), pos, turning_angles(p, pos), float(L), True)


def cut(parent: SampledContour, start: float, end: float) -> SampledContour:
    """The open part of a sampled closed contour from arc position ``start`` to ``end`` (pixels,
    counter-clockwise, wrapping), keeping the parent's samples and descriptors."""
    L = parent.perimeter
    span = (end - start) % L
    off = (parent.positions - start) % L
    keep = np.nonzero(off <= span)[0]
    keep = keep[np.argsort(off[keep])]
    if len(keep) < 2:
        raise ValueError(f"cut: the part from {start:.1f} to {end:.1f} px holds fewer than 2 samples")
    return SampledContour(parent.points[keep], start + off[keep], parent.descriptors[keep], L, False)


def even(points, n: int = 100) -> np.ndarray:
    """``n`` evenly spaced points (the baselines' sampling)."""
    return resample(points, n)
