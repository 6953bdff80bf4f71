"""MuJoCo's own tessellation of its primitives, for a second renderer to draw the same polygons.

Curved primitives use exactly MuJoCo's tessellation: ``model.vis.quality.numslices`` azimuth
steps starting at azimuth 0, ``numstacks // 2`` elevation steps per hemisphere, vertices on
the surface, so silhouettes match MuJoCo's polygons rather than the true curves. Boxes carry
MuJoCo 4.0's per-face texture coordinates. Mesh geoms use ``mesh_vert`` / ``mesh_face`` and
MuJoCo's normals, replaced by the face normal where they are more than 37 degrees off it, as
MuJoCo's renderer does. :func:`geom_shape` is the entry point.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from .base import ZFAR_M

_G = mujoco.mjtGeom


def _revolution(strips, nslice: int):
    """Triangles of surfaces of revolution about z.

    ``strips`` is a list of ring sequences; a ring is ``(z, r, nz, nr)``: height and radius
    of the ring and the (z, radial) components of its normal. Consecutive rings of a strip
    are joined by quads. Returns positions, normals (N, 3) and triangle indices (M, 3), not
    yet consistently wound (see :func:`_orient`).
    """
    az = 2.0 * np.pi * np.arange(nslice) / nslice
    ca, sa = np.cos(az), np.sin(az)
    pos, nrm, tri = [], [], []
    base = 0
    for rings in strips:
        rings = np.asarray(rings, float)
        for z, r, nz, nr in rings:
            pos.append(np.stack([r * ca, r * sa, np.full(nslice, z)], 1))
            nrm.append(np.stack([nr * ca, nr * sa, np.full(nslice, nz)], 1))
        j = np.arange(nslice)
        j1 = (j + 1) % nslice
        for k in range(len(rings) - 1):
            a, b = base + k * nslice, base + (k + 1) * nslice
            tri.append(np.stack([a + j, a + j1, b + j1], 1))
            tri.append(np.stack([a + j, b + j1, b + j], 1))
        base += len(rings) * nslice
    return np.concatenate(pos), np.concatenate(nrm), np.concatenate(tri)


def _orient(pos, nrm, tri):
    """Wind every triangle counter-clockwise about its vertices' mean normal and drop
    degenerate ones (the pole quads of spheres)."""
    p0, p1, p2 = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
    cr = np.cross(p1 - p0, p2 - p0)
    area = np.linalg.norm(cr, axis=1)
    keep = area > 1e-9 * float(np.max(area, initial=0.0))
    flip = np.einsum("ij,ij->i", cr, nrm[tri].sum(1)) < 0
    tri = tri.copy()
    tri[flip] = tri[flip][:, [0, 2, 1]]
    return tri[keep]


def _sphere_rings(h: int, zc: float = 0.0, lo: int | None = None, hi: int | None = None):
    """Rings of a unit sphere centred at height ``zc``, elevations pi/2 * k / h for
    k = lo..hi (default -h..h)."""
    lo = -h if lo is None else lo
    hi = h if hi is None else hi
    out = []
    for k in range(lo, hi + 1):
        el = 0.5 * np.pi * k / h
        out.append((zc + math.sin(el), math.cos(el), math.sin(el), math.cos(el)))
    return out


def geom_shape(model, gid: int, size):
    """(positions, normals, texcoords or None, indices or None) of geom ``gid`` in its own
    frame, or None for geoms this backend does not draw."""
    q = model.vis.quality
    nslice = max(3, int(q.numslices))
    h = max(1, int(q.numstacks) // 2)
    t = int(model.geom_type[gid])
    s = np.asarray(size, float)
    if t in (_G.mjGEOM_SPHERE, _G.mjGEOM_ELLIPSOID):
        radii = np.full(3, s[0]) if t == _G.mjGEOM_SPHERE else s
        pos, nrm, tri = _revolution([_sphere_rings(h)], nslice)
        pos = pos * radii
        nrm = nrm / radii
    elif t == _G.mjGEOM_CAPSULE:
        r, hl = s[0], s[1]
        # unit radius; hemispheres centred at +-hl/r, joined by the open cylinder
        zc = hl / r
        rings = _sphere_rings(h, -zc, -h, 0) + _sphere_rings(h, zc, 0, h)
        pos, nrm, tri = _revolution([rings], nslice)
        pos = pos * r
    elif t == _G.mjGEOM_CYLINDER:
        r, hl = s[0], s[1]
        side = [(-1.0, 1.0, 0.0, 1.0), (1.0, 1.0, 0.0, 1.0)]
        top = [(1.0, 1.0, 1.0, 0.0), (1.0, 0.0, 1.0, 0.0)]
        bottom = [(-1.0, 0.0, -1.0, 0.0), (-1.0, 1.0, -1.0, 0.0)]
        pos, nrm, tri = _revolution([side, top, bottom], nslice)
        pos = pos * np.array([r, r, hl])
    elif t == _G.mjGEOM_BOX:
        return _box(s)
    elif t == _G.mjGEOM_PLANE:
        far = 1.05 * ZFAR_M
        half = np.array([s[0] if s[0] > 0 else far, s[1] if s[1] > 0 else far])
        u = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
        pos = np.column_stack([u * half, np.zeros(4)])
        nrm = np.tile([0.0, 0.0, 1.0], (4, 1))
        # texture: like a box's z face, in unit coordinates (finite planes only)
        uv = np.column_stack([0.5 * (1 + u[:, 0]), 0.5 * (1 - u[:, 1])])
        return pos, nrm, uv, np.array([[0, 1, 2], [0, 2, 3]])
    elif t == _G.mjGEOM_MESH:
        mid = int(model.geom_dataid[gid])
        if mid < 0:
            return None
        va, fa, fn = model.mesh_vertadr[mid], model.mesh_faceadr[mid], model.mesh_facenum[mid]
        faces = model.mesh_face[fa:fa + fn]
        pos = model.mesh_vert[va + faces.ravel()].astype(float)
        na = model.mesh_normaladr[mid]
        nrm = model.mesh_normal[na + model.mesh_facenormal[fa:fa + fn].ravel()].astype(float)
        # as MuJoCo's renderer: a vertex normal more than ~37 degrees off the face normal is
        # replaced by the face normal (this also covers meshes given without normals)
        p = pos.reshape(-1, 3, 3)
        face = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        face /= np.maximum(np.linalg.norm(face, axis=1, keepdims=True), 1e-30)
        face = np.repeat(face, 3, axis=0)
        bad = np.einsum("ij,ij->i", nrm, face) < 0.8
        nrm[bad] = face[bad]
        uv = None
        ta = model.mesh_texcoordadr[mid]
        if ta >= 0:
            st = model.mesh_texcoord[ta + model.mesh_facetexcoord[fa:fa + fn].ravel()].astype(float)
            uv = np.column_stack([st[:, 0], 1.0 - st[:, 1]])
        return pos, nrm, uv, None
    else:
        return None
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    return pos, nrm, None, _orient(pos, nrm, tri)


def _box(half):
    """Box faces with MuJoCo 4.0's per-face texture coordinates in unit units: faces
    normal to x use (y, z), to y (x, z), to z (x, y); column = (1 + a) / 2, row = (1 - b) / 2."""
    pos, nrm, uv, tri = [], [], [], []
    sq = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    for axis, (ua, va) in ((0, (1, 2)), (1, (0, 2)), (2, (0, 1))):
        for sign in (1.0, -1.0):
            p = np.zeros((4, 3))
            p[:, axis] = sign
            p[:, ua], p[:, va] = sq[:, 0], sq[:, 1]
            n = np.zeros((4, 3))
            n[:, axis] = sign
            b = 4 * len(pos)
            pos.append(p * half)
            nrm.append(n)
            uv.append(np.column_stack([0.5 * (1 + sq[:, 0]), 0.5 * (1 - sq[:, 1])]))
            t = np.array([[b, b + 1, b + 2], [b, b + 2, b + 3]])
            cr = np.cross(p[1] - p[0], p[2] - p[0])
            if np.dot(cr, n[0]) < 0:
                t = t[:, [0, 2, 1]]
            tri.append(t)
    return np.concatenate(pos), np.concatenate(nrm), np.concatenate(uv), np.concatenate(tri)
