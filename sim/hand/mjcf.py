"""MJCF of the simulated hand, generated from the specification.

``python -m sim.hand.mjcf`` rewrites ``models/hand/hand.xml`` (the nominal hand, committed;
a test checks it is up to date); :func:`hand_xml` builds the same for any participant.

Geometry (38 shapes, :attr:`HandSpec.quadric_count`): spheres and the palm's two closing
ellipsoids are native MuJoCo geoms; the truncated cones (:func:`models.hand.kinematics.cone_between`)
and the palm's elliptic cylinder are convex meshes. Tessellation bound: every mesh departs
from its analytic surface by less than :data:`OUTLINE_TOL_M` = 37.5 um, which is 0.1 px for a
surface 0.3 m from a grasp-lab camera (f = 800 px): cone vertices sit on the circle of radius
``r * 2 / (1 + cos(pi/N))`` so the polygon's error is split evenly inside and outside, and
the side count ``N`` is the smallest multiple of 4 meeting the bound; the elliptic section
has its vertices on the ellipse and as many as the bound needs (checked numerically).

Physics. The palm has a free joint and is driven in 6 DOF by a weld to the mocap body
``hand_target``; the 20 joints have position actuators (``act_<joint>``) with their ranges
as control ranges, the stiffness of :data:`ACTUATOR_KP` and the damping of
:data:`JOINT_DAMPING`. Contacts: skin friction 1.3 with
torsional friction (condim 4) and stiff, slightly soft contacts (solref 3 ms, solimp
0.97-0.995 over 0.5 mm) so a light hand can hold an object without sinking into it; neighbouring
fingers' knuckle bodies (the ``*_0`` bodies of index-middle, middle-ring, ring-little)
overlap by design, as knuckles touch, and do not collide with each other. Joint armature
gives the 5 g segments an effective inertia that the 1/960 s step integrates stably.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from models.hand.kinematics import cone_between
from models.transforms import axis_angle_quat, quat_mul
from models.hand.spec import DOF_NAMES, SPEC_PATH, HandSpec, load_spec

from .sensors import sensor_sites

HAND_XML = SPEC_PATH.parent / "hand.xml"
F_GRASP_LAB_PX, Z_MIN_M, OUTLINE_TOL_PX = 800.0, 0.3, 0.1
OUTLINE_TOL_M = OUTLINE_TOL_PX * Z_MIN_M / F_GRASP_LAB_PX
KNUCKLE_NEIGHBOURS = (("index", "middle"), ("middle", "ring"), ("ring", "little"))
#: Position-actuator stiffness per digit, N m / rad. The thumb's is four times a finger's: its
#: flexors and opponens oppose all four fingers together [est]; with equal gains the fingers
#: push a wide object (the 80 mm cup) past the thumb towards the wrist.
ACTUATOR_KP = {"thumb": 2.0, "index": 0.5, "middle": 0.5, "ring": 0.5, "little": 0.5}
#: Joint damping per digit, N m s / rad: about 0.9 of critical for the thumb's stiffer drive
#: (sqrt(kp I) with I ~ 2.5e-4 kg m^2, armature included); at the fingers' 0.01 the thumb rang
#: and its tip once struck 3.8 mm into the cup's 4 mm wall (measured).
JOINT_DAMPING = {"thumb": 0.04, "index": 0.01, "middle": 0.01, "ring": 0.01, "little": 0.01}
JOINT_AXES = {"abduction": "0 0 1", "flexion0": "0 1 0", "flexion1": "0 1 0", "flexion2": "0 1 0"}


def circle_sides(radius: float, tol: float = OUTLINE_TOL_M) -> int:
    """Smallest multiple of 4 sides whose minimax polygon stays within ``tol`` of a circle."""
    n = 8
    while radius * (1 - math.cos(math.pi / n)) / (1 + math.cos(math.pi / n)) > tol:
        n += 4
    return n


def circle_polygon_error(radius: float, n: int) -> float:
    return radius * (1 - math.cos(math.pi / n)) / (1 + math.cos(math.pi / n))


def ellipse_polygon(a: float, b: float, tol: float = OUTLINE_TOL_M) -> tuple[np.ndarray, float]:
    """Vertices (n, 2) on the ellipse x^2/a^2 + y^2/b^2 = 1 at equal parametric steps, with
    n the smallest multiple of 4 whose chords stay within ``tol``; returns (vertices, error)."""
    n = 8
    while True:
        err = ellipse_polygon_error(a, b, n)
        if err <= tol:
            t = 2 * np.pi * np.arange(n) / n
            return np.stack([a * np.cos(t), b * np.sin(t)], 1), err
        n += 4


def ellipse_polygon_error(a: float, b: float, n: int, *, samples: int = 64) -> float:
    """Largest distance from the ellipse to the polygon of ``n`` equal-parameter vertices
    (dense sampling of each arc; the chord is inside the convex ellipse)."""
    t = 2 * np.pi * np.arange(n + 1) / n
    p = np.stack([a * np.cos(t), b * np.sin(t)], 1)
    worst = 0.0
    for i in range(n):
        s = np.linspace(t[i], t[i + 1], samples)
        q = np.stack([a * np.cos(s), b * np.sin(s)], 1)
        d = p[i + 1] - p[i]
        nrm = np.array([d[1], -d[0]]) / np.linalg.norm(d)
        worst = max(worst, float(np.abs((q - p[i]) @ nrm).max()))
    return worst


def _prism(section: np.ndarray, x0: float, x1: float, scale1: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Closed convex mesh along x: ``section`` (n, 2) in (y, z) at x0, scaled by ``scale1``
    at x1. Returns vertices (2n + 2, 3) and outward triangles."""
    n = len(section)
    v0 = np.column_stack([np.full(n, x0), section])
    v1 = np.column_stack([np.full(n, x1), section * scale1])
    verts = np.vstack([v0, v1, [[x0, 0, 0], [x1, 0, 0]]])
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, n + j, j), (i, n + i, n + j)]  # sides
        faces += [(2 * n, j, i), (2 * n + 1, n + i, n + j)]  # caps
    faces = np.array(faces)
    # orient every face outwards (the mesh is convex and contains the axis)
    centre = verts.mean(axis=0)
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - centre) < 0
    faces[inward] = faces[inward][:, ::-1]
    return verts, faces


def cone_mesh(r_a: float, r_b: float, length: float) -> tuple[np.ndarray, np.ndarray, int, float]:
    """Mesh of the truncated cone tangent to the end spheres; returns vertices, faces, the
    side count and the outline error bound in metres."""
    x0, x1, ra, rb = cone_between(r_a, r_b, length)
    n = circle_sides(max(ra, rb))
    k = 2 / (1 + math.cos(math.pi / n))
    t = 2 * np.pi * (np.arange(n) + 0.5) / n
    section = ra * k * np.stack([np.cos(t), np.sin(t)], 1)
    v, f = _prism(section, x0, x1, rb / ra)
    return v, f, n, circle_polygon_error(max(ra, rb), n)


def _fmt(a, digits: int = 17) -> str:
    """Numbers for MJCF; 17 significant digits round-trip float64 exactly, so MuJoCo's
    kinematics and :mod:`models.hand.kinematics` see the same numbers."""
    return " ".join(f"{x:.{digits}g}" for x in np.ravel(a))


def _quat_zx(yaw_deg: float, roll_deg: float) -> np.ndarray:
    """(w, x, y, z) of Rz(yaw) Rx(roll)."""
    return quat_mul(axis_angle_quat([0, 0, 1], math.radians(yaw_deg)), axis_angle_quat([1, 0, 0], math.radians(roll_deg)))


def _rod_inertia(mass: float, length: float, radius: float) -> str:
    ix = 0.5 * mass * radius ** 2
    it = mass * (3 * radius ** 2 + length ** 2) / 12
    return f'<inertial pos="{length / 2:.17g} 0 0" mass="{mass:.17g}" diaginertia="{ix:.17g} {it:.17g} {it:.17g}"/>'


def hand_xml(spec: HandSpec) -> str:
    """The MJCF text of ``spec``'s hand (deterministic: same spec, same bytes)."""
    rgba = _fmt(list(spec.skin_rgb) + [1.0])
    meshes, lines = [], []
    p = spec.palm
    section, palm_err = ellipse_polygon(p.half_width_m, p.half_thickness_m)
    v, f = _prism(section, 0.0, p.length_m)
    meshes.append(f'    <mesh name="palm_cylinder" vertex="{_fmt(v, 9)}" face="{_fmt(f)}"/>')
    errors = {"palm_cylinder": palm_err}
    a, b, c = p.half_width_m, p.half_thickness_m, p.cap_length_m
    palm_inertia = (f'<inertial pos="{p.length_m / 2:.17g} 0 0" mass="{p.mass_kg:.17g}" diaginertia="'
                    f'{p.mass_kg * (a * a + b * b) / 4:.17g} {p.mass_kg * (3 * b * b + p.length_m ** 2) / 12:.17g} '
                    f'{p.mass_kg * (3 * a * a + p.length_m ** 2) / 12:.17g}"/>')
    lines += [
        '    <body name="hand_target" mocap="true"/>',
        '    <body name="palm" childclass="hand">',
        '      <freejoint name="palm_free"/>',
        f'      {palm_inertia}',
        '      <geom name="palm_cylinder" type="mesh" mesh="palm_cylinder"/>',
        f'      <geom name="palm_cap_wrist" type="ellipsoid" size="{c:.17g} {a:.17g} {b:.17g}"/>',
        f'      <geom name="palm_cap_distal" type="ellipsoid" size="{c:.17g} {a:.17g} {b:.17g}" pos="{p.length_m:.17g} 0 0"/>',
        f'      <site name="wrist" pos="{-c:.17g} 0 0"/>',
        f'      <site name="palm_center" pos="{p.length_m / 2:.17g} 0 {-b:.17g}"/>',
    ]
    actuators = []
    seg_mass = spec.digit_mass_kg / 3
    for d in spec.digits:
        L, R = d.lengths_m, d.radii_m
        q = _quat_zx(*d.rest_deg)
        pad = "      "
        for s in range(3):
            name = f"{d.name}_{s}"
            pos = _fmt(d.base_m) if s == 0 else f"{L[s - 1]:.17g} 0 0"
            lines.append(f'{pad}<body name="{name}" pos="{pos}"' + (f' quat="{_fmt(q)}">' if s == 0 else ">"))
            dofs = ("abduction", "flexion0") if s == 0 else (DOF_NAMES[s + 1],)
            for j in dofs:
                lo, hi = d.limits_deg[j]
                jn = f"{d.name}_{j}"
                lines.append(f'{pad}  <joint name="{jn}" axis="{JOINT_AXES[j]}" damping="{JOINT_DAMPING[d.name]:g}" '
                             f'range="{math.radians(lo):.17g} {math.radians(hi):.17g}"/>')
                actuators.append(f'    <position name="act_{jn}" kp="{ACTUATOR_KP[d.name]:g}" joint="{jn}" ctrlrange="{math.radians(lo):.17g} {math.radians(hi):.17g}"/>')
            lines.append(f"{pad}  {_rod_inertia(seg_mass, L[s], R[s])}")
            sphere = ("base", "joint1", "joint2")[s]
            lines.append(f'{pad}  <geom name="{d.name}_{sphere}_sphere" type="sphere" size="{R[s]:.17g}"/>')
            v, f, n, err = cone_mesh(R[s], R[s + 1], L[s])
            mesh = f"{d.name}_cone{s}"
            meshes.append(f'    <mesh name="{mesh}" vertex="{_fmt(v, 9)}" face="{_fmt(f)}"/>')
            errors[mesh] = err
            lines.append(f'{pad}  <geom name="{mesh}" type="mesh" mesh="{mesh}"/>')
            lines.append(f'{pad}  <site name="{d.name}_{sphere}"/>')
            if s == 2:
                lines.append(f'{pad}  <geom name="{d.name}_tip_sphere" type="sphere" size="{R[3]:.17g}" pos="{L[2]:.17g} 0 0"/>')
                lines.append(f'{pad}  <site name="{d.name}_tip" pos="{L[2]:.17g} 0 0"/>')
                # the fingertip's end, where hand-landmark datasets put the tip (a surface point)
                lines.append(f'{pad}  <site name="{d.name}_tip_end" pos="{L[2] + R[3]:.17g} 0 0"/>')
            pad += "  "
        for s in reversed(range(3)):
            pad = pad[:-2]
            lines.append(f"{pad}</body>")
    lines.append("    </body>")
    # the tracker sensors: sites named sensor_NAME inside their bodies
    for name, body, pos in sensor_sites(spec):
        tag = f'<body name="{body}"'
        i = next(k for k, line in enumerate(lines) if tag in line)
        indent = lines[i][: len(lines[i]) - len(lines[i].lstrip())] + "  "
        lines.insert(i + 1, f'{indent}<site name="sensor_{name}" pos="{_fmt(pos)}"/>')
    worst = max(errors.values())
    excludes = [f'    <exclude body1="{a}_0" body2="{b}_0"/>' for a, b in KNUCKLE_NEIGHBOURS]
    header = [
        f"<!-- Generated by `python -m sim.hand.mjcf` from {Path(spec.source).name} ({spec.name}); do not edit.",
        f"     {spec.quadric_count} shapes; largest mesh departure from the analytic surface {worst * 1e6:.1f} um",
        f"     (bound {OUTLINE_TOL_M * 1e6:.1f} um = {OUTLINE_TOL_PX} px at {Z_MIN_M} m, f = {F_GRASP_LAB_PX:g} px). -->",
        f'<mujoco model="hand_{spec.name}">',
        '  <compiler angle="radian" autolimits="true"/>',
        "  <default>",
        '    <default class="hand">',
        '      <joint armature="0.0002" solreflimit="0.0025 1" solimplimit="0.99 0.999 0.001"/>',
        f'      <geom rgba="{rgba}" priority="1" friction="1.3 0.02 0.001" condim="4" solref="0.003 1" solimp="0.97 0.995 0.0005"/>',
        '      <site size="0.002" rgba="0 0 0 0"/>',
        "    </default>",
        "  </default>",
        "  <asset>",
        *meshes,
        "  </asset>",
        "  <worldbody>",
        *lines,
        "  </worldbody>",
        "  <contact>",
        *excludes,
        "  </contact>",
        "  <equality>",
        '    <weld name="palm_drive" body1="palm" body2="hand_target" solref="0.01 1"/>',
        "  </equality>",
        "  <actuator>",
        *actuators,
        "  </actuator>",
        "</mujoco>",
        "",
    ]
    return "\n".join(header)


def write_nominal(path: Path = HAND_XML) -> Path:
    path.write_text(hand_xml(load_spec()))
    return path


if __name__ == "__main__":
    print(write_nominal(Path(sys.argv[1]) if len(sys.argv) > 1 else HAND_XML))
