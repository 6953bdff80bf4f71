"""MJCF of one person's humanoid, generated from the specification (:func:`humanoid_xml`).

Bodies: ``pelvis`` (free root joint ``root``) > ``upper_torso`` > ``head``; ``upper_arm_S`` >
``forearm_S`` > ``hand_S`` on the upper torso and ``thigh_S`` > ``shank_S`` > ``foot_S`` on the
pelvis, for S in left, right. Every joint is a hinge named as in
:data:`models.humanoid.spec.JOINT_NAMES`, its axis chosen so that positive angles mean the same
movement on both sides (flexion, away from the mid-line, outward rotation; for the trunk:
bending forward, leaning and turning to the left); the angles are applied outermost first
in the order of :data:`models.humanoid.spec.JOINT_DOFS` (so a shoulder flexed by 90 degrees
turns its abduction into a horizontal swing).

Shape: one capsule per segment (neck and head, two torso parts, two per limb; the
cylinder model of the ICRA paper is their cylindrical parts, :data:`models.humanoid.spec.CYLINDERS`), boxes for
hands and feet. The person is played kinematically: its geoms take no part in contacts
(``contype`` 0) and gravity is compensated, so between the poses the motion sets, nothing
moves it.

Sites: the 16 points of the paper's mass-spring model (:data:`models.humanoid.spec.MASS_SPRING_POINTS`: head,
neck, waist and pelvis on the trunk; shoulders, elbows, wrists, hips, knees and ankles),
``face_center`` (front of the head at its middle height), ``hand_center_S`` and the two ends
of every cylinder (``cyl_NAME_0``/``_1``).
"""

from __future__ import annotations

import numpy as np

from models.humanoid.spec import SIDES, Body


# hinge axes per joint DOF and side (+1: the left side's axis, mirrored for the right where marked)
_AXES = {
    ("waist", "flexion"): (0, 1, 0), ("waist", "lateral"): (-1, 0, 0), ("waist", "twist"): (0, 0, 1),
    ("neck", "flexion"): (0, 1, 0), ("neck", "lateral"): (-1, 0, 0), ("neck", "twist"): (0, 0, 1),
    ("shoulder", "flexion"): (0, -1, 0), ("shoulder", "abduction"): (1, 0, 0), ("shoulder", "rotation"): (0, 0, 1),
    ("elbow", "flexion"): (0, -1, 0),
    ("wrist", "flexion"): (-1, 0, 0), ("wrist", "deviation"): (0, -1, 0),
    ("hip", "flexion"): (0, -1, 0), ("hip", "abduction"): (1, 0, 0), ("hip", "rotation"): (0, 0, 1),
    ("knee", "flexion"): (0, 1, 0),
    ("ankle", "flexion"): (0, 1, 0), ("ankle", "inversion"): (-1, 0, 0),
}
_MIRROR_X = {"shoulder", "hip", "wrist", "ankle"}  # joints whose x axis flips on the right side
_MIRROR_Z = {"shoulder", "hip"}


def _axis(joint: str, dof: str, side: str | None) -> str:
    a = np.array(_AXES[(joint, dof)], float)
    if side == "right":
        if joint in _MIRROR_X:
            a[0] = -a[0]
        if joint in _MIRROR_Z:
            a[2] = -a[2]
    return " ".join(f"{v:g}" for v in a)


#: Hair colour per person [est]: dark brown, black, fair, brown, black.
HAIR_RGB = {1: (0.20, 0.13, 0.08), 2: (0.06, 0.05, 0.05), 3: (0.62, 0.48, 0.30), 4: (0.33, 0.21, 0.12),
            5: (0.05, 0.04, 0.04)}


def face_geoms(r: float, zc: float, z_top: float, person: int) -> list[str]:
    """A face on the head capsule (radius ``r``, its middle at height ``zc`` and the centre of its
    top hemisphere at ``z_top``, head frame: x forward, y left, z up): eyes (white, iris, pupil),
    eyebrows, a nose and ears in the skin material, lips, and hair over the top and the back
    of the head (a sphere a little larger than the head's top, set back so that it stays off the
    face). Visual only (no contact, no mass). The hair is the part ``hair``, not skin; the
    other features belong to the head (the face's skin region keeps its outline)."""
    hair = _f(*HAIR_RGB.get(person, HAIR_RGB[1]), 1)
    out = []
    for side, y in (("left", 0.32 * r), ("right", -0.32 * r)):
        x, z = 0.93 * r, zc + 0.16 * r
        out.append(f'<geom name="eye_{side}" type="sphere" size="{0.14 * r:.9g}" pos="{_f(x - 0.10 * r, y, z)}" '
                   f'rgba="0.93 0.92 0.90 1" mass="0"/>')
        out.append(f'<geom name="iris_{side}" type="sphere" size="{0.075 * r:.9g}" pos="{_f(x - 0.005 * r, y, z)}" '
                   f'rgba="0.25 0.17 0.10 1" mass="0"/>')
        out.append(f'<geom name="pupil_{side}" type="sphere" size="{0.04 * r:.9g}" pos="{_f(x + 0.035 * r, y, z)}" '
                   f'rgba="0.02 0.02 0.02 1" mass="0"/>')
        out.append(f'<geom name="brow_{side}" type="capsule" size="{0.035 * r:.9g}" '
                   f'fromto="{_f(0.9 * r, y - 0.13 * r, z + 0.24 * r, 0.9 * r, y + 0.13 * r, z + 0.26 * r)}" '
                   f'rgba="{hair}" mass="0"/>')
        out.append(f'<geom name="ear_{side}" type="ellipsoid" size="{_f(0.12 * r, 0.09 * r, 0.30 * r)}" '
                   f'pos="{_f(0.0, np.sign(y) * 0.97 * r, zc)}" material="skin" mass="0"/>')
    out.append(f'<geom name="nose" type="ellipsoid" size="{_f(0.16 * r, 0.12 * r, 0.24 * r)}" '
               f'pos="{_f(0.98 * r, 0.0, zc - 0.05 * r)}" material="skin" mass="0"/>')
    out.append(f'<geom name="lips" type="ellipsoid" size="{_f(0.08 * r, 0.28 * r, 0.075 * r)}" '
               f'pos="{_f(0.93 * r, 0.0, zc - 0.55 * r)}" rgba="0.62 0.30 0.28 1" mass="0"/>')
    out.append(f'<geom name="hair" type="sphere" size="{1.07 * r:.9g}" pos="{_f(-0.2 * r, 0.0, z_top + 0.12 * r)}" '
               f'rgba="{hair}" mass="0"/>')
    return out


def _f(*v) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def capsule_segments(body: Body) -> dict:
    """Cylinder name -> (end 0, end 1, radius) of its capsule's axis segment, in the frame of
    the body that holds it (see :data:`models.humanoid.spec.CYLINDERS`)."""
    h, L, r = body.heights_m, body.lengths_m, body.radii_m
    chin = h["head_top"] - L["head"]
    out = {
        "lower_torso": ((0, 0, 0), (0, 0, h["waist"] - h["pelvis"]), r["lower_torso"]),
        # starts above the waist (the lower torso fills the waist) so that it clears the thighs
        "upper_torso": ((0, 0, 0.6 * r["upper_torso"]), (0, 0, h["neck"] - h["waist"] - 0.75 * r["upper_torso"]),
                        r["upper_torso"]),
        "head": ((0, 0, chin - h["neck"] + r["head"]), (0, 0, h["head_top"] - h["neck"] - r["head"]), r["head"]),
    }
    for s in SIDES:
        out[f"upper_arm_{s}"] = ((0, 0, 0), (0, 0, -L["upper_arm"]), r["upper_arm"])
        out[f"forearm_{s}"] = ((0, 0, 0), (0, 0, -L["forearm"]), r["forearm"])
        out[f"thigh_{s}"] = ((0, 0, 0), (0, 0, -(h["pelvis"] - h["knee"])), r["thigh"])
        out[f"shank_{s}"] = ((0, 0, 0), (0, 0, -(h["knee"] - h["ankle"])), r["shank"])
    return out


def humanoid_xml(body: Body) -> str:
    """The MJCF text of ``body``'s humanoid (deterministic)."""
    h, w, L, r, bx = body.heights_m, body.widths_m, body.lengths_m, body.radii_m, body.box_m
    look = body.look
    seg = capsule_segments(body)
    skin_forearm = look.sleeves == "short"
    mass = body.mass_kg
    lines: list[str] = []

    def joints(pad, joint, side=None):
        name = joint if side is None else f"{side}_{joint}"
        for dof, (lo, hi) in body.spec.limits_deg[joint].items():
            lines.append(f'{pad}<joint name="{name}_{dof}" type="hinge" axis="{_axis(joint, dof, side)}" '
                         f'range="{np.radians(lo):.9g} {np.radians(hi):.9g}"/>')

    def capsule(pad, cyl, material, *, frac):
        a, b, rad = seg[cyl]
        lines.append(f'{pad}<geom name="{cyl}" type="capsule" fromto="{_f(*a, *b)}" size="{rad:.9g}" '
                     f'material="{material}" mass="{mass * frac:.9g}"/>')
        lines.append(f'{pad}<site name="cyl_{cyl}_0" pos="{_f(*a)}"/>')
        lines.append(f'{pad}<site name="cyl_{cyl}_1" pos="{_f(*b)}"/>')

    # Dempster-like mass fractions [est]: trunk 0.50, head 0.08, arm 0.05 (+ hand 0.006), leg 0.16 (+ foot 0.015)
    lines.append(f'    <body name="pelvis" pos="0 0 {h["pelvis"]:.9g}" gravcomp="1">')
    lines.append('      <freejoint name="root"/>')
    capsule("      ", "lower_torso", "top", frac=0.22)
    lines.append('      <site name="pelvis"/>')
    lines.append(f'      <body name="upper_torso" pos="0 0 {h["waist"] - h["pelvis"]:.9g}" gravcomp="1">')
    joints("        ", "waist")
    capsule("        ", "upper_torso", "top", frac=0.28)
    lines.append('        <site name="waist"/>')
    z_neck = h["neck"] - h["waist"]
    lines.append(f'        <site name="neck" pos="0 0 {z_neck:.9g}"/>')
    lines.append(f'        <body name="head" pos="0 0 {z_neck:.9g}" gravcomp="1">')
    joints("          ", "neck")
    chin = h["head_top"] - L["head"] - h["neck"]
    lines.append(f'          <geom name="neck" type="capsule" fromto="0 0 0 0 0 {chin:.9g}" size="{r["neck"]:.9g}" '
                 f'material="skin" mass="{mass * 0.01:.9g}"/>')
    capsule("          ", "head", "skin", frac=0.07)
    zc = (seg["head"][0][2] + seg["head"][1][2]) / 2
    lines.append(f'          <site name="head" pos="0 0 {zc:.9g}"/>')
    lines.append(f'          <site name="face_center" pos="{r["head"]:.9g} 0 {zc:.9g}"/>')
    lines += [f"          {g}" for g in face_geoms(r["head"], zc, seg["head"][1][2], body.person)]
    lines.append("        </body>")
    def limb(pad, s, pos, *, chain, end):
        """A three-body limb: ``chain`` is (body, joint, material, mass fraction, site,
        offset of the next body) for its two capsule segments; ``end`` is (body, joint, box
        geom position, box half extents, material, mass fraction, extra sites)."""
        lines.append(f'{pad}<body name="{chain[0][0]}_{s}" pos="{_f(*pos)}" gravcomp="1">')
        prev = pos
        for k, (seg_name, joint, material, frac, site, nxt) in enumerate(chain):
            p = pad + "  " * (k + 1)
            if k:
                lines.append(f'{pad + "  " * k}<body name="{seg_name}_{s}" pos="{_f(*prev)}" gravcomp="1">')
            joints(p, joint, s)
            capsule(p, f"{seg_name}_{s}", material, frac=frac)
            lines.append(f'{p}<site name="{site}_{s}"/>')
            prev = nxt
        body_name, joint, gpos, half, material, frac, sites = end
        p = pad + "  " * 3
        lines.append(f'{pad + "  " * 2}<body name="{body_name}_{s}" pos="{_f(*prev)}" gravcomp="1">')
        joints(p, joint, s)
        lines.append(f'{p}<geom name="{body_name}_{s}" type="box" pos="{_f(*gpos)}" size="{_f(*half)}" '
                     f'material="{material}" mass="{mass * frac:.9g}"/>')
        lines.extend(f'{p}<site name="{n}_{s}"' + (f' pos="{_f(*sp)}"/>' if sp is not None else "/>") for n, sp in sites)
        lines.extend([f"{pad}    </body>", f"{pad}  </body>", f"{pad}</body>"])

    hl, hb, ht = bx["hand"]
    for s in SIDES:
        y = w["shoulder_half"] * (1 if s == "left" else -1)
        limb("        ", s, (0, y, z_neck),
             chain=(("upper_arm", "shoulder", "top", 0.028, "shoulder", (0, 0, -L["upper_arm"])),
              ("forearm", "elbow", "skin" if skin_forearm else "top", 0.016, "elbow", (0, 0, -L["forearm"]))),
             end=("hand", "wrist", (0, 0, -hl), (hb, ht, hl), "skin", 0.006, (("wrist", None), ("hand_center", (0, 0, -hl)))))
    lines.append("      </body>")
    fl, fb, fh = bx["foot"]
    for s in SIDES:
        y = w["hip_half"] * (1 if s == "left" else -1)
        limb("      ", s, (0, y, 0),
             chain=(("thigh", "hip", "bottom", 0.10, "hip", (0, 0, -(h["pelvis"] - h["knee"]))),
              ("shank", "knee", "bottom", 0.045, "knee", (0, 0, -(h["knee"] - h["ankle"])))),
             end=("foot", "ankle", (fl / 2, 0, fh - h["ankle"]), (fl, fb, fh), "shoe", 0.015, (("ankle", None),)))
    lines.append("    </body>")

    skin = _f(*look.skin_rgb, 1)
    top_tex = ""
    if look.pattern == "checks":
        top_tex = (f'    <texture name="top_tex" type="cube" builtin="checker" rgb1="{_f(*look.top_rgb)}" '
                   f'rgb2="{_f(*(0.55 * np.array(look.top_rgb) + 0.4))}" width="64" height="64"/>')
    elif look.pattern == "stripes":  # the texels are filled in by humanoid_mjspec (MJCF cannot hold them)
        top_tex = f'    <texture name="top_tex" type="cube" builtin="flat" rgb1="{_f(*look.top_rgb)}" width="{STRIPE_TEXELS}" height="{STRIPE_TEXELS}"/>'
    top_mat = ('    <material name="top" texture="top_tex" texrepeat="4 4" rgba="1 1 1 1"/>' if top_tex
               else f'    <material name="top" rgba="{_f(*look.top_rgb, 1)}"/>')
    return "\n".join([
        f"<!-- Generated by sim.humanoid.mjcf from {body.spec.name}, person {body.person}; do not edit. -->",
        f'<mujoco model="humanoid_person{body.person}">',
        "  <default>",
        '    <geom contype="0" conaffinity="0" condim="1"/>',
        '    <joint damping="0" armature="0.01" limited="true"/>',
        '    <site size="0.005" rgba="0 0 0 0"/>',
        "  </default>",
        "  <asset>",
        *([top_tex] if top_tex else []),
        f'    <material name="skin" rgba="{skin}"/>',
        top_mat,
        f'    <material name="bottom" rgba="{_f(*look.bottom_rgb, 1)}"/>',
        '    <material name="shoe" rgba="0.12 0.10 0.09 1"/>',
        "  </asset>",
        "  <worldbody>",
        *lines,
        "  </worldbody>",
        "</mujoco>",
        "",
    ])


#: Stripes of a striped top: how many around a limb or the torso, and the cube map's face size.
STRIPE_COUNT, STRIPE_TEXELS = 12, 128


def stripe_cube_texels(top_rgb, count: int = STRIPE_COUNT, size: int = STRIPE_TEXELS) -> np.ndarray:
    """Texels (6 * size, size, 3) uint8 of a cube map whose colour depends only on the azimuth
    about the local z axis: ``count`` stripes alternating between the top's colour and a
    darker shade of it.

    Why a cube map: MuJoCo draws its capsules without texture coordinates, so a 2D texture
    comes out plain; a cube map is looked up by the direction from the geom's centre in the
    geom's frame, and a capsule's axis is that frame's z. A colour that is a function of the
    direction's azimuth alone is therefore a stripe pattern running along every segment (a
    shirt with vertical pinstripes, on the arms as well), continuous across the cube's faces.
    Faces are in OpenGL's order (+x, -x, +y, -y, +z, -z) with its orientation convention;
    tests/test_humanoid_scene.py counts the stripes in the rendered torso."""
    c = (np.arange(size) + 0.5) / size * 2 - 1
    u, v = np.meshgrid(c, c)  # u along a face row, v down its columns
    one = np.ones_like(u)
    faces = []
    dark = (0.45 * np.asarray(top_rgb, float) * 255).astype(np.uint8)
    light = (np.asarray(top_rgb, float) * 255).astype(np.uint8)
    for dx, dy in ((one, -v), (-one, -v), (u, one), (u, -one), (u, -v), (-u, -v)):
        band = np.floor(np.arctan2(dy, dx) / (2 * np.pi) * count).astype(int) % 2 == 1
        f = np.empty((size, size, 3), np.uint8)
        f[:], f[band] = light, dark
        faces.append(f)
    return np.concatenate(faces, 0)


def humanoid_mjspec(body: Body):
    """The person's humanoid as a ``mujoco.MjSpec``: :func:`humanoid_xml` parsed, with the
    texels of a striped top filled in."""
    import mujoco

    spec = mujoco.MjSpec.from_string(humanoid_xml(body))
    if body.look.pattern == "stripes":
        tex = next(t for t in spec.textures if t.name == "top_tex")
        tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_NONE
        tex.width, tex.height, tex.nchannel = STRIPE_TEXELS, 6 * STRIPE_TEXELS, 3
        tex.data = stripe_cube_texels(body.look.top_rgb).tobytes()
    return spec
