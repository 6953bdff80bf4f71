"""The hand specification (``models/hand/hand_spec.yaml``): data read by both sides.

The tracker's quadric hand (:mod:`trackers.hand.model`) and the simulated MuJoCo hand
(:mod:`sim.hand.mjcf`) are built from the same numbers, so projection can be validated
exactly; this module validates the file into frozen dataclasses. The synthetic
participants, who differ from it, are derived from it by the simulator.

Degrees of freedom (26, report section 3.1.1.3): the palm's 6-DOF pose and, for each digit
``d`` in :data:`DIGITS`, four joint angles in this order: ``d_abduction`` (about the digit
frame's z axis), ``d_flexion0`` (base flexion, about y), ``d_flexion1`` and ``d_flexion2``
(the two inter-segment joints, about y). :data:`JOINT_NAMES` lists the 20 angles.

"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..specfile import number, numbers, read_mapping

SPEC_PATH = Path(__file__).resolve().parent / "hand_spec.yaml"
DIGITS = ("thumb", "index", "middle", "ring", "little")
DOF_NAMES = ("abduction", "flexion0", "flexion1", "flexion2")
JOINT_NAMES = tuple(f"{d}_{j}" for d in DIGITS for j in DOF_NAMES)


class HandSpecError(ValueError):
    """A malformed hand specification: the message names the file and the field."""


@dataclass(frozen=True)
class Digit:
    name: str
    base_m: tuple  # (3,) base sphere centre in the hand frame
    rest_deg: tuple  # (yaw about z, roll about x) of the digit frame at rest
    lengths_m: tuple  # (3,) segment lengths
    radii_m: tuple  # (4,) sphere radii: base, joint 1, joint 2, tip
    limits_deg: dict  # DOF name -> (lo, hi)


@dataclass(frozen=True)
class Palm:
    length_m: float
    half_width_m: float
    half_thickness_m: float
    cap_length_m: float
    mass_kg: float


@dataclass(frozen=True)
class HandSpec:
    name: str
    side: str
    hand_length_m: float
    palm: Palm
    digits: tuple  # of Digit, in DIGITS order
    digit_mass_kg: float
    skin_rgb: tuple
    participant: int = 0
    source: str = str(SPEC_PATH)

    def digit(self, name: str) -> Digit:
        return self.digits[DIGITS.index(name)]

    @property
    def limits_rad(self) -> np.ndarray:
        """(20, 2) joint limits in :data:`JOINT_NAMES` order, radians."""
        return np.radians([d.limits_deg[j] for d in self.digits for j in DOF_NAMES])

    @property
    def quadric_count(self) -> int:
        return 3 + 7 * len(self.digits)

    def summary(self) -> dict:
        """Plain numbers for meta.json / ground truth (the participant's geometry)."""
        return {
            "participant": self.participant, "hand_length_m": self.hand_length_m,
            "palm": dataclasses.asdict(self.palm),
            "digits": {d.name: {"base_m": list(d.base_m), "lengths_m": list(d.lengths_m), "radii_m": list(d.radii_m)}
                       for d in self.digits},
            "skin_rgb": list(self.skin_rgb),
        }


def _num(v, where, lo=None, hi=None):
    return number(v, where, lo, hi=hi, err=HandSpecError)


def _vec(v, n, where, lo=None, hi=None):
    return numbers(v, n, where, lo=lo, hi=hi, err=HandSpecError)


def load_spec(path: str | Path = SPEC_PATH) -> HandSpec:
    """Read and validate a hand specification file."""
    path = Path(path)
    src = str(path)
    raw = read_mapping(path, "hand specification", HandSpecError)

    def need(d, key, where):
        if not isinstance(d, dict) or key not in d:
            raise HandSpecError(f"{src}: {where}{key}: required field is missing")
        return d[key]

    if need(raw, "schema_version", "") != 1:
        raise HandSpecError(f"{src}: schema_version: expected 1")
    p = need(raw, "palm", "")
    palm = Palm(*(_num(need(p, k, "palm."), f"{src}: palm.{k}", 1e-4, 1.0)
                  for k in ("length_m", "half_width_m", "half_thickness_m", "cap_length_m", "mass_kg")))
    dg = need(raw, "digits", "")
    if not isinstance(dg, dict) or set(dg) != set(DIGITS):
        raise HandSpecError(f"{src}: digits: expected exactly {', '.join(DIGITS)}")
    digits = []
    for name in DIGITS:
        d = dg[name]
        w = f"{src}: digits.{name}."
        lim = need(d, "limits_deg", f"digits.{name}.")
        if not isinstance(lim, dict) or set(lim) != set(DOF_NAMES):
            raise HandSpecError(f"{w}limits_deg: expected exactly {', '.join(DOF_NAMES)}")
        limits = {}
        for j in DOF_NAMES:
            lo, hi = _vec(lim[j], 2, f"{w}limits_deg.{j}", -180, 180)
            if lo >= hi:
                raise HandSpecError(f"{w}limits_deg.{j}: lower limit {lo} is not below upper limit {hi}")
            limits[j] = (lo, hi)
        digits.append(Digit(
            name,
            _vec(need(d, "base_m", f"digits.{name}."), 3, f"{w}base_m", -0.5, 0.5),
            _vec(need(d, "rest_deg", f"digits.{name}."), 2, f"{w}rest_deg", -180, 180),
            _vec(need(d, "lengths_m", f"digits.{name}."), 3, f"{w}lengths_m", 1e-3, 0.2),
            _vec(need(d, "radii_m", f"digits.{name}."), 4, f"{w}radii_m", 1e-3, 0.05),
            limits,
        ))
    for d in digits:
        for k, L in enumerate(d.lengths_m):
            if abs(d.radii_m[k] - d.radii_m[k + 1]) >= L:
                raise HandSpecError(f"{src}: digits.{d.name}.radii_m: spheres {k} and {k + 1} differ by more than "
                                    "the segment length (no cone joins them)")
    return HandSpec(
        str(need(raw, "name", "")), str(need(raw, "side", "")),
        _num(need(raw, "hand_length_m", ""), f"{src}: hand_length_m", 0.05, 0.5),
        palm, tuple(digits), _num(need(raw, "digit_mass_kg", ""), f"{src}: digit_mass_kg", 1e-4, 1.0),
        _vec(need(raw, "skin_rgb", ""), 3, f"{src}: skin_rgb", 0, 1), 0, src,
    )


def scaled_spec(nominal: HandSpec, scale: float = 1.0, digit_length: dict | None = None, girth: float = 1.0,
                **replace) -> HandSpec:
    """A hand of another size: every length of ``nominal`` times ``scale``, each digit's
    segment lengths also times ``digit_length[name]`` (default 1), radii and the palm's
    thickness also times ``girth``, masses as the volume; ``replace``: other fields (name,
    skin colour, participant). The synthetic participants are such hands
    (:func:`sim.hand.spec.participant_spec`), and the trackers' shape calibration
    (:mod:`trackers.hand.shape`) estimates ``scale`` and ``digit_length``."""
    import dataclasses

    import numpy as np

    s, g, dl = float(scale), float(girth), digit_length or {}
    palm = Palm(nominal.palm.length_m * s, nominal.palm.half_width_m * s, nominal.palm.half_thickness_m * s * g,
                nominal.palm.cap_length_m * s, nominal.palm.mass_kg * s ** 3 * g ** 2)
    digits = []
    for d in nominal.digits:
        f = s * dl.get(d.name, 1.0)
        digits.append(dataclasses.replace(
            d, base_m=tuple(np.multiply(d.base_m, s)), lengths_m=tuple(np.multiply(d.lengths_m, f)),
            radii_m=tuple(np.multiply(d.radii_m, s * g))))
    return dataclasses.replace(nominal, hand_length_m=nominal.hand_length_m * s, palm=palm, digits=tuple(digits),
                               digit_mass_kg=nominal.digit_mass_kg * s ** 3 * g ** 2, **replace)
