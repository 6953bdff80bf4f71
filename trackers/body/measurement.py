"""The measurement model of the body tracker ([FHD09] Sec. III-B): an edge cue and a region
colour cue of the simplified cylinder projection, with an occlusion model.

Images: both cameras are rectified once per frame (``cv2.stereoRectify``, alpha 0), so a
limb's cylinder projects in closed form through a pinhole (the paper works on "the rectified
image"); reported 2D points go back through the real lens (:meth:`RectifiedPair.camera`).

- **Simplified cylinder projection**: a cylinder of radius r between axis points a and b
  (camera frame, depth z) is the quadrilateral around the projected axis whose half width
  runs linearly from f r / z_a to f r / z_b. A limb's distal cylinder reaches past the wrist
  by the hand's length and past the ankle by the foot's height
  (:func:`trackers.body.model.extended`): a shank that stopped at the ankle left the shoe's
  pixels to be explained by tilting the leg toward the camera (the camera looks down, so a
  nearer ankle projects lower), which put the ankles 23 cm too near on the standing person
  of the wave scene (with the extension: 4-9 cm).
- **Edge image** (:func:`edge_image`): a thresholded gradient image (0.5) plus a thresholded
  difference image against the previous frame where it meets a gradient (another 0.5), so
  that moving edges score 1 and still ones 0.5, blurred (Gaussian) and scaled to [0, 1].
- **Edge score**: the mean edge image along the two long sides of every cylinder of the limb
  (:data:`EDGE_SAMPLES` per side).
- **Surface score**: a regular grid on the quadrilateral (:data:`RINGS` rings along the axis x
  :data:`ACROSS` across), each sample's colour against the reference colour of its ring,
  linearly interpolated from the part's ten reference colours; similarity
  ``max(0, 1 - SAD / COLOUR_TAU)`` (SAD over RGB, 0-255), the SAD taken after scaling the
  pixel to the reference's brightness, plus :data:`BRIGHTNESS_WEIGHT` times the brightness
  difference (our change to the paper's plain SAD: a limb raised into the light keeps its
  colour, not its brightness).
- **Occlusion model** (:func:`zbuffer`): the other parts' quadrilaterals (from the current
  state of the mass-spring model), rasterised with their front-surface depth (the cylinder's:
  one radius before the axis on it, the axis depth at the outline) into a grid
  :data:`ZBUFFER_SCALE` times coarser than the image; a sample whose depth lies behind the
  grid's by more than :data:`OCCLUSION_MARGIN_M` is occluded. The filtered limb's own two
  cylinders are not tested against each other (a forearm hiding its own upper arm is not
  modelled).
- **Foreshortening**: each cylinder's samples are weighted by the share of its length the
  image shows (projected length over ``f * length / depth``), so that the evidence is an
  integral over the image rather than a mean over samples: a limb turned toward the camera,
  whose few pixels all look right, no longer outscores the limb that explains the whole arm
  (without it the filters fold forearms toward the camera; our addition to the paper, which
  notes that bent limbs need "a certain amount of foreshortening" before the model follows).
  The weight is full from ``fs_full`` of the length on (:data:`FORESHORTENING_FULL`): 1 for
  the arms, 0.8 for the legs. The robot head looks down on a standing person's legs, which
  the image shows at about 0.92 of their length; weighted by that, a leg tilted toward the
  camera (square to the view) scored higher than the true one, and the filters put the ankles
  15-20 cm too near (measured on the wave scene, the mean 3D error of persons 1-5: 92 mm with
  1 for the legs, 79 mm with 0.8).
- **Stereo** (``limb_stereo``, our addition; the paper's tracker uses its stereo for the head
  alone): a disparity map of the rectified pair (:func:`disparity_map`, OpenCV's semi-global
  matcher at half resolution) and, per limb hypothesis, the Huber loss of the disparities its
  cylinders' facing surfaces predict at points along their axes against the map
  (:func:`limb_stereo_loss`; samples behind the occlusion grid and pixels the matcher left
  empty do not count). It measures what the single view cannot: how near the limb is.
- **Defaults**: a visible sample's evidence is its score less the score a sample gets on the
  background (the mean of the edge image over the frame and, for colour, each part's mean
  similarity to the pixels of the background frame, :meth:`ColourModel.background_level`).
  An occluded or out-of-view sample gets the evidence ``hidden`` the caller gives: the limb
  filters give half the evidence per visible sample of their last estimate
  (:data:`trackers.body.limbs.HIDDEN_SHARE`), between a sample on the background (0) and one
  on the limb, so that neither hidden nor visible states are preferred for being so.
"""

from __future__ import annotations

import cv2
import numpy as np
from numba import njit

EDGE_SAMPLES = 8
RINGS = 10
ACROSS = (-0.55, 0.0, 0.55)
COLOUR_TAU = 150.0
BRIGHTNESS_WEIGHT = 0.3  # shading changes brightness more than colour (a limb lit from above)
ZBUFFER_SCALE = 4
OCCLUSION_MARGIN_M = 0.03
GRADIENT_THRESHOLD = 50  # |Sobel x| + |Sobel y| (3x3, grey 0-255): about 6 grey levels per px
DIFFERENCE_THRESHOLD = 12.0  # grey levels between frames
EDGE_BLUR_SIGMA_PX = 2.0
EDGE_GAIN = 2.0
#: The share of a limb's length from which its evidence counts in full, per limb (docstring).
FORESHORTENING_FULL = {"arm_left": 1.0, "arm_right": 1.0, "leg_left": 0.8, "leg_right": 0.8}


class RectifiedPair:
    """Rectification of a stereo rig and the pinhole of each rectified camera."""

    def __init__(self, rig):
        self.rig = rig
        rect = rig.rectification()
        w, h = rig.left.size_px
        self.size = (w, h)
        self.maps = [cv2.initUndistortRectifyMap(cam.K, cam.dist, R, Pm[:, :3], (w, h), cv2.CV_16SC2)
                     for cam, R, Pm in ((rig.left, rect.R1, rect.P1), (rig.right, rect.R2, rect.P2))]
        self.K = rect.P1[:3, :3].copy()
        self.R1, self.R2 = rect.R1, rect.R2
        self.baseline_px = float(-rect.P2[0, 3])  # f * B
        self.fx, self.fy, self.cx, self.cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]

    def rectify(self, images: dict, names) -> list:
        return [cv2.remap(images[n], m[0], m[1], cv2.INTER_LINEAR) for n, m in zip(names, self.maps)]

    def rect_from_world(self, rig) -> np.ndarray:
        """(4, 4) the rectified left camera's frame from the world at this frame's rig pose."""
        T = np.eye(4)
        T[:3, :3] = self.R1
        return T @ rig.left.cam_from_world

    def project(self, rect_from_world, points):
        """Pinhole pixels (..., 2) and depth (...,) in the rectified left image."""
        pc = points @ rect_from_world[:3, :3].T + rect_from_world[:3, 3]
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.stack([self.fx * pc[..., 0] / z + self.cx, self.fy * pc[..., 1] / z + self.cy], -1), z

    def ray(self, rect_from_world, uv, depth):
        """World point at rectified-left pixel ``uv`` and depth ``depth``."""
        x = np.array([(uv[0] - self.cx) / self.fx * depth, (uv[1] - self.cy) / self.fy * depth, depth])
        R, t = rect_from_world[:3, :3], rect_from_world[:3, 3]
        return R.T @ (x - t)


def grey(rgb) -> np.ndarray:
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


def edge_image(g, g_prev) -> np.ndarray:
    """The blurred combination of thresholded gradient and difference images (module docstring),
    float32 in [0, 1]. The gradient magnitude is the L1 norm of the 3x3 Sobel pair."""
    gx = cv2.Sobel(g, cv2.CV_16S, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_16S, 0, 1, ksize=3)
    mag = cv2.add(cv2.convertScaleAbs(gx), cv2.convertScaleAbs(gy))
    grad = mag > GRADIENT_THRESHOLD
    e = grad.astype(np.uint8) * 100
    if g_prev is not None:
        diff = (cv2.absdiff(g, g_prev) > DIFFERENCE_THRESHOLD).astype(np.uint8)
        diff = cv2.dilate(diff, np.ones((3, 3), np.uint8)) > 0
        e[grad & diff] = 200
    e = cv2.GaussianBlur(e, (0, 0), EDGE_BLUR_SIGMA_PX)
    # a one-pixel line under the blur peaks at 1 / (sqrt(2 pi) sigma) of its height; a Sobel
    # edge is two to three pixels wide: scaled by EDGE_GAIN, a still edge peaks near 0.5 and the
    # score falls off within about two blur widths of it
    return np.minimum(e.astype(np.float32) * (EDGE_GAIN / 200.0), 1.0)


def motion_image(g, g_prev, scale: int = 8) -> np.ndarray:
    """The paper's motion image: the thresholded difference image, down-sampled ``scale`` times
    and heavily blurred, in [0, 1] (for the motion-dependent noise of the limbs' filters)."""
    h, w = g.shape
    if g_prev is None:
        return np.zeros((h // scale, w // scale), np.float32)
    d = (cv2.absdiff(g, g_prev) > DIFFERENCE_THRESHOLD).astype(np.float32)
    small = cv2.resize(d, (w // scale, h // scale), interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), 2.0)
    m = small.max()
    return small / m if m > 0 else small


def parts_camera(X, rect_from_world, segments, radii) -> np.ndarray:
    """(M, 7) cylinders ``[a (3), b (3), r]`` in the rectified camera frame from states X (16, 3):
    ``segments`` (M, 2) point indices, ``radii`` (M,); a segment whose two points are equal is
    a sphere (the head)."""
    R, t = rect_from_world[:3, :3], rect_from_world[:3, 3]
    a = X[segments[:, 0]] @ R.T + t
    b = X[segments[:, 1]] @ R.T + t
    return np.column_stack([a, b, radii])


@njit(cache=True)
def _zbuffer_kernel(parts, fx, fy, cx, cy, scale, Z):
    Hz, Wz = Z.shape
    for m in range(parts.shape[0]):
        az, bz = parts[m, 2], parts[m, 5]
        if az <= 0.05 or bz <= 0.05:
            continue
        r = parts[m, 6]
        ua = fx * parts[m, 0] / az + cx
        va = fy * parts[m, 1] / az + cy
        ub = fx * parts[m, 3] / bz + cx
        vb = fy * parts[m, 4] / bz + cy
        ra, rb = fx * r / az, fx * r / bz
        rmax = max(ra, rb)
        j0 = max(0, int((min(ua, ub) - rmax) / scale))
        j1 = min(Wz - 1, int((max(ua, ub) + rmax) / scale) + 1)
        i0 = max(0, int((min(va, vb) - rmax) / scale))
        i1 = min(Hz - 1, int((max(va, vb) + rmax) / scale) + 1)
        dx, dy = ub - ua, vb - va
        dd = dx * dx + dy * dy
        for i in range(i0, i1 + 1):
            v = (i + 0.5) * scale - 0.5
            for j in range(j0, j1 + 1):
                u = (j + 0.5) * scale - 0.5
                if dd < 1e-9:
                    t = 0.0
                else:
                    t = ((u - ua) * dx + (v - va) * dy) / dd
                    if t < 0.0 or t > 1.0:
                        continue
                px, py = ua + t * dx - u, va + t * dy - v
                rr = ra + t * (rb - ra)
                d2 = px * px + py * py
                if d2 <= rr * rr:
                    # the cylinder's front surface: nearest on the axis, receding to the axis depth at the outline
                    z = az + t * (bz - az) - r * np.sqrt(max(0.0, 1.0 - d2 / max(rr * rr, 1e-12)))
                    if z < Z[i, j]:
                        Z[i, j] = z


def zbuffer(parts, pair: RectifiedPair, scale: int = ZBUFFER_SCALE) -> np.ndarray:
    """The occlusion grid of ``parts`` (:func:`parts_camera`): per cell, the nearest front-surface
    depth (m) of a part covering its centre, inf where none."""
    w, h = pair.size
    Z = np.full(((h + scale - 1) // scale, (w + scale - 1) // scale), np.inf, np.float32)
    _zbuffer_kernel(np.ascontiguousarray(parts, np.float64), pair.fx, pair.fy, pair.cx, pair.cy, scale, Z)
    return Z


@njit(cache=True)
def _sample(u, v, W, H):
    iu = int(u + 0.5)
    iv = int(v + 0.5)
    if iu < 0 or iv < 0 or iu >= W or iv >= H:
        return -1, -1
    return iv, iu


@njit(cache=True)
def _visible(u, v, z, W, H, Z, scale, margin):
    """The pixel (row, column) of a sample at (u, v) and depth z, or (-1, -1) when it is outside
    the image or behind the occlusion grid's surface by more than ``margin``."""
    iv, iu = _sample(u, v, W, H)
    if iv < 0:
        return -1, -1
    Hz, Wz = Z.shape
    if Z[min(iv // scale, Hz - 1), min(iu // scale, Wz - 1)] < z - margin:
        return -1, -1
    return iv, iu


@njit(cache=True)
def _similarity(a0, a1, a2, r0, r1, r2, tau):
    """Shading-tolerant similarity of a pixel to a reference colour: the SAD of the pixel scaled
    to the reference's brightness, plus BRIGHTNESS_WEIGHT times their brightness difference."""
    sa = a0 + a1 + a2 + 1.0
    sr = r0 + r1 + r2 + 1.0
    k = sr / sa
    sad = abs(a0 * k - r0) + abs(a1 * k - r1) + abs(a2 * k - r2) + BRIGHTNESS_WEIGHT * abs(sa - sr)
    return max(0.0, 1.0 - sad / tau)


@njit(cache=True)
def _limb_kernel(pc, radii, fx, fy, cx, cy, E, img, ref, Z, scale, margin, e_def, c_def, across, n_edge, n_ring,
                 tau, fs_full, hid_e, hid_c, edge_end, out):
    """pc (N, 3, 3) particle points in the camera frame; out (N, 3): the edge and colour evidence
    (module docstring) and the visible fraction of the samples."""
    N = pc.shape[0]
    H, W = E.shape
    na = across.shape[0]
    for n in range(N):
        es, cs, vis, tot = 0.0, 0.0, 0, 0
        for c in range(2):
            a0, a1, a2 = pc[n, c, 0], pc[n, c, 1], pc[n, c, 2]
            b0, b1, b2 = pc[n, c + 1, 0], pc[n, c + 1, 1], pc[n, c + 1, 2]
            tot += 2 * n_edge + n_ring * na
            if a2 <= 0.05 or b2 <= 0.05:
                continue  # behind the camera: every sample at its default, no evidence
            ua, va = fx * a0 / a2 + cx, fy * a1 / a2 + cy
            ub, vb = fx * b0 / b2 + cx, fy * b1 / b2 + cy
            ra, rb = fx * radii[c] / a2, fx * radii[c] / b2
            dx, dy = ub - ua, vb - va
            L = np.sqrt(dx * dx + dy * dy)
            if L < 1e-6:
                nx, ny = 1.0, 0.0
            else:
                nx, ny = -dy / L, dx / L
            # the share of the limb's length that the image shows (1: parallel to the image plane)
            bone = np.sqrt((b0 - a0) ** 2 + (b1 - a1) ** 2 + (b2 - a2) ** 2)
            full = fx * bone / (0.5 * (a2 + b2))
            fs = min(1.0, L / (fs_full * full)) if full > 1e-9 else 0.0
            span = edge_end if c == 1 else 1.0  # the distal cylinder's edge samples end there
            for k in range(n_edge):
                t = span * (k + 0.5) / n_edge
                z = a2 + t * (b2 - a2)
                rr = ra + t * (rb - ra)
                for side in (-1.0, 1.0):
                    u = ua + t * dx + side * rr * nx
                    v = va + t * dy + side * rr * ny
                    iv, iu = _visible(u, v, z, W, H, Z, scale, margin)
                    if iv < 0:
                        es += fs * hid_e
                        continue
                    vis += 1
                    es += fs * (E[iv, iu] - e_def)
            for k in range(n_ring):
                t = (k + 0.5) / n_ring
                z = a2 + t * (b2 - a2) - radii[c]
                rr = ra + t * (rb - ra)
                # reference colour at t (ten colours at the ring centres, linear between them)
                x = t * ref.shape[1] - 0.5
                i0 = int(np.floor(x))
                f = x - i0
                i0c = min(max(i0, 0), ref.shape[1] - 1)
                i1c = min(max(i0 + 1, 0), ref.shape[1] - 1)
                r0 = (1 - f) * ref[c, i0c, 0] + f * ref[c, i1c, 0]
                r1 = (1 - f) * ref[c, i0c, 1] + f * ref[c, i1c, 1]
                r2 = (1 - f) * ref[c, i0c, 2] + f * ref[c, i1c, 2]
                for q in range(na):
                    u = ua + t * dx + across[q] * rr * nx
                    v = va + t * dy + across[q] * rr * ny
                    iv, iu = _visible(u, v, z, W, H, Z, scale, margin)
                    if iv < 0:
                        cs += fs * hid_c
                        continue
                    vis += 1
                    cs += fs * (_similarity(img[iv, iu, 0], img[iv, iu, 1], img[iv, iu, 2], r0, r1, r2, tau) - c_def[c])
        out[n, 0] = es / (4 * n_edge)
        out[n, 1] = cs / (2 * n_ring * na)
        out[n, 2] = vis / max(tot, 1)


def limb_scores(pair: RectifiedPair, rect_from_world, pts, radii, E, img, ref, Z, e_def, c_def,
                fs_full: float = 1.0, hidden=(0.0, 0.0), edge_end: float = 1.0) -> np.ndarray:
    """(N, 3) edge evidence, surface evidence and visible fraction of limb hypotheses ``pts``
    (N, 3, 3) world (root, middle, end); ``radii`` (2,) of its two cylinders, ``ref`` (2, 10, 3)
    their reference colours, ``Z`` the occlusion grid of the other parts, ``e_def`` and
    ``c_def`` (2,) the defaults. Evidence: the mean over the samples of (score - default),
    a sample occluded or outside the image counting 0, each cylinder's samples weighted by its
    foreshortening (module docstring), full from ``fs_full`` of the length on; with zero
    defaults, the weighted mean scores. The distal cylinder's edge samples cover the first
    ``edge_end`` of its length (its surface samples all of it)."""
    if not 0.0 < edge_end <= 1.0:
        raise ValueError(f"edge_end: expected a share of the length in (0, 1], got {edge_end!r}")
    pc = pts @ rect_from_world[:3, :3].T + rect_from_world[:3, 3]
    out = np.empty((len(pts), 3))
    _limb_kernel(np.ascontiguousarray(pc), np.asarray(radii, np.float64), pair.fx, pair.fy, pair.cx, pair.cy, E, img,
                 np.asarray(ref, np.float32), Z, ZBUFFER_SCALE, OCCLUSION_MARGIN_M, float(e_def),
                 np.asarray(c_def, np.float64), np.asarray(ACROSS, np.float64), EDGE_SAMPLES, RINGS, COLOUR_TAU,
                 float(fs_full), float(hidden[0]), float(hidden[1]), float(edge_end), out)
    return out


#: The limbs' stereo cue (``limb_stereo``, our addition; :func:`disparity_map`, :func:`limb_stereo_loss`):
#: the disparity map is computed at 1 / STEREO_SCALE of the image's resolution (7-14 ms at
#: 320x240 on one core, against 60-75 ms at full resolution for the same depths within 5 cm on
#: the wave scene at 2.5 m), by OpenCV's semi-global matcher with blocks of STEREO_BLOCK pixels.
STEREO_SCALE = 2
STEREO_BLOCK = 5
#: the nearest depth the matcher searches (m): sets its disparity range
STEREO_NEAR_M = 1.2
#: samples along each of a limb's two cylinders
STEREO_SAMPLES = 6
#: a disparity's standard deviation (px at full resolution; SGBM's sub-pixel 1/16 at half
#: resolution, and the blocks' smoothing across a limb's outline) and the Huber loss's knee, in
#: standard deviations: a sample whose block reads the wall behind a thin forearm costs only
#: linearly
STEREO_SIGMA_PX = 0.5
STEREO_HUBER = 3.0
#: A sample whose measured disparity puts the surface well behind its hypothesis's (the matcher
#: sees past the limb: :data:`STEREO_BEHIND_M`) costs at most this: the quadratic's value at the Huber knee, so past
#: the knee it is a truncated quadratic. A thin limb before a distant background is often matched
#: to the background at half resolution: on the wave scene, person 2's upper arm at the start of
#: folding the arms read the wall's 12 px where it lay at 19, the true pose cost 17 per sample and
#: the left arm was lost for 39 frames to a forearm lying along the other one. A sample that reads
#: something *in front* of its hypothesis (the hypothesis behind a surface the camera sees) pays
#: the full Huber loss: that error is evidence, a background seen past a limb is not.
STEREO_BEHIND_CAP = 0.5 * STEREO_HUBER ** 2
#: ... where the surface the matcher found lies more than this (m) behind the sample's: further
#: than a person is thick, so not the limb, nor the body it lies on. Nearer, a hypothesis in front
#: of its limb reads the limb behind it and pays in full (with the cap wherever the map read
#: anything behind, persons 1 and 4 lost the reaching left arm at seed 0, which the capped loss no
#: longer pulled back from in front of it; at 0.3 m person 4 still did)
STEREO_BEHIND_M = 0.5


def disparity_map(left_grey, right_grey, pair: RectifiedPair, scale: int = STEREO_SCALE) -> np.ndarray:
    """(H / scale, W / scale) float32 disparity (pixels of the full-resolution rectified
    images: ``pair.baseline_px / depth``) of the rectified grey pair, from
    ``cv2.StereoSGBM`` on the images reduced by ``scale`` (area averaging); 0 where the matcher
    finds no unique correspondence (its uniqueness, speckle and left-right checks)."""
    def small(g):
        g = np.clip(np.asarray(g, np.float32), 0, 255)
        if scale > 1:
            g = cv2.resize(g, (g.shape[1] // scale, g.shape[0] // scale), interpolation=cv2.INTER_AREA)
        return g.astype(np.uint8)

    nd = int(np.ceil(pair.baseline_px / STEREO_NEAR_M / scale / 16.0)) * 16
    b = STEREO_BLOCK
    sgbm = cv2.StereoSGBM_create(minDisparity=0, numDisparities=max(16, nd), blockSize=b, P1=8 * b * b,
                                 P2=32 * b * b, uniquenessRatio=10, speckleWindowSize=50, speckleRange=2,
                                 disp12MaxDiff=1)
    D = sgbm.compute(small(left_grey), small(right_grey)).astype(np.float32) * (scale / 16.0)
    D[D <= 0] = 0.0
    return D


@njit(cache=True)
def _stereo_kernel(pc, radii, fx, fy, cx, cy, D, dscale, W, H, Z, scale, margin, baseline_px, sigma, huber, n_t, behind_cap,
                   behind_m, out):
    Hd, Wd = D.shape
    for n in range(pc.shape[0]):
        total, count = 0.0, 0
        for c in range(pc.shape[1] - 1):
            a0, a1, a2 = pc[n, c, 0], pc[n, c, 1], pc[n, c, 2]
            b0, b1, b2 = pc[n, c + 1, 0], pc[n, c + 1, 1], pc[n, c + 1, 2]
            for k in range(n_t):
                t = (k + 0.5) / n_t
                x, y, z = a0 + t * (b0 - a0), a1 + t * (b1 - a1), a2 + t * (b2 - a2)
                zf = z - radii[c]  # the surface facing the camera
                if zf <= 0.05:
                    continue
                u, v = fx * x / z + cx, fy * y / z + cy
                iv, iu = _visible(u, v, zf, W, H, Z, scale, margin)
                if iv < 0:
                    continue
                d = D[min(iv // dscale, Hd - 1), min(iu // dscale, Wd - 1)]
                if d <= 0.0:
                    continue
                r = abs(baseline_px / zf - d) / sigma
                cost = 0.5 * r * r if r < huber else huber * r - 0.5 * huber * huber
                if behind_cap > 0.0 and baseline_px / d - zf > behind_m:
                    cost = min(cost, behind_cap)
                total += cost
                count += 1
        out[n, 0] = total / count if count else 0.0
        out[n, 1] = count


def limb_stereo_loss(pair: RectifiedPair, rect_from_world, pts, radii, D, Z, size) -> np.ndarray:
    """(N, 2) the mean Huber loss of the disparities (:data:`STEREO_SIGMA_PX`,
    :data:`STEREO_HUBER`; capped at :data:`STEREO_BEHIND_CAP` where the map reads a surface
    more than :data:`STEREO_BEHIND_M` behind the hypothesis) of limb hypotheses ``pts`` (N, 3, 3) world, at :data:`STEREO_SAMPLES`
    points along each cylinder's axis (the depth of its surface facing the camera, one radius
    before the axis), against the disparity map ``D`` (:func:`disparity_map`), and the number of
    samples that counted: in the image, not behind the occlusion grid ``Z`` of the other parts,
    and where the matcher found a disparity. 0 where none did. ``size``: the image's (W, H)."""
    pc = pts @ rect_from_world[:3, :3].T + rect_from_world[:3, 3]
    out = np.empty((len(pts), 2))
    W, H = size
    _stereo_kernel(np.ascontiguousarray(pc), np.asarray(radii, np.float64), pair.fx, pair.fy, pair.cx, pair.cy,
                   np.ascontiguousarray(D, np.float32), int(round(W / D.shape[1])), int(W), int(H), Z, ZBUFFER_SCALE,
                   OCCLUSION_MARGIN_M, float(pair.baseline_px), STEREO_SIGMA_PX, STEREO_HUBER, STEREO_SAMPLES,
                   STEREO_BEHIND_CAP, STEREO_BEHIND_M, out)
    return out


@njit(cache=True)
def _ring_colours_kernel(pc, radii, fx, fy, cx, cy, img, fg, across, n_ring, Z, scale, margin, sums, counts):
    H, W = fg.shape
    Hz, Wz = Z.shape
    for c in range(pc.shape[0] - 1):
        a0, a1, a2 = pc[c, 0], pc[c, 1], pc[c, 2]
        b0, b1, b2 = pc[c + 1, 0], pc[c + 1, 1], pc[c + 1, 2]
        if a2 <= 0.05 or b2 <= 0.05:
            continue
        ua, va = fx * a0 / a2 + cx, fy * a1 / a2 + cy
        ub, vb = fx * b0 / b2 + cx, fy * b1 / b2 + cy
        ra, rb = fx * radii[c] / a2, fx * radii[c] / b2
        dx, dy = ub - ua, vb - va
        L = np.sqrt(dx * dx + dy * dy)
        nx, ny = (1.0, 0.0) if L < 1e-6 else (-dy / L, dx / L)
        for k in range(n_ring):
            t = (k + 0.5) / n_ring
            z = a2 + t * (b2 - a2) - radii[c]
            rr = ra + t * (rb - ra)
            for q in range(across.shape[0]):
                u = ua + t * dx + across[q] * rr * nx
                v = va + t * dy + across[q] * rr * ny
                iv, iu = _sample(u, v, W, H)
                if iv < 0 or not fg[iv, iu]:
                    continue
                if Z[min(iv // scale, Hz - 1), min(iu // scale, Wz - 1)] < z - margin:
                    continue
                for ch in range(3):
                    sums[c, k, ch] += img[iv, iu, ch]
                counts[c, k] += 1


class ColourModel:
    """Ten reference colours along each limb cylinder ([FHD09]: constant on a ring around the
    limb), learned as a running average over the first frames from the samples that the
    background subtraction calls foreground, then fixed. ``rate`` is the running average's
    weight of a new frame's ring colour, times the local confidence (the share of the ring's
    samples that were foreground and unoccluded)."""

    def __init__(self, cylinders, rings: int = RINGS):
        self.cylinders = tuple(cylinders)
        self.ref = {c: np.zeros((rings, 3), np.float32) for c in self.cylinders}
        self.weight = {c: np.zeros(rings) for c in self.cylinders}
        self.frames = 0
        self.fixed = False
        self.background = {c: 0.0 for c in self.cylinders}

    def update(self, pair, rect_from_world, limb_pts: dict, limb_cyl: dict, radii: dict, img, fg, Z: dict,
               rate: float = 0.3):
        """Learn from one frame: ``limb_pts`` limb -> (3, 3) world points, ``limb_cyl`` limb -> its
        two cylinder names, ``Z`` limb -> occlusion grid of the other parts."""
        for limb, pts in limb_pts.items():
            pc = pts @ rect_from_world[:3, :3].T + rect_from_world[:3, 3]
            cyl = limb_cyl[limb]
            sums = np.zeros((2, RINGS, 3))
            counts = np.zeros((2, RINGS))
            _ring_colours_kernel(np.ascontiguousarray(pc), np.array([radii[c] for c in cyl], np.float64), pair.fx,
                                 pair.fy, pair.cx, pair.cy, img, fg, np.asarray(ACROSS, np.float64), RINGS, Z[limb],
                                 ZBUFFER_SCALE, OCCLUSION_MARGIN_M, sums, counts)
            for k, c in enumerate(cyl):
                ok = counts[k] > 0
                conf = counts[k] / len(ACROSS)
                mean = np.where(ok[:, None], sums[k] / np.maximum(counts[k], 1)[:, None], 0)
                first = ok & (self.weight[c] == 0)
                a = np.where(first, 1.0, rate * conf)[:, None]
                self.ref[c] = np.where(ok[:, None], (1 - a) * self.ref[c] + a * mean, self.ref[c]).astype(np.float32)
                self.weight[c] += conf
        self.frames += 1
        # a ring never seen takes its nearest seen neighbour's colour
        for c in self.cylinders:
            seen = np.flatnonzero(self.weight[c] > 0)
            if len(seen) and len(seen) < RINGS:
                near = seen[np.abs(np.arange(RINGS)[:, None] - seen[None]).argmin(1)]
                self.ref[c] = self.ref[c][near]

    def background_level(self, background_img, rng, samples: int = 3000):
        """Each cylinder's default colour score: its mean similarity to random pixels of the
        background frame."""
        h, w, _ = background_img.shape
        px = background_img[rng.integers(0, h, samples), rng.integers(0, w, samples)].astype(np.float64)
        for c in self.cylinders:
            ref = self.ref[c].astype(np.float64)
            sa = px.sum(-1)[:, None] + 1.0
            sr = ref.sum(-1)[None] + 1.0
            k = (sr / sa)[..., None]
            sad = np.abs(px[:, None, :] * k - ref[None]).sum(-1) + BRIGHTNESS_WEIGHT * np.abs(sa - sr)
            self.background[c] = float(np.maximum(0, 1 - sad / COLOUR_TAU).mean())

    def table(self, cyl) -> np.ndarray:
        return np.stack([self.ref[c] for c in cyl])
