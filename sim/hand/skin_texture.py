"""The realistic hand's skin texture: the participant's tone with mottling, pores, knuckle
creases, the palm's flexion creases and a lighter palm.

Mapping: two planar projections of the template mesh (:class:`sim.hand.appearance.RealisticHand`,
hand frame at the meshing pose, x along the fingers, z out of the back of the hand) onto the
hand's x-y plane. The left half of the image is the back of the hand (faces whose normal has
z >= 0), the right half the palm; each triangle takes the half of its side, through per-face
texture coordinates, so the palm's creases do not show through on the back. Where the two
sides meet (the digits' and the palm's edges) the two halves have the same base colour, so no
seam shows; a crease stops there, as real ones fade at the sides of a finger.

Content, all from the participant's spec and a generator seeded by it (the same hand every
time, a different skin per participant):
- base: ``spec.skin_rgb``; the palm side :data:`PALM_LIGHTEN` of the way towards a light pink
  (palms are lighter than the back of the hand, more so in darker skin);
- mottling: smoothed noise at 2 and 6 mm, :data:`MOTTLE` relative amplitude, slightly redder
  where darker; pores: per-texel noise of :data:`PORE` relative amplitude;
- creases (dark lines with a Gaussian profile, :data:`CREASE_SIGMA_M` wide): on the palm side
  the flexion creases of each finger joint (two at the middle joint, one at the distal, the
  palmodigital crease a third of the way along the proximal segment), the thumb's, the
  distal and proximal transverse palmar creases, the thenar crease around the thumb's
  eminence and two wrist creases; on the back, two short wrinkles over each middle and
  distal joint and a slightly darker patch over every knuckle.

The depths and widths are chosen to read as creases at the cameras' scale (a 640x480 view of
the hand at 0.5 m puts about 1 px on 0.8 mm), not measured from skin; the layout follows the
palmar crease anatomy of the hand-surgery atlases (the creases lie over the joints they fold).
"""

from __future__ import annotations

import dataclasses
import hashlib

import cv2
import numpy as np

TEXELS_ALONG = 2048  # rows: the hand's x extent (forearm to fingertips)
TEXELS_ACROSS = 512  # columns per side: the hand's y extent
PALM_LIGHTEN = 0.22
MOTTLE = 0.028
PORE = 0.02
CREASE_SIGMA_M = 0.00035
CREASE_DEPTH = 0.32  # relative darkening at a crease's centre line (palm side)
WRINKLE_DEPTH = 0.12  # on the back


def face_sides(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) 0 for the back of the hand (normal z >= 0 at the meshing pose), 1 for the palm side."""
    n = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    return (n[:, 2] < 0).astype(np.int32)


class SkinTexture:
    """The texture image and its mapping for one realistic hand (module docstring)."""

    def __init__(self, hand, chains: list):
        """``hand``: a :class:`sim.hand.appearance.RealisticHand`; ``chains``: its digits at the
        meshing pose (:func:`sim.hand.appearance.digit_chains`), where the creases go."""
        v = hand.vertices
        self.lo = v[:, :2].min(0) - 0.002
        self.hi = v[:, :2].max(0) + 0.002
        self.image = _paint(hand.spec, chains, self)

    def texel(self, xy: np.ndarray, side: int) -> np.ndarray:
        """Texel coordinates (column, row), floats, of hand-frame points ``xy`` (N, 2) on a side."""
        f = (xy - self.lo) / (self.hi - self.lo)
        return np.column_stack([(side + f[:, 1]) * TEXELS_ACROSS, f[:, 0] * TEXELS_ALONG])

    def texcoords(self, vertices: np.ndarray) -> np.ndarray:
        """(2V, 2) texture coordinates in [0, 1]: the V vertices on the back, then on the palm.
        Row 0 of :attr:`image` is texture coordinate v = 0 (MuJoCo's convention for 2D
        textures given as data)."""
        out = []
        for side in (0, 1):
            t = self.texel(vertices[:, :2], side)
            out.append(t / [2 * TEXELS_ACROSS, TEXELS_ALONG])
        return np.concatenate(out)

    def face_texcoords(self, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
        """(F, 3) indices into :meth:`texcoords` for ``faces`` (indices into ``vertices``)."""
        return faces + len(vertices) * face_sides(vertices, faces)[:, None]


def _seed(spec) -> int:
    """The participant's texture seed: from the spec's numbers and names, not from where the spec
    file lies (the same skin in every checkout)."""
    spec = dataclasses.replace(spec, source="")
    return int.from_bytes(hashlib.sha256(repr(spec).encode()).digest()[:8], "little")


def _smooth_noise(rng, shape, sigma_px):
    """Unit-variance Gaussian noise smoothed at ``sigma_px``, drawn at a quarter of the
    resolution and interpolated up (the same field at a fraction of the blur's cost)."""
    small = (max(shape[0] // 4, 1), max(shape[1] // 4, 1))
    n = cv2.GaussianBlur(rng.standard_normal(small).astype(np.float32), (0, 0), sigma_px / 4)
    n = cv2.resize(n, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)
    return n / max(float(n.std()), 1e-9)


def _line_field(grid_xy, a, b):
    """Distance (m) of every texel centre to the segment a-b (hand-frame x-y)."""
    ab = b - a
    t = np.clip(((grid_xy - a) @ ab) / max(ab @ ab, 1e-12), 0, 1)
    return np.linalg.norm(grid_xy - (a + t[..., None] * ab), axis=-1), t


def _polyline_field(grid_xy, pts):
    """Distance to a polyline and the arc fraction of its nearest point (for tapering ends)."""
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    start = np.r_[0, np.cumsum(seg)] / seg.sum()
    best = np.full(grid_xy.shape[:-1], np.inf)
    frac = np.zeros(grid_xy.shape[:-1])
    for i in range(len(pts) - 1):
        d, t = _line_field(grid_xy, pts[i], pts[i + 1])
        m = d < best
        best = np.where(m, d, best)
        frac = np.where(m, start[i] + t * (start[i + 1] - start[i]), frac)
    return best, frac


def _window(grid_xy, pts, pad):
    """Index slices of the texels within ``pad`` (m) of the bounding box of ``pts``."""
    lo, hi = np.min(pts, 0) - pad, np.max(pts, 0) + pad
    xs, ys = grid_xy[:, 0, 0], grid_xy[0, :, 1]
    r0, r1 = np.searchsorted(xs, lo[0]), np.searchsorted(xs, hi[0], side="right")
    c0, c1 = np.searchsorted(ys, lo[1]), np.searchsorted(ys, hi[1], side="right")
    return slice(r0, r1), slice(c0, c1)


def _crease(dark, grid_xy, pts, depth, sigma=CREASE_SIGMA_M):
    """Darken ``dark`` (multiplicatively, in place) along the crease ``pts``, fading out at both
    ends; only texels within 5 sigma of it are touched."""
    pts = np.asarray(pts, float)
    w = _window(grid_xy, pts, 5 * sigma)
    d, frac = _polyline_field(grid_xy[w], pts)
    taper = np.clip(np.minimum(frac, 1 - frac) / 0.15, 0, 1)
    dark[w] *= (1.0 - depth * taper * np.exp(-0.5 * (d / sigma) ** 2)).astype(np.float32)


def _patch(dark, grid_xy, c, radius, depth):
    """A round darker patch (a Gaussian of ``radius``) at ``c``."""
    w = _window(grid_xy, np.asarray(c)[None], 3 * radius)
    blob = np.exp(-0.5 * (np.linalg.norm(grid_xy[w] - c, axis=-1) / radius) ** 2)
    dark[w] *= (1.0 - depth * blob).astype(np.float32)


def _paint(spec, chains, tex: SkinTexture) -> np.ndarray:
    rng = np.random.default_rng(_seed(spec))
    H, W = TEXELS_ALONG, TEXELS_ACROSS
    rows = tex.lo[0] + (np.arange(H) + 0.5) / H * (tex.hi[0] - tex.lo[0])
    cols = tex.lo[1] + (np.arange(W) + 0.5) / W * (tex.hi[1] - tex.lo[1])
    grid = np.stack(np.meshgrid(rows, cols, indexing="ij"), -1)  # (H, W, 2): hand-frame x, y per texel
    m_per_px = (tex.hi[0] - tex.lo[0]) / H
    base = np.asarray(spec.skin_rgb, np.float32)
    palm_base = (1 - PALM_LIGHTEN) * base + PALM_LIGHTEN * np.array([0.93, 0.74, 0.68], np.float32)
    L, a = spec.palm.length_m, spec.palm.half_width_m
    sides = []
    for side, colour in ((0, base), (1, palm_base)):
        mottle = 0.6 * _smooth_noise(rng, (H, W), 0.002 / m_per_px) + 0.4 * _smooth_noise(rng, (H, W), 0.006 / m_per_px)
        shade = 1.0 + MOTTLE * mottle + PORE * rng.standard_normal((H, W)).astype(np.float32)
        dark = np.ones((H, W), np.float32)
        for ch in chains:
            P, R = ch["points"][:, :2], ch["radii"]
            for j in range(3):
                axis = P[j + 1] - P[j]
                axis = axis / max(np.linalg.norm(axis), 1e-9)
                across = np.array([-axis[1], axis[0]])
                if side == 1:  # palm side: flexion creases
                    if j == 0:
                        if ch["name"] == "thumb":
                            continue  # the thumb's base lies in the thenar; its crease is the thenar crease
                        at = [P[0] + 0.33 * (P[1] - P[0])]
                    else:
                        at = [P[j]] if j == 2 else [P[j] - 0.0009 * axis, P[j] + 0.0009 * axis]
                    for c in at:
                        half = 1.15 * R[j]
                        _crease(dark, grid, [c - half * across, c + half * across], CREASE_DEPTH)
                else:  # back: knuckle patch, wrinkles over the middle and distal joints
                    c, r = P[j], R[j]
                    _patch(dark, grid, c, 0.8 * r, 0.07)
                    if j > 0:
                        for off in (-0.0011, 0.0011):
                            cc = c + (off + 0.0004 * rng.standard_normal()) * axis
                            half = (0.45 + 0.1 * rng.random()) * r
                            _crease(dark, grid, [cc - half * across, cc + half * across], WRINKLE_DEPTH,
                                    sigma=0.8 * CREASE_SIGMA_M)
        if side == 1:
            # the palm's creases, in palm-relative coordinates (x from wrist 0 to knuckles L,
            # y from the ulnar edge -a to the radial edge +a; the thumb is on +y)
            pc = lambda pts: [np.array([x * L, y * a]) for x, y in pts]
            for pts in (pc([(0.80, -1.0), (0.84, -0.45), (0.83, 0.0), (0.90, 0.35)]),  # distal transverse
                        pc([(0.63, -0.85), (0.68, -0.3), (0.76, 0.25), (0.86, 0.75)]),  # proximal transverse
                        pc([(0.80, 0.85), (0.62, 0.55), (0.40, 0.35), (0.18, 0.28), (0.02, 0.22)]),  # thenar
                        pc([(-0.02, -0.7), (-0.03, 0.0), (-0.02, 0.7)]),  # wrist
                        pc([(-0.09, -0.6), (-0.10, 0.0), (-0.09, 0.6)])):
                _crease(dark, grid, pts, CREASE_DEPTH * 0.9, sigma=1.2 * CREASE_SIGMA_M)
        rgb = colour[None, None, :] * (shade * dark)[..., None]
        rgb[..., 0] *= 1.0 + 0.02 * np.clip(-mottle, 0, None)  # darker mottles a little redder
        sides.append(rgb)
    img = np.concatenate(sides, axis=1)
    return np.clip(np.round(img * 255), 0, 255).astype(np.uint8)
