"""The flexible body model of [FHD09] (GRASP D3 report section 2.1): 16 mass points, 24
springs, a Verlet integrator under gravity and a constraint system, solved in batches.

Points (:data:`POINTS`, the order of :data:`models.humanoid.spec.MASS_SPRING_POINTS`): head,
neck, waist, pelvis, then shoulders, elbows, wrists, hips, knees and ankles (left, right). The
limbs the particle filters estimate are :data:`LIMBS` (three points each).

Springs (:data:`SPRINGS`, 24; the paper's Fig. 1 is not reproduced in the report's text, so
the set is our choice): the eight limb bones and head-neck (stiff), a two-part torso (neck,
shoulders, waist above; waist, pelvis, hips below, every point tied to its neighbours), the
head braced on the shoulders and a soft neck-pelvis spring that keeps the waist "relatively
stiff". A spring is a distance constraint with a stiffness in (0, 1]: each Gauss-Seidel
iteration moves its ends that fraction of the way to the rest length, split by inverse mass
(position-based dynamics; the stiffness is per iteration, so it depends on
:data:`ITERATIONS`). The shoulders' springs are softer than the bones: "a certain amount of
play".

Further constraints (the paper's "angular ranges", self-collision and leg separation), each
a projection applied after the springs in every iteration:

- elbows and knees bend at most 145 and 140 degrees (a minimum shoulder-wrist and hip-ankle
  distance); knees bend backwards only (the ankle stays on the back side of the thigh's line
  in the pelvis frame); elbows have no hinge direction because the model holds no rotation
  about the upper arm (the paper: "the rotations around the arms' axes cannot be derived");
- the thigh swings at most 20 degrees back and the upper arm at most 50 degrees back
  (half-spaces in the pelvis and upper-torso frames, [A65] extension limits);
- self-collision: elbows and wrists stay out of the torso, an elliptic cylinder around the
  neck-pelvis axis (the paper's "anisotropically scaled cylinder"), its half axes the torso
  radius (lateral) and ``depth_ratio`` times it (front-back) plus the limb's radius; and the
  two forearms (elbow to wrist) stay their two radii apart (our addition: the paper names the
  torso alone; a particle of one arm's filter that lays its forearm along the other arm's is
  moved off it, as folded arms are; the true forearms of the wave scene's fold stay 0.16 m
  apart, about twice the two radii, 0.074 m);
- leg separation: each knee and ankle stays on its own side of the pelvis's mid-plane by at
  least ``leg_margin`` (which, as the paper says, makes real leg cross-overs impossible);
- the floor (z = 0 of the world, which the robot knows): no point below it.

Masses: the head's is infinite (it moves only where the head tracker puts it), the torso's
points are heavier than the limbs'. A limb point estimated by a particle filter gets
``m_i = m_base + m_var exp(s sigma_i)`` (s < 0, sigma_i the filter's spread of that point),
so that a confident estimate moves little when the springs pull (:func:`filter_mass`).

Dimensions: the nominal humanoid of ``models/humanoid/humanoid_spec.yaml`` scaled to a body
height, and its radii by a build factor; the tracker estimates the height from its head's
height above the floor and the build from the limbs' edges at the start (the paper: lengths
and diameters "adapted for persons of different stature").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from models.humanoid.spec import MASS_SPRING_POINTS, load_spec

POINTS = MASS_SPRING_POINTS
P = {n: i for i, n in enumerate(POINTS)}
HEAD, NECK, WAIST, PELVIS = P["head"], P["neck"], P["waist"], P["pelvis"]
#: The four extremities the particle filters estimate: (root, middle, end) points.
LIMBS = {"arm_left": (P["shoulder_left"], P["elbow_left"], P["wrist_left"]),
         "arm_right": (P["shoulder_right"], P["elbow_right"], P["wrist_right"]),
         "leg_left": (P["hip_left"], P["knee_left"], P["ankle_left"]),
         "leg_right": (P["hip_right"], P["knee_right"], P["ankle_right"])}
#: The trunk's points (no filter estimates them: they follow the head and the springs).
TRUNK = (P["neck"], P["waist"], P["pelvis"])
#: The cylinders of the cylinder model: name -> (point a, point b); the head's is special
#: (a sphere-capped cylinder along neck -> head, centred on the head point).
CYLINDERS = {"head": (NECK, HEAD), "upper_torso": (NECK, WAIST), "lower_torso": (WAIST, PELVIS)} | {
    f"{seg}_{s}": (P[f"{a}_{s}"], P[f"{b}_{s}"]) for s in ("left", "right")
    for seg, a, b in (("upper_arm", "shoulder", "elbow"), ("forearm", "elbow", "wrist"),
                      ("thigh", "hip", "knee"), ("shank", "knee", "ankle"))}
LIMB_CYLINDERS = {"arm_left": ("upper_arm_left", "forearm_left"), "arm_right": ("upper_arm_right", "forearm_right"),
                  "leg_left": ("thigh_left", "shank_left"), "leg_right": ("thigh_right", "shank_right")}

_BONE, _TORSO, _PLAY, _SOFT = 1.0, 0.8, 0.5, 0.3
#: (point, point, stiffness): 24 springs (module docstring).
SPRINGS = tuple((P[a], P[b], k) for a, b, k in (
    ("head", "neck", _BONE),
    ("shoulder_left", "elbow_left", _BONE), ("elbow_left", "wrist_left", _BONE),
    ("shoulder_right", "elbow_right", _BONE), ("elbow_right", "wrist_right", _BONE),
    ("hip_left", "knee_left", _BONE), ("knee_left", "ankle_left", _BONE),
    ("hip_right", "knee_right", _BONE), ("knee_right", "ankle_right", _BONE),
    ("neck", "shoulder_left", _PLAY), ("neck", "shoulder_right", _PLAY), ("shoulder_left", "shoulder_right", _PLAY),
    ("neck", "waist", _BONE), ("shoulder_left", "waist", _TORSO), ("shoulder_right", "waist", _TORSO),
    ("head", "shoulder_left", _SOFT), ("head", "shoulder_right", _SOFT),
    ("waist", "pelvis", _BONE), ("waist", "hip_left", _TORSO), ("waist", "hip_right", _TORSO),
    ("pelvis", "hip_left", _BONE), ("pelvis", "hip_right", _BONE), ("hip_left", "hip_right", _BONE),
    ("neck", "pelvis", _SOFT)))
#: Gauss-Seidel iterations of the constraint system per solve.
ITERATIONS = 6
GRAVITY = np.array([0.0, 0.0, -9.81])
#: Fraction of a head translation that the rest of the body follows at once ([FHD09]: 80 %).
HEAD_FOLLOW = 0.8
#: Point masses (kg, relative): torso points heavier than the limbs' (module docstring).
TORSO_MASS, LIMB_MASS = 4.0, 1.0
#: The relaxed stance's arms hang this far (degrees) out from the body, in the body's plane (the
#: paper's start pose: arms hanging relaxed, slightly away from the body; the testbed's ``stance``
#: motion holds them 6 degrees out too). With the arms straight down the model laid its arms
#: inside a broad person's: person 3's (build 1.12) forearm filters then bent in over the torso
#: while the colour model learned, and the right wrist stayed 25-30 px off through the first
#: second in every seed, its arm lost in the raise at seed 1; at 6 degrees it is 1-3 px off there
#: (wave scene, ``limb_stereo``, seeds 0-2: person 3 55 -> 45 mm, no limb lost in 15 runs
#: against 1). The arms are pendulums about the shoulders (no spring holds an angle), so the
#: angle is where the model starts, not a rest state the physics keeps.
STANCE_ABDUCTION_DEG = 6.0
#: m_i = m_base + m_var exp(s sigma_i) of a filtered point, sigma in metres.
M_BASE, M_VAR, M_SLOPE = 1.0, 20.0, -1.0 / 0.04


@dataclass(frozen=True)
class BodyModel:
    """The model's dimensions for one body height (module docstring)."""

    height_m: float
    build: float
    stance: np.ndarray  # (16, 3) the relaxed stance in the person frame (x forward, y left, z up, floor z=0)
    rest: np.ndarray  # (24,) spring rest lengths
    stiffness: np.ndarray  # (24,)
    springs: np.ndarray  # (24, 2) int
    radii: dict  # cylinder name -> radius, m
    inv_mass: np.ndarray  # (16,) default inverse masses (0 for the head)
    min_bend: np.ndarray  # (4,) min root-end distance of each limb (elbow 145, knee 140 degrees)
    limb_radius: np.ndarray  # (4,) radius of each limb's distal cylinder (self-collision)
    torso_radius: float
    depth_ratio: float
    leg_margin: float
    #: sin of the backward swing limits (upper arm 50, thigh 20 degrees)
    back_limit: np.ndarray  # (4,)
    #: how far each limb's distal cylinder reaches beyond its end point (LIMBS order): the hand
    #: beyond the wrist, the foot's height below the ankle
    end_extension: np.ndarray  # (4,)

    @property
    def limb_lengths(self) -> np.ndarray:
        """(4, 2) the two bone lengths of each limb (LIMBS order)."""
        s = self.stance
        return np.array([[np.linalg.norm(s[b] - s[a]), np.linalg.norm(s[c] - s[b])] for a, b, c in LIMBS.values()])


def body_model(height_m: float, *, build: float = 1.0, depth_ratio: float = 1.0, spec=None) -> BodyModel:
    """The model scaled to ``height_m`` from the nominal spec, its radii also by ``build``
    (the spec's factor on a person's girth). ``depth_ratio``: the torso's front-back half
    axis over its lateral one in the self-collision cylinder (1: the testbed's round torso
    capsule)."""
    spec = spec or load_spec()
    H = float(height_m)
    h = {k: v * H for k, v in spec.heights_h.items()}
    w = {k: v * H for k, v in spec.widths_h.items()}
    L = {k: v * H for k, v in spec.lengths_h.items()}
    r = {k: v * H * float(build) for k, v in spec.radii_h.items()}
    st = np.zeros((16, 3))
    st[HEAD] = (0, 0, h["head_top"] - L["head"] / 2)
    st[NECK] = (0, 0, h["neck"])
    st[WAIST] = (0, 0, h["waist"])
    st[PELVIS] = (0, 0, h["pelvis"])
    for s, sign in (("left", 1), ("right", -1)):
        y, yh = sign * w["shoulder_half"], sign * w["hip_half"]
        st[P[f"shoulder_{s}"]] = (0, y, h["neck"])
        sa, ca = np.sin(np.radians(STANCE_ABDUCTION_DEG)), np.cos(np.radians(STANCE_ABDUCTION_DEG))
        st[P[f"elbow_{s}"]] = (0, y + sign * sa * L["upper_arm"], h["neck"] - ca * L["upper_arm"])
        st[P[f"wrist_{s}"]] = (0, y + sign * sa * (L["upper_arm"] + L["forearm"]),
                               h["neck"] - ca * (L["upper_arm"] + L["forearm"]))
        st[P[f"hip_{s}"]] = (0, yh, h["pelvis"])
        st[P[f"knee_{s}"]] = (0, yh, h["knee"])
        st[P[f"ankle_{s}"]] = (0, yh, h["ankle"])
    springs = np.array([(a, b) for a, b, _ in SPRINGS], np.int64)
    rest = np.linalg.norm(st[springs[:, 1]] - st[springs[:, 0]], axis=1)
    radii = {"head": r["head"], "upper_torso": r["upper_torso"], "lower_torso": r["lower_torso"]} | {
        f"{seg}_{s}": r[seg] for s in ("left", "right") for seg in ("upper_arm", "forearm", "thigh", "shank")}
    inv_mass = np.full(16, 1.0 / LIMB_MASS)
    inv_mass[[NECK, WAIST, PELVIS, P["shoulder_left"], P["shoulder_right"], P["hip_left"], P["hip_right"]]] = 1 / TORSO_MASS
    inv_mass[HEAD] = 0.0

    def min_dist(l1, l2, bend_deg):  # interior angle 180 - bend
        a = np.radians(180.0 - bend_deg)
        return float(np.sqrt(l1 * l1 + l2 * l2 - 2 * l1 * l2 * np.cos(a)))

    min_bend = np.array([min_dist(L["upper_arm"], L["forearm"], 145)] * 2
                        + [min_dist(h["pelvis"] - h["knee"], h["knee"] - h["ankle"], 140)] * 2)
    return BodyModel(H, float(build), st, rest, np.array([k for _, _, k in SPRINGS]), springs, radii, inv_mass, min_bend,
                     np.array([r["forearm"]] * 2 + [r["shank"]] * 2), r["upper_torso"], float(depth_ratio),
                     0.8 * r["shank"], np.array([np.sin(np.radians(50))] * 2 + [np.sin(np.radians(20))] * 2),
                     np.array([L["hand"]] * 2 + [h["ankle"]] * 2))


#: Height of the head point above the floor, as a fraction of body height (nominal spec: the
#: head's top less half the head's length).
_NOMINAL = load_spec()
HEAD_HEIGHT_H = float(_NOMINAL.heights_h["head_top"] - _NOMINAL.lengths_h["head"] / 2)


def placed_stance(model: BodyModel, head_m, facing_xy) -> np.ndarray:
    """(16, 3) the relaxed stance with its head point at ``head_m`` (world), the person facing
    the horizontal direction ``facing_xy``."""
    f = np.asarray(facing_xy, float)[:2]
    f = f / np.linalg.norm(f)
    R = np.array([[f[0], -f[1], 0], [f[1], f[0], 0], [0, 0, 1.0]])  # person x -> f, y -> left of f
    pts = model.stance @ R.T
    return pts + (np.asarray(head_m, float) - pts[HEAD])


def extended(model: BodyModel, limb: str, pts) -> np.ndarray:
    """Limb points (..., 3, 3) with the end point moved along the distal bone by the limb's
    :attr:`BodyModel.end_extension`: the far end of its cylinder model (the projection and
    the colour model cover the hand and the foot's height; the mass point stays the wrist or
    ankle)."""
    pts = np.array(pts, float)
    ext = model.end_extension[list(LIMBS).index(limb)]
    d = pts[..., 2, :] - pts[..., 1, :]
    pts[..., 2, :] += ext * d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)
    return pts


def extended_state(model: BodyModel, X) -> np.ndarray:
    """A state (16, 3) with every limb's end point extended (:func:`extended`), for the
    cylinder model of the whole body (the occlusion grid)."""
    Y = np.array(X, float)
    for limb, idx in LIMBS.items():
        Y[idx[2]] = extended(model, limb, Y[list(idx)])[2]
    return Y


def filter_mass(sigma_m) -> np.ndarray:
    """The mass of a point that a particle filter estimated with spread ``sigma_m`` (module
    docstring)."""
    return M_BASE + M_VAR * np.exp(M_SLOPE * np.asarray(sigma_m, float))


def solve(model: BodyModel, X, inv_mass, iterations: int = ITERATIONS) -> np.ndarray:
    """Project states ``X`` (N, 16, 3) or (16, 3) onto the constraints (in place, and returned),
    inverse masses ``inv_mass`` (16,) or (N, 16) (0: the point does not move)."""
    X = np.asarray(X, np.float64)
    single = X.ndim == 2
    Xb = X[None] if single else X
    w = np.broadcast_to(np.asarray(inv_mass, np.float64), Xb.shape[:2]).copy()
    _solve_kernel(Xb, w, model.springs, model.rest, model.stiffness, model.min_bend, model.limb_radius,
                  model.torso_radius, model.depth_ratio, model.leg_margin, model.back_limit, int(iterations))
    return Xb[0] if single else Xb


def simulate(model: BodyModel, X, X_prev, inv_mass, dt: float, *, steps: int = 1, damping: float = 0.9,
             iterations: int = ITERATIONS, gravity_scale=None):
    """Verlet steps under gravity, ``x_{t+1} = x_t + damping (x_t - x_{t-1}) + a dt^2`` for the
    points with a finite mass, each followed by :func:`solve`. ``damping`` (1: the paper's
    undamped step) takes out the energy the constraint projections put in, so that the model
    comes to rest. Returns (X, X_prev) after the steps (new arrays)."""
    X, X_prev = np.array(X, float), np.array(X_prev, float)
    w = np.asarray(inv_mass, float)
    free = (w > 0)[..., None]
    g = GRAVITY if gravity_scale is None else np.asarray(gravity_scale, float)[..., None] * GRAVITY
    h = dt / steps
    for _ in range(steps):
        nxt = X + free * (damping * (X - X_prev) + g * h * h)
        X_prev = X
        X = solve(model, nxt, w, iterations)
    return X, X_prev


@njit(cache=True)
def _dist_fix(X, w, n, a, b, target, k, mode):
    """Move points a, b of state n toward |Xb - Xa| = target (mode 0: equal, 1: at least)."""
    wa, wb = w[n, a], w[n, b]
    ws = wa + wb
    if ws <= 0.0:
        return
    dx = X[n, b, 0] - X[n, a, 0]
    dy = X[n, b, 1] - X[n, a, 1]
    dz = X[n, b, 2] - X[n, a, 2]
    d = np.sqrt(dx * dx + dy * dy + dz * dz)
    if d < 1e-9:
        return
    if mode == 1 and d >= target:
        return
    c = k * (d - target) / d / ws
    X[n, a, 0] += wa * c * dx
    X[n, a, 1] += wa * c * dy
    X[n, a, 2] += wa * c * dz
    X[n, b, 0] -= wb * c * dx
    X[n, b, 1] -= wb * c * dy
    X[n, b, 2] -= wb * c * dz


@njit(cache=True)
def _frame(X, n, left, right, top, bottom):
    """Orthonormal (lateral, up, forward) of a body part from its left/right and top/bottom points."""
    lx = X[n, left, 0] - X[n, right, 0]
    ly = X[n, left, 1] - X[n, right, 1]
    lz = X[n, left, 2] - X[n, right, 2]
    ux = X[n, top, 0] - X[n, bottom, 0]
    uy = X[n, top, 1] - X[n, bottom, 1]
    uz = X[n, top, 2] - X[n, bottom, 2]
    ln = np.sqrt(lx * lx + ly * ly + lz * lz) + 1e-12
    lx, ly, lz = lx / ln, ly / ln, lz / ln
    d = ux * lx + uy * ly + uz * lz
    ux, uy, uz = ux - d * lx, uy - d * ly, uz - d * lz
    un = np.sqrt(ux * ux + uy * uy + uz * uz) + 1e-12
    ux, uy, uz = ux / un, uy / un, uz / un
    # forward = lateral x up (person frame: x = y cross z)
    fx = ly * uz - lz * uy
    fy = lz * ux - lx * uz
    fz = lx * uy - ly * ux
    return lx, ly, lz, ux, uy, uz, fx, fy, fz


@njit(cache=True)
def _halfspace(X, w, n, a, b, nx, ny, nz, lo):
    """Keep (Xb - Xa) . n >= lo, moving b (and a by inverse mass)."""
    wa, wb = w[n, a], w[n, b]
    ws = wa + wb
    if ws <= 0.0:
        return
    s = (X[n, b, 0] - X[n, a, 0]) * nx + (X[n, b, 1] - X[n, a, 1]) * ny + (X[n, b, 2] - X[n, a, 2]) * nz
    if s >= lo:
        return
    c = (lo - s) / ws
    X[n, b, 0] += wb * c * nx
    X[n, b, 1] += wb * c * ny
    X[n, b, 2] += wb * c * nz
    X[n, a, 0] -= wa * c * nx
    X[n, a, 1] -= wa * c * ny
    X[n, a, 2] -= wa * c * nz


@njit(cache=True)
def _segments_apart(X, w, n, a0, a1, b0, b1, gap, ux, uy, uz):
    """Keep segments (a0, a1) and (b0, b1) of state n at least ``gap`` apart: their closest
    points (clamped to the segments) are moved apart along the line joining them, each end by
    its inverse mass times its share of the closest point (position-based dynamics); where the
    segments meet, along the normal of both turned to the side of ``u`` (a moves that way), and
    along ``u`` itself where they are also parallel. The callers move both ends of a segment or
    neither (a limb filter's particle, the model's simulation): with one end fixed near the
    closest point the other would take the whole correction over a short lever."""
    dax, day, daz = X[n, a1, 0] - X[n, a0, 0], X[n, a1, 1] - X[n, a0, 1], X[n, a1, 2] - X[n, a0, 2]
    dbx, dby, dbz = X[n, b1, 0] - X[n, b0, 0], X[n, b1, 1] - X[n, b0, 1], X[n, b1, 2] - X[n, b0, 2]
    rx, ry, rz = X[n, a0, 0] - X[n, b0, 0], X[n, a0, 1] - X[n, b0, 1], X[n, a0, 2] - X[n, b0, 2]
    A = dax * dax + day * day + daz * daz
    E = dbx * dbx + dby * dby + dbz * dbz
    F = dbx * rx + dby * ry + dbz * rz
    C = dax * rx + day * ry + daz * rz
    B = dax * dbx + day * dby + daz * dbz
    if A < 1e-12 or E < 1e-12:
        return
    den = A * E - B * B
    s = min(max((B * F - C * E) / den, 0.0), 1.0) if den > 1e-12 else 0.0
    t = (B * s + F) / E
    if t < 0.0:
        t = 0.0
        s = min(max(-C / A, 0.0), 1.0)
    elif t > 1.0:
        t = 1.0
        s = min(max((B - C) / A, 0.0), 1.0)
    px = X[n, a0, 0] + s * dax - X[n, b0, 0] - t * dbx
    py = X[n, a0, 1] + s * day - X[n, b0, 1] - t * dby
    pz = X[n, a0, 2] + s * daz - X[n, b0, 2] - t * dbz
    d = np.sqrt(px * px + py * py + pz * pz)
    if d >= gap:
        return
    if d < 1e-9:  # they meet: apart along the normal of both, the side of ``u``
        px, py, pz = day * dbz - daz * dby, daz * dbx - dax * dbz, dax * dby - day * dbx
        d = np.sqrt(px * px + py * py + pz * pz)
        if d < 1e-9 * np.sqrt(A * E):  # parallel as well: along u
            px, py, pz, d = ux, uy, uz, 1.0
        elif px * ux + py * uy + pz * uz < 0.0:
            px, py, pz = -px, -py, -pz
        lam_d = gap
    else:
        lam_d = gap - d
    nx, ny, nz = px / d, py / d, pz / d
    ca0, ca1, cb0, cb1 = w[n, a0] * (1 - s), w[n, a1] * s, w[n, b0] * (1 - t), w[n, b1] * t
    den = ca0 * (1 - s) + ca1 * s + cb0 * (1 - t) + cb1 * t
    if den <= 0.0:
        return
    lam = lam_d / den
    for q, c in ((a0, ca0), (a1, ca1), (b0, -cb0), (b1, -cb1)):
        X[n, q, 0] += c * lam * nx
        X[n, q, 1] += c * lam * ny
        X[n, q, 2] += c * lam * nz


@njit(cache=True)
def _solve_kernel(X, w, springs, rest, stiff, min_bend, limb_radius, torso_r, depth_ratio, leg_margin, back_limit,
                  iterations):
    N = X.shape[0]
    # limb (root, middle, end) in LIMBS order
    roots = (4, 5, 10, 11)
    mids = (6, 7, 12, 13)
    ends = (8, 9, 14, 15)
    for n in range(N):
        for _ in range(iterations):
            for s in range(springs.shape[0]):
                _dist_fix(X, w, n, springs[s, 0], springs[s, 1], rest[s], stiff[s], 0)
            for k in range(4):
                _dist_fix(X, w, n, roots[k], ends[k], min_bend[k], 1.0, 1)
            # upper torso frame: shoulders, neck over waist; pelvis frame: hips, waist over pelvis
            tlx, tly, tlz, tux, tuy, tuz, tfx, tfy, tfz = _frame(X, n, 4, 5, 1, 2)
            plx, ply, plz, pux, puy, puz, pfx, pfy, pfz = _frame(X, n, 10, 11, 2, 3)
            for k in range(4):
                a, b, c = roots[k], mids[k], ends[k]
                L = np.sqrt((X[n, b, 0] - X[n, a, 0]) ** 2 + (X[n, b, 1] - X[n, a, 1]) ** 2
                            + (X[n, b, 2] - X[n, a, 2]) ** 2)
                if k < 2:
                    _halfspace(X, w, n, a, b, tfx, tfy, tfz, -back_limit[k] * L)
                else:
                    _halfspace(X, w, n, a, b, pfx, pfy, pfz, -back_limit[k] * L)
                    # the knee bends backwards: (ankle - knee) . (thigh_dir x lateral) <= 0
                    tx = X[n, b, 0] - X[n, a, 0]
                    ty = X[n, b, 1] - X[n, a, 1]
                    tz = X[n, b, 2] - X[n, a, 2]
                    tn = np.sqrt(tx * tx + ty * ty + tz * tz) + 1e-12
                    tx, ty, tz = tx / tn, ty / tn, tz / tn
                    qx = ty * plz - tz * ply
                    qy = tz * plx - tx * plz
                    qz = tx * ply - ty * plx
                    qn = np.sqrt(qx * qx + qy * qy + qz * qz) + 1e-12
                    _halfspace(X, w, n, b, c, -qx / qn, -qy / qn, -qz / qn, 0.0)
                    # leg separation: own side of the pelvis mid-plane (normal: lateral, to the left)
                    sign = 1.0 if k == 2 else -1.0
                    for q in (b, c):
                        _halfspace(X, w, n, 3, q, sign * plx, sign * ply, sign * plz, leg_margin)
            # self-collision of elbows and wrists with the torso's elliptic cylinder (neck-pelvis axis)
            ax0, ay0, az0 = X[n, 1, 0], X[n, 1, 1], X[n, 1, 2]
            dx, dy, dz = X[n, 3, 0] - ax0, X[n, 3, 1] - ay0, X[n, 3, 2] - az0
            dd = dx * dx + dy * dy + dz * dz + 1e-12
            for q, lr in ((6, limb_radius[0]), (8, limb_radius[0]), (7, limb_radius[1]), (9, limb_radius[1])):
                if w[n, q] <= 0.0:
                    continue
                t = ((X[n, q, 0] - ax0) * dx + (X[n, q, 1] - ay0) * dy + (X[n, q, 2] - az0) * dz) / dd
                if t <= 0.0 or t >= 1.0:
                    continue
                ox = X[n, q, 0] - (ax0 + t * dx)
                oy = X[n, q, 1] - (ay0 + t * dy)
                oz = X[n, q, 2] - (az0 + t * dz)
                el = ox * tlx + oy * tly + oz * tlz
                ef = ox * tfx + oy * tfy + oz * tfz
                ra = torso_r + lr
                rb = depth_ratio * torso_r + lr
                rho = np.sqrt((el / ra) ** 2 + (ef / rb) ** 2)
                if rho >= 1.0:
                    continue
                if rho < 1e-6:  # on the axis: push sideways
                    el, ef, rho = ra * 1e-3, 0.0, 1e-3
                scale = 1.0 / rho - 1.0
                X[n, q, 0] += scale * (el * tlx + ef * tfx)
                X[n, q, 1] += scale * (el * tly + ef * tfy)
                X[n, q, 2] += scale * (el * tlz + ef * tfz)
            # the two forearms (elbow-wrist segments) keep their radii apart; a pair that meets is
            # pushed apart along the normal of both, the left forearm to the torso's left side
            _segments_apart(X, w, n, 6, 8, 7, 9, limb_radius[0] + limb_radius[1], tlx, tly, tlz)
            for q in range(16):  # the floor
                if w[n, q] > 0.0 and X[n, q, 2] < 0.0:
                    X[n, q, 2] = 0.0
