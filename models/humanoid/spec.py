"""The humanoid specification (``models/humanoid/humanoid_spec.yaml``) and its persons.

:func:`load_spec` reads and checks the file (every error names the file and the field);
:func:`person_body` turns it into one person's body in metres: proportions are fractions of
height, radii and boxes also scale with the person's ``build``.

Joints (:data:`JOINT_NAMES`, 30 angles, each a hinge): waist and neck (flexion, lateral,
twist), each shoulder (flexion, abduction, rotation), elbow (flexion), wrist (flexion,
deviation), each hip (flexion, abduction, rotation), knee (flexion), ankle (flexion,
inversion). Positive angles are flexion, movement away from the mid-line, or turning to the
person's left, on both sides. The pelvis carries the free root pose.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from models.specfile import number, numbers, read_mapping

SPEC_PATH = Path(__file__).resolve().parent / "humanoid_spec.yaml"
SIDES = ("left", "right")
#: Degrees of freedom per joint, in order; the limbs' joints exist once per side.
JOINT_DOFS = {
    "waist": ("flexion", "lateral", "twist"), "neck": ("flexion", "lateral", "twist"),
    "shoulder": ("flexion", "abduction", "rotation"), "elbow": ("flexion",), "wrist": ("flexion", "deviation"),
    "hip": ("flexion", "abduction", "rotation"), "knee": ("flexion",), "ankle": ("flexion", "inversion"),
}
TRUNK_JOINTS = ("waist", "neck")
LIMB_JOINTS = ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")
JOINT_NAMES = tuple(f"{j}_{d}" for j in TRUNK_JOINTS for d in JOINT_DOFS[j]) + tuple(
    f"{s}_{j}_{d}" for s in SIDES for j in LIMB_JOINTS for d in JOINT_DOFS[j])
#: The 16 points of the flexible (mass-spring) body model of [FHD09] Fig. 1.
MASS_SPRING_POINTS = ("head", "neck", "waist", "pelvis") + tuple(
    f"{j}_{s}" for j in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle") for s in SIDES)
#: The 11 cylinders of the cylinder model: name -> body holding the capsule.
CYLINDERS = {"head": "head", "upper_torso": "upper_torso", "lower_torso": "pelvis"} | {
    f"{seg}_{s}": f"{seg}_{s}" for s in SIDES for seg in ("upper_arm", "forearm", "thigh", "shank")}
SKIN_PARTS = ("head", "hand_left", "hand_right")  # plus the forearms with short sleeves
PATTERNS = ("plain", "stripes", "checks")
SLEEVES = ("long", "short")
HEIGHTS = ("head_top", "neck", "waist", "pelvis", "knee", "ankle")
RADII = ("head", "neck", "upper_torso", "lower_torso", "upper_arm", "forearm", "thigh", "shank")


class HumanoidSpecError(ValueError):
    """A malformed humanoid specification: the message names the file and the field."""


@dataclass(frozen=True)
class Person:
    height_m: float
    build: float  # factor on radii and box cross-sections
    skin_rgb: tuple
    top_rgb: tuple
    bottom_rgb: tuple
    pattern: str  # of the top: plain, stripes or checks
    sleeves: str  # long or short (short: the forearms are bare skin)


@dataclass(frozen=True)
class HumanoidSpec:
    name: str
    heights_h: dict
    widths_h: dict
    lengths_h: dict
    radii_h: dict
    box_h: dict
    limits_deg: dict  # joint -> dof -> (lo, hi)
    mass_kg_per_h3: float
    persons: tuple
    source: str = str(SPEC_PATH)

    def limit(self, joint_name: str) -> tuple[float, float]:
        """(lo, hi) degrees of a :data:`JOINT_NAMES` entry."""
        parts = joint_name.split("_")
        return self.limits_deg[parts[-2]][parts[-1]]


@dataclass(frozen=True)
class Body:
    """One person's body in metres (see :func:`person_body`)."""

    person: int
    height_m: float
    heights_m: dict
    widths_m: dict
    lengths_m: dict
    radii_m: dict
    box_m: dict
    mass_kg: float
    look: Person
    spec: HumanoidSpec


def load_spec(path: str | Path = SPEC_PATH) -> HumanoidSpec:
    """Read and check a humanoid specification file."""
    path = Path(path)
    src = str(path)
    raw = read_mapping(path, "humanoid specification", HumanoidSpecError)

    def need(d, key, where=""):
        if not isinstance(d, dict) or key not in d:
            raise HumanoidSpecError(f"{src}: {where}{key}: required field is missing")
        return d[key]

    def table(key, names, lo, *, hi):
        t = need(raw, key)
        if not isinstance(t, dict):
            raise HumanoidSpecError(f"{src}: {key}: expected a mapping")
        return {n: number(need(t, n, f"{key}."), f"{src}: {key}.{n}", lo, hi=hi, err=HumanoidSpecError) for n in names}

    if need(raw, "schema_version") != 1:
        raise HumanoidSpecError(f"{src}: schema_version: expected 1")
    heights = table("heights_h", HEIGHTS, 0.0, hi=1.0)
    order = [heights[k] for k in HEIGHTS]
    if any(a <= b for a, b in zip(order, order[1:])):
        raise HumanoidSpecError(f"{src}: heights_h: expected head_top > neck > waist > pelvis > knee > ankle")
    widths = table("widths_h", ("shoulder_half", "hip_half"), 0.01, hi=0.3)
    lengths = table("lengths_h", ("upper_arm", "forearm", "hand", "foot", "head"), 0.01, hi=0.5)
    radii = table("radii_h", RADII, 0.005, hi=0.2)
    bx = need(raw, "box_h")
    boxes = {k: numbers(need(bx, k, "box_h."), 3, f"{src}: box_h.{k}", lo=0.001, hi=0.2, err=HumanoidSpecError) for k in ("hand", "foot")}
    lim_raw = need(raw, "limits_deg")
    limits = {}
    for joint, dofs in JOINT_DOFS.items():
        jr = need(lim_raw, joint, "limits_deg.")
        limits[joint] = {}
        for d in dofs:
            lo, hi = numbers(need(jr, d, f"limits_deg.{joint}."), 2, f"{src}: limits_deg.{joint}.{d}", lo=-180, hi=180,
                             err=HumanoidSpecError)
            if not lo <= 0 <= hi or lo >= hi:
                raise HumanoidSpecError(f"{src}: limits_deg.{joint}.{d}: [{lo:g}, {hi:g}] must contain the stance's 0")
            limits[joint][d] = (lo, hi)
    persons = []
    plist = need(raw, "persons")
    if not isinstance(plist, list) or not plist:
        raise HumanoidSpecError(f"{src}: persons: expected a non-empty list")
    for i, p in enumerate(plist):
        w = f"{src}: persons[{i}]."
        for key, choices in (("pattern", PATTERNS), ("sleeves", SLEEVES)):
            if need(p, key, f"persons[{i}].") not in choices:
                raise HumanoidSpecError(f"{w}{key}: expected one of {', '.join(choices)}, got {p[key]!r}")
        persons.append(Person(
            number(need(p, "height_m", f"persons[{i}]."), f"{w}height_m", 1.0, hi=2.3, err=HumanoidSpecError),
            number(need(p, "build", f"persons[{i}]."), f"{w}build", 0.7, hi=1.5, err=HumanoidSpecError),
            *(numbers(need(p, k, f"persons[{i}]."), 3, f"{w}{k}", lo=0, hi=1, err=HumanoidSpecError)
              for k in ("skin_rgb", "top_rgb", "bottom_rgb")),
            p["pattern"], p["sleeves"]))
    return HumanoidSpec(str(need(raw, "name")), heights, widths, lengths, radii, boxes, limits,
                        number(need(raw, "mass_kg_per_h3"), f"{src}: mass_kg_per_h3", 1, hi=50, err=HumanoidSpecError),
                        tuple(persons), src)


def person_body(number_: int, spec: HumanoidSpec | None = None) -> Body:
    """Person ``number_`` (1-based) of the spec, in metres."""
    spec = spec or load_spec()
    if not 1 <= number_ <= len(spec.persons):
        raise HumanoidSpecError(f"{spec.source}: persons: person {number_!r} does not exist (1..{len(spec.persons)})")
    p = spec.persons[number_ - 1]
    H, b = p.height_m, p.build

    def scaled(d, f):
        return {k: v * f for k, v in d.items()}

    return Body(number_, H, scaled(spec.heights_h, H), scaled(spec.widths_h, H), scaled(spec.lengths_h, H),
                scaled(spec.radii_h, H * b),
                {k: (v[0] * H, v[1] * H * b, v[2] * H * b) for k, v in spec.box_h.items()},
                spec.mass_kg_per_h3 * H ** 3 * b ** 2, dataclasses.replace(p), spec)
