"""Outlines of the quadric hand with self-occlusion (report sections 3.1.1.4-3.1.1.5).

For a camera and a stack of N poses, :func:`hand_outline` gives the contour samples of
every primitive of :class:`trackers.hand.model.QuadricHand`:

1. each quadric is moved into the camera frame (3.13) and projected to its conic in
   normalised image coordinates (3.28);
2. ellipses (spheres, ellipsoids) are factorised and sampled at equal parameter steps
   (3.34-3.53); the line pairs of cones and cylinders (3.58) are sampled between the points
   where each contour-generator line leaves the truncating slab (3.59-3.60); every sample
   is lifted to its 3D contour-generator point with the depth of (3.29);
3. each sample's normal comes from the tangent line ``l = C x`` (3.30), turned to point out
   of the primitive's image, then carried through the lens to pixels;
4. a sample is visible when no other primitive's solid lies on its viewing ray in front of
   it (ray-quadric entry depth, :func:`trackers.geometry.quadric.ray_entry`), tested only
   against primitives whose conservative 2D box (from their bounding spheres) contains the
   sample, the pre-test of section 3.1.1.5 (:mod:`trackers.geometry.occlusion`).

Samples behind the camera, truncated away, or of a cone seen from inside its infinite
extent (imaginary line pair) are marked invalid. A camera inside any primitive's solid is
an error (:class:`trackers.geometry.quadric.GeometryError`), not NaN.

:func:`silhouette_mask` fills the hand's image by casting the ray of every pixel centre in
the outline's box against the solids.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import conic as cn
from ..geometry import quadric as qd
from ..geometry.camera import CameraModel
from ..geometry.occlusion import conservative_boxes, visibility
from .model import QuadricHand

@dataclass(frozen=True)
class Outline:
    """Contour samples for N poses and P samples per pose (fixed by the model).

    uv_px (N, P, 2): pixels through the lens; normal_px (N, P, 2): unit outward normals in
    pixels; points_cam_m (N, P, 3): contour-generator points in the camera frame; depth_m
    (N, P): their z; valid (N, P); visible (N, P) (valid and unoccluded); primitive (P,) and
    body (P,): which primitive / body each sample belongs to."""

    uv_px: np.ndarray
    normal_px: np.ndarray
    points_cam_m: np.ndarray
    depth_m: np.ndarray
    valid: np.ndarray
    visible: np.ndarray
    primitive: np.ndarray
    body: np.ndarray


def _homog(xy):
    return np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], -1)


def _foot(line, p):
    """Closest point (..., 2) on the image line (..., 3) to the point p (..., 2)."""
    n = line[..., :2]
    s = (np.einsum("...i,...i->...", n, p) + line[..., 2]) / np.einsum("...i,...i->...", n, n)
    return p - s[..., None] * n


def _check_camera_outside(model: QuadricHand, Q, planes):
    origin = np.zeros(3)
    inside = (qd.quadric_value(Q, origin) < 0) & qd.in_slab(planes, origin)
    if inside.any():
        n, m = np.argwhere(inside)[0]
        raise qd.GeometryError(f"the camera is inside the hand's {model.names[m]} (pose {n}): no outline exists")


def contour_samples(model: QuadricHand, Q, planes, centre, axis_cam, subset=None):
    """Samples (N, P, 3) in the camera frame, their normalised normals (N, P, 2) and
    validity (N, P) for quadrics already in the camera frame (module docstring, steps 1-3).
    ``axis_cam`` (N, M, 2, 3): the axis ends of cones and cylinders in the camera frame, whose
    images pick the two points on each contour line that (3.58) starts from. ``subset``:
    sorted sample indices (of :func:`sample_owner`'s order) to compute alone (P = its length)."""
    N = Q.shape[0]
    C = cn.conic_normalised(Q)
    pts, nrm, ok = [], [], []
    start = 0
    for m, pr in enumerate(model.primitives):
        count = pr.samples * (1 if pr.kind in ("sphere", "ellipsoid") else 2)
        local = None
        if subset is not None:
            lo, hi = np.searchsorted(subset, [start, start + count])
            local = np.asarray(subset[lo:hi]) - start
        start += count
        if local is not None and not len(local):
            continue
        Cm, Qm = C[:, m], Q[:, m]
        cz = np.maximum(centre[:, m, 2:3], 1e-9)
        c_img = centre[:, m, :2] / cz  # the primitive's centre in the image, for orienting normals
        if pr.kind in ("sphere", "ellipsoid"):
            t = 2 * np.pi * (np.arange(pr.samples) if local is None else local) / pr.samples
            with np.errstate(divide="ignore", invalid="ignore"):
                x, good = cn.ellipse_points(Cm, t, check=False)  # (N, n, 3)
                x = x / x[..., 2:3]
                lam = cn.contour_depth(Qm[:, None], x)
            X = lam[..., None] * x
            v = good[:, None] & np.isfinite(X).all(-1) & (lam > 0)
            n2 = cn.outline_normal(Cm[:, None], x)
        else:
            lines, real = cn.line_pair(Cm)  # (N, 2, 3)
            Xs, vs, ns = [], [], []
            with np.errstate(divide="ignore", invalid="ignore"):
                a_img = axis_cam[:, m, :, :2] / axis_cam[:, m, :, 2:3]  # (N, 2, 2): the axis ends in the image
                Pi = qd.plane_pair(planes[:, m, 0], planes[:, m, 1])
                for j in range(2):
                    ln = lines[:, j]
                    x1 = _homog(_foot(ln, a_img[:, 0]))
                    x2 = _homog(_foot(ln, a_img[:, 1]))
                    X1 = np.concatenate([cn.contour_depth(Qm, x1)[:, None] * x1, np.ones((N, 1))], -1)
                    X2 = np.concatenate([cn.contour_depth(Qm, x2)[:, None] * x2, np.ones((N, 1))], -1)
                    E, realc = cn.clip_generator_line(X1, X2, Pi)  # (N, 2, 4)
                    E = E[..., :3] / E[..., 3:4]
                    s = np.linspace(0.0, 1.0, pr.samples)
                    X = E[:, None, 0] + s[None, :, None] * (E[:, None, 1] - E[:, None, 0])
                    v = (real & realc)[:, None] & np.isfinite(X).all(-1) & (X[..., 2] > 0)
                    Xs.append(X)
                    vs.append(v)
                    ns.append(np.broadcast_to(ln[:, None, :2] / np.linalg.norm(ln[:, None, :2], axis=-1, keepdims=True),
                                              X.shape[:-1] + (2,)))
            X, v, n2 = np.concatenate(Xs, 1), np.concatenate(vs, 1), np.concatenate(ns, 1)
            if local is not None:
                X, v, n2 = X[:, local], v[:, local], n2[:, local]
            with np.errstate(divide="ignore", invalid="ignore"):
                x = X / X[..., 2:3]
        # turn every normal away from the primitive's centre in the image
        flip = np.einsum("npi,npi->np", n2, x[..., :2] - c_img[:, None]) < 0
        n2 = np.where(flip[..., None], -n2, n2)
        pts.append(X)
        nrm.append(n2)
        ok.append(v)
    return np.concatenate(pts, 1), np.concatenate(nrm, 1), np.concatenate(ok, 1)


def sample_owner(model: QuadricHand) -> np.ndarray:
    """(P,) the primitive of every sample, in :func:`contour_samples` order."""
    per = [pr.samples if pr.kind in ("sphere", "ellipsoid") else 2 * pr.samples for pr in model.primitives]
    return np.repeat(np.arange(len(per)), per)


def hand_outline(model: QuadricHand, camera: CameraModel, angles_rad, world_from_hand,
                 occlusion: bool = True, subset=None) -> Outline:
    """Contour samples with normals, depths and visibility for N poses (module docstring).
    ``angles_rad`` (N, 20) or (20,), ``world_from_hand`` (N, 4, 4) or (4, 4).
    ``occlusion=False`` skips the occlusion test (``visible`` is then ``valid``): for
    sigma points whose samples are read at indices chosen on the mean pose; ``subset``
    (sorted sample indices) computes those samples alone, in that order (then
    ``primitive``/``body`` are the subset's)."""
    bodies = model.body_poses(angles_rad, world_from_hand)  # (N, 16, 4, 4)
    cam_from_body = camera.cam_from_world @ bodies
    Q, planes, centre = model.placed(cam_from_body)
    _check_camera_outside(model, Q, planes)
    axis_cam = np.stack([  # axis ends of cones and cylinders, camera frame
        (cam_from_body[:, pr.body] @ np.concatenate([pr.axis_m, np.ones((2, 1))], 1).T).transpose(0, 2, 1)[..., :3]
        if pr.axis_m is not None else np.zeros((len(Q), 2, 3)) for pr in model.primitives], 1)
    if subset is not None:
        subset = np.asarray(subset, int)
        if np.any(np.diff(subset) <= 0):
            raise ValueError("subset: sample indices must be strictly increasing")
    X, n2, valid = contour_samples(model, Q, planes, centre, axis_cam, subset)
    owner = sample_owner(model) if subset is None else sample_owner(model)[subset]
    vis = visibility(Q, planes, centre, model.bound_m, X, valid, owner, model.ellipsoidal) if occlusion else valid
    with np.errstate(divide="ignore", invalid="ignore"):
        x = X[..., :2] / X[..., 2:3]
        uv = camera.to_pixels(x)
        # normals through the lens: map a small step along the tangent and turn it back
        eps = 1e-5
        tang = np.stack([-n2[..., 1], n2[..., 0]], -1)
        du = camera.to_pixels(x + eps * tang) - uv
        nout = camera.to_pixels(x + eps * n2) - uv
        npx = np.stack([du[..., 1], -du[..., 0]], -1)
        npx = np.where((np.einsum("...i,...i->...", npx, nout) < 0)[..., None], -npx, npx)
        npx = npx / np.linalg.norm(npx, axis=-1, keepdims=True)
    w, h = camera.size_px
    inside = (uv[..., 0] >= -0.5) & (uv[..., 0] < w - 0.5) & (uv[..., 1] >= -0.5) & (uv[..., 1] < h - 0.5)
    valid = valid & np.isfinite(uv).all(-1) & inside
    return Outline(uv, npx, X, X[..., 2], valid, vis & valid, owner, model.body_of[owner])


def silhouette_mask(model: QuadricHand, camera: CameraModel, angles_rad, world_from_hand, margin_px: int = 2) -> np.ndarray:
    """The hand's filled image (H, W) bool for one pose: a pixel is set when the ray through
    its centre meets any primitive's truncated solid (the renderer's rule: a pixel shows a
    surface that covers its centre). Rays are cast inside the box of the outline samples
    (plus ``margin_px``) and, per primitive, only inside its conservative box."""
    o = hand_outline(model, camera, angles_rad, world_from_hand)
    w, h = camera.size_px
    mask = np.zeros((h, w), bool)
    uv = o.uv_px[0][o.valid[0]]
    if not len(uv):
        return mask
    u0, v0 = np.maximum(np.floor(uv.min(0)).astype(int) - margin_px, 0)
    u1, v1 = np.minimum(np.ceil(uv.max(0)).astype(int) + margin_px, [w - 1, h - 1])
    uu, vv = np.meshgrid(np.arange(u0, u1 + 1), np.arange(v0, v1 + 1))
    x = camera.pixels_to_normalised(np.stack([uu, vv], -1).astype(float))  # (h', w', 2)
    d = np.concatenate([x, np.ones(x.shape[:-1] + (1,))], -1)
    bodies = model.body_poses(angles_rad, world_from_hand)
    Q, planes, centre = model.placed(camera.cam_from_world @ bodies)
    box = conservative_boxes(centre, model.bound_m)[0]
    hit = np.zeros(x.shape[:-1], bool)
    for m in range(len(model.primitives)):
        b = box[m]
        sel = ~hit & (x[..., 0] >= b[0]) & (x[..., 0] <= b[2]) & (x[..., 1] >= b[1]) & (x[..., 1] <= b[3])
        if sel.any():
            t = qd.ray_entry(Q[0, m], planes[0, m], np.zeros(3), d[sel])
            hit[sel] = np.isfinite(t)
    mask[v0:v1 + 1, u0:u1 + 1] = hit
    return mask
