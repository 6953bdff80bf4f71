"""The tracker's hand: truncated quadrics placed by the 26-DOF kinematics (section 3.1.1.3).

Built from ``models/hand/hand_spec.yaml`` (:mod:`models.hand.spec`), the same numbers the
simulated MuJoCo hand is generated from. 38 primitives (the report's figure shows 35 and
lists none), each fixed in one of the 16 bodies of :data:`models.hand.kinematics.BODY_NAMES`:

- palm: an elliptic cylinder along x (semi-axes ``half_width`` in y, ``half_thickness`` in
  z), truncated to ``0 <= x <= length`` (3.7-3.8 turned onto x, then 3.13), closed by two
  ellipsoids (semi-axes ``cap_length``, ``half_width``, ``half_thickness``) centred on its
  end planes;
- per digit: the base sphere and a truncated cone in segment 0, the joint-1 sphere and a
  cone in segment 1, the joint-2 sphere, a cone and the tip sphere in segment 2. Each cone
  is tangent to the spheres at its ends (3.31-3.33, :func:`cone_between`) and truncated
  where it touches them.

**Forearm** (``QuadricHand(forearm_m=...)``, off by default): not in the report's model, whose
hand ends at the wrist. A tracker that sees a bare forearm (the realistic hand of the testbed
renders one in skin colour, 15 cm of it) is otherwise pulled along it by the silhouette and its
edges. With ``forearm_m > 0`` the palm's body gets two more primitives
(:func:`forearm_primitives`): an elliptic cylinder from the wrist end of the palm ``forearm_m``
back along -x, of section :data:`FOREARM_SECTION` times the palm's, and an ellipsoid closing
its far end. They are rigid with the palm: the wrist's own joint is not modelled (the testbed's
hands have none either), so they add no degree of freedom.

Choices the report leaves open. Spheres and the palm's ellipsoids are kept whole, not
truncated: the parts a truncation would remove lie inside the neighbouring cone or
cylinder, so the solid (and its outline after the occlusion test, which hides them) is the
same, and whole spheres have closed outlines. Sampling: every primitive has a fixed number
of outline samples (so poses can be stacked), spaced :data:`SPACING_M` along its contour
generator (2 mm; 1 mm on the distal segments and tips, "denser at the fingertips"); a
cone or cylinder contributes two generator lines of ``ceil(length / spacing) + 1`` samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..geometry import quadric as qd
from models.hand.kinematics import BODY_NAMES, cone_between, forward_kinematics
from models.hand.spec import HandSpec, load_spec

SPACING_M = 0.002
TIP_SPACING_M = 0.001
#: the forearm's section, times the palm's (half width, half thickness): a wrist about three
#: quarters of the hand's breadth and a little deeper than the palm is thick
FOREARM_SECTION = (0.77, 1.1)

# rotation taking the report's y-aligned cone/cylinder (3.5-3.8) onto the x axis
_Y_TO_X = np.array([[0.0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


@dataclass(frozen=True)
class Primitive:
    """One truncated quadric of the hand, in its body's frame."""

    name: str
    body: int  # index into BODY_NAMES
    kind: str  # sphere, ellipsoid, cone or cylinder
    Q: np.ndarray  # (4, 4), negative inside
    planes: np.ndarray | None  # (2, 4) the truncating slab (cones, cylinder), normals inwards
    samples: int  # outline samples: around an ellipse, or along each of two lines
    centre_m: np.ndarray  # (3,) centre of a sphere bounding the primitive
    bound_m: float  # its radius
    axis_m: np.ndarray | None  # (2, 3) axis ends of a cone or cylinder (at the truncation)
    curvature_radius_m: float = 0.0  # largest radius of curvature across its outline (flattest side)
    rim_radii_m: np.ndarray | None = None  # (2, 2) cones, cylinder: (y, z) semi-axes of the rims at the axis ends


def _along_x(Q_y, x_shift):
    H = np.eye(4)
    H[0, 3] = x_shift
    return qd.transform(Q_y, H @ _Y_TO_X)


def _sphere(name, body, r, centre, spacing):
    c = np.asarray(centre, float)
    H = np.eye(4)
    H[:3, 3] = c
    return Primitive(name, body, "sphere", qd.transform(qd.sphere(r), H), None,
                     max(12, math.ceil(2 * math.pi * r / spacing)), c, r, None, r)


def _cone(name, body, r_a, r_b, length, spacing):
    x0, x1, ra, rb = cone_between(r_a, r_b, length)
    planes = qd.slab(0, x0, x1)
    if abs(ra - rb) < 1e-9 * max(ra, rb):
        Q, kind = _along_x(qd.cylinder_y(ra, ra), 0.0), "cylinder"
    else:
        k = (rb - ra) / (x1 - x0)  # radius grows by k per metre along x
        apex = x0 - ra / k
        Q, kind = _along_x(qd.cone_y(1.0, 1.0 / abs(k), 1.0), apex), "cone"
    half = (x1 - x0) / 2
    return Primitive(name, body, kind, Q, planes, math.ceil((x1 - x0) / spacing) + 1, np.array([x0 + half, 0, 0]),
                     math.hypot(half, max(ra, rb)), np.array([[x0, 0, 0], [x1, 0, 0]]), max(ra, rb),
                     np.array([[ra, ra], [rb, rb]]))


def _elliptic_cylinder(name, ry, rz, x0, x1, spacing=SPACING_M):
    """An elliptic cylinder along x (semi-axes ``ry`` in y, ``rz`` in z) truncated to ``x0 <= x <= x1``."""
    return Primitive(name, 0, "cylinder", _along_x(qd.cylinder_y(ry, rz), 0.0), qd.slab(0, x0, x1),
                     math.ceil((x1 - x0) / spacing) + 1, np.array([(x0 + x1) / 2, 0, 0]), math.hypot((x1 - x0) / 2, ry),
                     np.array([[x0, 0, 0], [x1, 0, 0]]), max(ry, rz) ** 2 / min(ry, rz), np.array([[ry, rz], [ry, rz]]))


def _palm_ellipsoid(name, rx, ry, rz, x, spacing=SPACING_M):
    H = np.eye(4)
    H[0, 3] = x
    return Primitive(name, 0, "ellipsoid", qd.transform(qd.ellipsoid(rx, ry, rz), H), None,
                     max(16, math.ceil(2 * math.pi * ry / spacing)), np.array([x, 0, 0]), max(rx, ry, rz), None,
                     max(rx, ry, rz) ** 2 / min(rx, ry, rz))


def forearm_primitives(spec: HandSpec, length_m: float, spacing_m: float = SPACING_M) -> tuple[Primitive, ...]:
    """The optional forearm (:class:`QuadricHand` ``forearm_m``): an elliptic cylinder in the
    palm's body from the wrist end of the palm (x = 0) back to ``x = -length_m``, semi-axes
    :data:`FOREARM_SECTION` times the palm's (half width, half thickness), closed at its far
    end by an ellipsoid of the same section (x semi-axis the section's width); outline samples
    every ``spacing_m`` (:class:`QuadricHand` ``forearm_spacing_m``)."""
    ry, rz = FOREARM_SECTION[0] * spec.palm.half_width_m, FOREARM_SECTION[1] * spec.palm.half_thickness_m
    return (_elliptic_cylinder("forearm_cylinder", ry, rz, -length_m, 0.0, spacing_m),
            _palm_ellipsoid("forearm_cap", ry, ry, rz, -length_m, spacing_m))


def checked_forearm(tracker: str, forearm_m: float) -> float:
    """A hand tracker's ``forearm_m`` parameter as a float, or a ValueError naming the tracker:
    0 (none) to 0.5 m."""
    if not 0.0 <= forearm_m <= 0.5:
        raise ValueError(f"{tracker}: forearm_m must be in [0, 0.5] m (0: no forearm), got {forearm_m}")
    return float(forearm_m)


def build_primitives(spec: HandSpec, forearm_m: float = 0.0, forearm_spacing_m: float = SPACING_M) -> tuple[Primitive, ...]:
    """The 38 primitives of ``spec``'s hand (module docstring), palm first; with ``forearm_m >
    0`` the forearm's two after them (:func:`forearm_primitives`)."""
    p = spec.palm
    a, b, c, L = p.half_width_m, p.half_thickness_m, p.cap_length_m, p.length_m
    prims = [_elliptic_cylinder("palm_cylinder", a, b, 0.0, L)]
    for name, x in (("palm_cap_wrist", 0.0), ("palm_cap_distal", L)):
        prims.append(_palm_ellipsoid(name, c, a, b, x))
    for k, d in enumerate(spec.digits):
        R, Ls = d.radii_m, d.lengths_m
        for s in range(3):
            body = 1 + 3 * k + s
            spacing = TIP_SPACING_M if s == 2 else SPACING_M
            sphere_name = ("base", "joint1", "joint2")[s]
            prims.append(_sphere(f"{d.name}_{sphere_name}_sphere", body, R[s], (0, 0, 0), spacing))
            prims.append(_cone(f"{d.name}_cone{s}", body, R[s], R[s + 1], Ls[s], spacing))
        prims.append(_sphere(f"{d.name}_tip_sphere", 3 + 3 * k, R[3], (Ls[2], 0, 0), TIP_SPACING_M))
    assert len(prims) == spec.quadric_count
    if forearm_m < 0:
        raise ValueError(f"hand model: forearm_m must be >= 0 (0: no forearm), got {forearm_m}")
    if forearm_m > 0:
        if not forearm_spacing_m > 0:
            raise ValueError(f"hand model: forearm_spacing_m must be > 0, got {forearm_spacing_m}")
        prims.extend(forearm_primitives(spec, forearm_m, forearm_spacing_m))
    return tuple(prims)


class QuadricHand:
    """The hand model: primitives of a spec (the nominal one by default) and their poses.

    ``pose(angles_rad, world_from_hand)`` gives every primitive's quadric, slab and bounding
    sphere in the world for one pose or a stack of poses (26 DOF: the 20 joint angles of
    :data:`models.hand.spec.JOINT_NAMES` and the palm's 4x4 pose)."""

    def __init__(self, spec: HandSpec | None = None, forearm_m: float = 0.0, forearm_spacing_m: float = SPACING_M):
        self.spec = spec or load_spec()
        self.forearm_m, self.forearm_spacing_m = float(forearm_m), float(forearm_spacing_m)
        self.primitives = build_primitives(self.spec, self.forearm_m, self.forearm_spacing_m)
        self.names = tuple(pr.name for pr in self.primitives)
        self.body_of = np.array([pr.body for pr in self.primitives])
        self._Q = np.stack([pr.Q for pr in self.primitives])
        big = np.array([[1.0, 0, 0, 1e3], [-1.0, 0, 0, 1e3]])  # a slab that cuts nothing
        self._planes = np.stack([pr.planes if pr.planes is not None else big for pr in self.primitives])
        self._centre = np.stack([np.append(pr.centre_m, 1.0) for pr in self.primitives])
        self.bound_m = np.array([pr.bound_m for pr in self.primitives])
        self.ellipsoidal = np.array([pr.kind in ("sphere", "ellipsoid") for pr in self.primitives])
        #: the occlusion test's groups: 0 the palm, 1 + k digit k (its bodies 1 + 3k .. 3 + 3k)
        self.groups = np.where(self.body_of == 0, 0, 1 + (self.body_of - 1) // 3)

    def with_spec(self, spec: HandSpec) -> "QuadricHand":
        """The same model (its forearm included) built on another spec (a calibrated shape)."""
        return QuadricHand(spec, forearm_m=self.forearm_m, forearm_spacing_m=self.forearm_spacing_m)

    def body_poses(self, angles_rad, world_from_hand=None) -> np.ndarray:
        """(N, 16, 4, 4) world_from_body (eq. 3.14, :func:`forward_kinematics`)."""
        q = np.asarray(angles_rad, float).reshape(-1, 20)
        W = None if world_from_hand is None else np.asarray(world_from_hand, float)
        if W is not None and W.ndim == 2:
            W = np.broadcast_to(W, (len(q), 4, 4))
        return forward_kinematics(self.spec, q, W)["bodies"].reshape(len(q), len(BODY_NAMES), 4, 4)

    def placed(self, frame_from_body) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Quadrics (N, M, 4, 4), slabs (N, M, 2, 4) and bounding-sphere centres (N, M, 3) in
        the frame that ``frame_from_body`` (N, 16, 4, 4, rigid) maps the bodies into
        (:func:`trackers.geometry.quadric.transform` and ``transform_planes`` with the rigid
        inverse written out)."""
        F = np.ascontiguousarray(frame_from_body, float)
        return _place(F, self.body_of.astype(np.int64), self._Q, self._planes, self._centre)


@njit(cache=True)
def _place(F, body_of, Q0, planes0, centre0):
    """:meth:`QuadricHand.placed` compiled: per pose and primitive, with ``Hi`` the inverse of
    its body's rigid ``F`` (written out, ``[R^T, -R^T t]``), ``Q = Hi^T Q0 Hi`` (3.13), the
    slab's planes ``pi Hi`` and the bounding sphere's centre ``F c``."""
    N, M = F.shape[0], body_of.shape[0]
    Q = np.empty((N, M, 4, 4))
    planes = np.empty((N, M, 2, 4))
    centre = np.empty((N, M, 3))
    Hi = np.zeros((4, 4))
    Hi[3, 3] = 1.0
    tmp = np.empty((4, 4))
    for n in range(N):
        for m in range(M):
            b = body_of[m]
            for r in range(3):
                for c in range(3):
                    Hi[r, c] = F[n, b, c, r]
                Hi[r, 3] = -(F[n, b, 0, r] * F[n, b, 0, 3] + F[n, b, 1, r] * F[n, b, 1, 3] + F[n, b, 2, r] * F[n, b, 2, 3])
            q0 = Q0[m]
            for r in range(4):  # tmp = Q0 Hi
                for c in range(4):
                    tmp[r, c] = q0[r, 0] * Hi[0, c] + q0[r, 1] * Hi[1, c] + q0[r, 2] * Hi[2, c] + q0[r, 3] * Hi[3, c]
            for r in range(4):  # Q = Hi^T tmp
                for c in range(4):
                    Q[n, m, r, c] = Hi[0, r] * tmp[0, c] + Hi[1, r] * tmp[1, c] + Hi[2, r] * tmp[2, c] + Hi[3, r] * tmp[3, c]
            for k in range(2):
                for c in range(4):
                    planes[n, m, k, c] = (planes0[m, k, 0] * Hi[0, c] + planes0[m, k, 1] * Hi[1, c]
                                          + planes0[m, k, 2] * Hi[2, c] + planes0[m, k, 3] * Hi[3, c])
            for r in range(3):
                centre[n, m, r] = (F[n, b, r, 0] * centre0[m, 0] + F[n, b, r, 1] * centre0[m, 1]
                                   + F[n, b, r, 2] * centre0[m, 2] + F[n, b, r, 3] * centre0[m, 3])
    return Q, planes, centre
