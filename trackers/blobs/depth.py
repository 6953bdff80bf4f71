"""The blob size filter at the blob's depth (the skin tracker's ``scale=depth``).

A hand or a face at depth Z covers ``(Z_ref / Z)^2`` times the pixels it covers at the
reference depth, so a fixed area filter that keeps a near person's hands drops a far
person's. Here each blob of the first camera gets a depth by stereo:

1. the second camera's image is turned into ``P(H | C)`` once a frame (colour alone: that
   camera has no background model), smoothed as the first camera's probabilities; the match
   runs at half resolution (:data:`MATCH_SCALE`, both the image and the blob's mask: a
   quarter of the work; the disparity is then known to about a pixel, 3 % of the depth of a
   hand 1.3 m away), over the rows the blobs span;
2. the blob's mask (from the first camera's probabilities) is the template, searched in the
   strip of the second image on the same rows (:data:`ROW_SLACK_PX` more above and below: the
   lens's distortion bends the epipolar lines a little) over the disparities of depths from
   :data:`MIN_DEPTH_M` on; the best normalised cross-correlation (OpenCV ``matchTemplate``,
   ``TM_CCORR_NORMED``) gives the blob's position there; below :data:`MIN_CORRELATION` the
   blob has no depth;
3. the depth of the blob's box centre: for a rig of parallel cameras with the same
   intrinsics (the robot head) ``f B / d`` with ``d`` the disparity of the two positions
   after undistortion (a per-pixel table made once per rig); otherwise the two positions are
   triangulated through the calibrated rig (:meth:`models.camera.StereoRig.triangulate`)
   and the depth is the point's z in the first camera.

``min_area`` (pixels at 640 px of image width, as the fixed filter) then holds at
:data:`Z_REF_M` (the distance of the scene it was chosen on, the default skin-blob scene's
1.3 m) and becomes ``min_area (Z_ref / Z)^2``; a blob without a depth keeps the fixed filter.
The blob's scale ``Z_ref / Z`` goes to the hypotheses (:mod:`.layer3`).
"""

from __future__ import annotations

import cv2
import numpy as np

Z_REF_M = 1.3
Z_MAX_M = 8.0
MIN_DEPTH_M = 0.4
MIN_CORRELATION = 0.6
ROW_SLACK_PX = 3
MATCH_SCALE = 0.5


def _k(cam) -> float:
    return cam.size_px[0] / 640.0


def area_at(min_area: float, cam, z_m: float) -> float:
    """The filter's area (pixels) for a blob at depth ``z_m`` (module docstring)."""
    return float(min_area) * _k(cam) ** 2 * (Z_REF_M / float(z_m)) ** 2


def floor_area(min_area: float, cam) -> int:
    """The smallest area any depth allows (at :data:`Z_MAX_M`): layer 2's own filter."""
    return max(4, int(area_at(min_area, cam, Z_MAX_M)))


class _RigTables:
    """Per rig: whether it is a parallel pair with one set of intrinsics, and the undistorted
    x of every pixel of each camera (for the disparity)."""

    def __init__(self, rig):
        left, right = rig.cameras
        R = np.asarray(left.world_from_cam, float)[:3, :3].T @ np.asarray(right.world_from_cam, float)[:3, :3]
        t = np.asarray(left.cam_from_world, float) @ np.r_[np.asarray(right.world_from_cam, float)[:3, 3], 1.0]
        self.parallel = bool(np.allclose(R, np.eye(3), atol=1e-9) and abs(t[1]) < 1e-9 and abs(t[2]) < 1e-9
                             and np.allclose(left.K, right.K) and np.allclose(left.dist, right.dist))
        self.f, self.B = float(left.K[0, 0]), float(np.linalg.norm(t[:3]))
        if self.parallel:
            w, h = left.size_px
            uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
            self.ideal_u = left.undistort_pixels(np.c_[uu.ravel(), vv.ravel()])[:, 0].reshape(h, w)


_TABLES: dict = {}


def _tables(rig) -> _RigTables:
    """The tables of a rig, kept while its intrinsics and the cameras' relative pose stay
    the same (a panning head's rig moves as a whole: the tables do not change)."""
    left, right = rig.cameras
    rel = np.asarray(left.cam_from_world, float) @ np.asarray(right.world_from_cam, float)
    key = (tuple(np.round(left.K.ravel(), 9)), tuple(np.round(right.K.ravel(), 9)), tuple(np.round(left.dist, 12)),
           tuple(np.round(right.dist, 12)), tuple(left.size_px), tuple(np.round(rel.ravel(), 9)))
    t = _TABLES.get(key)
    if t is None:
        t = _RigTables(rig)
        _TABLES.clear()  # one rig at a time
        _TABLES[key] = t
    return t


def blob_depths(lab, n: int, right_rgb, skin, rig, *, smooth_px: float = 0.0, tables: "_RigTables | None" = None) -> np.ndarray:
    """(n,) depth in metres of every blob of ``lab`` (NaN: no stereo match)."""
    from scipy import ndimage

    tables = tables or _tables(rig)
    left = rig.cameras[0]
    k = MATCH_SCALE
    dmax = int(np.ceil(tables.f * tables.B / MIN_DEPTH_M))
    H, W = lab.shape
    out = np.full(n, np.nan)
    if n == 0:
        return out
    boxes = [sl for sl in ndimage.find_objects(lab, n)]
    rows = [sl[0] for sl in boxes if sl is not None]
    top = max(0, min(r.start for r in rows) - ROW_SLACK_PX)
    bottom = min(H, max(r.stop for r in rows) + ROW_SLACK_PX)
    t0, t1 = int(np.floor(top * k)), int(np.ceil(bottom * k))
    band = cv2.resize(np.ascontiguousarray(right_rgb[int(t0 / k):int(t1 / k)]), None, fx=k, fy=k, interpolation=cv2.INTER_AREA)
    right_p = skin.colour_probability(band)
    if smooth_px > 0:
        right_p = cv2.GaussianBlur(right_p, (0, 0), smooth_px * k)
    hb, wb = right_p.shape
    for b, sl in enumerate(boxes):
        if sl is None:
            continue
        vs, us = sl
        mask = (lab[sl] == b + 1).astype(np.float32)
        tpl = cv2.resize(mask, (max(1, int(round(mask.shape[1] * k))), max(1, int(round(mask.shape[0] * k)))),
                         interpolation=cv2.INTER_AREA)
        r0 = max(0, int(np.floor((vs.start - ROW_SLACK_PX) * k)) - t0)
        r1 = min(hb, int(np.ceil((vs.stop + ROW_SLACK_PX) * k)) - t0)
        c0 = max(0, int(np.floor((us.start - dmax) * k)))
        c1 = min(wb, int(np.ceil((us.stop + ROW_SLACK_PX) * k)))
        if r1 - r0 < tpl.shape[0] or c1 - c0 < tpl.shape[1] or tpl.max() <= 0:
            continue
        res = cv2.matchTemplate(right_p[r0:r1, c0:c1], tpl, cv2.TM_CCORR_NORMED)
        _, best, _, (du, dv) = cv2.minMaxLoc(res)
        if not best >= MIN_CORRELATION:
            continue
        uv_l = np.array([(us.start + us.stop - 1) / 2, (vs.start + vs.stop - 1) / 2])
        # the template's top-left at (c0 + du, t0 + r0 + dv) of the half-resolution image
        uv_r = uv_l + [(c0 + du) / k - us.start, (t0 + r0 + dv) / k - vs.start]
        uv_r[1] = min(max(uv_r[1], 0), H - 1)
        if uv_r[0] >= uv_l[0] or uv_r[0] < 0:  # no disparity: at infinity or a wrong match
            continue
        if tables.parallel:
            iu = tables.ideal_u
            d = iu[int(round(uv_l[1])), int(round(uv_l[0]))] - iu[int(round(min(uv_r[1], H - 1))), int(round(uv_r[0]))]
            z = tables.f * tables.B / d if d > 0 else np.nan
        else:
            X = rig.triangulate(uv_l[None], uv_r[None])[0]
            z = float((left.cam_from_world @ np.r_[X, 1.0])[2])
        if np.isfinite(z) and z > 0.5 * MIN_DEPTH_M:
            out[b] = z
    return out


def filter_by_depth(lab, n: int, right_rgb, skin, rig, min_area: float, fixed_area: int, *, smooth_px: float = 0.0):
    """Drop the blobs smaller than the area their depth allows (module docstring): the new
    label image, its blob count and each kept blob's scale ``Z_ref / Z`` (NaN without a depth)."""
    z = blob_depths(lab, n, right_rgb, skin, rig, smooth_px=smooth_px)
    areas = np.bincount(lab.ravel(), minlength=n + 1)[1:]
    cam = rig.cameras[0]
    keep = np.zeros(n + 1, bool)
    scales = []
    for b in range(n):
        thr = fixed_area if not np.isfinite(z[b]) else area_at(min_area, cam, z[b])
        if areas[b] >= thr:
            keep[b + 1] = True
            scales.append(np.nan if not np.isfinite(z[b]) else Z_REF_M / z[b])
    if keep[1:].all():
        return lab, n, np.asarray(scales)
    new = np.zeros(n + 1, np.int32)
    new[keep] = np.arange(1, keep.sum() + 1)
    return new[lab], int(keep.sum()), np.asarray(scales)
