"""The synthetic participants: hands that differ from the nominal specification.

The specification itself (``models/hand/hand_spec.yaml``) is read by
:mod:`models.hand.spec`, shared with the tracker. Participants. Five synthetic adults
(:data:`PARTICIPANTS`): an overall scale (hand length from the 5th to the 95th percentile
of [G89] in the spec), per-digit length ratios (a few per cent, the spread of [B92]'s
coefficients), a girth factor, and a skin tone. Participant 1 has the nominal numbers (the
tracker's model, ``load_spec()``, is participant 0). The simulated hand of a scene follows
its participant, so the
difference to the nominal hand (model mismatch) is a study variable; it is recorded with
the sequence.
"""

from __future__ import annotations

from dataclasses import dataclass


from models.hand.spec import HandSpec, HandSpecError, load_spec, scaled_spec


@dataclass(frozen=True)
class Participant:
    """How a synthetic participant differs from the nominal hand."""

    scale: float  # overall size
    digit_length: dict  # digit -> extra length factor
    girth: float  # factor on radii and palm thickness
    skin_rgb: tuple
    note: str


#: Five synthetic adults. Scales span hand lengths 0.170-0.201 m around the nominal
#: 0.185 m (the 5th-95th percentile range of [G89] covers 0.165-0.205 m); digit factors stay
#: within +-4 %; skin tones from light to dark (sRGB, [est]).
PARTICIPANTS = {
    1: Participant(1.000, {}, 1.00, (0.87, 0.68, 0.57), "the nominal hand (the tracker's model)"),
    2: Participant(0.920, {"index": 1.03, "ring": 0.98}, 0.95, (0.94, 0.78, 0.68), "small hand, long index finger"),
    3: Participant(1.085, {"little": 0.96, "thumb": 1.03}, 1.08, (0.55, 0.38, 0.28), "large hand, short little finger"),
    4: Participant(0.965, {"middle": 1.02, "ring": 1.03}, 1.02, (0.76, 0.55, 0.42), "slender palm, long ring finger"),
    5: Participant(1.040, {"thumb": 0.96, "index": 0.98}, 0.97, (0.36, 0.24, 0.18), "long hand, short thumb"),
}


def participant_spec(number: int, nominal: HandSpec | None = None) -> HandSpec:
    """The hand of participant ``number`` (1..5), derived from the nominal spec."""
    if number not in PARTICIPANTS:
        raise HandSpecError(f"participant {number!r} does not exist (1..{len(PARTICIPANTS)})")
    nominal = nominal or load_spec()
    p = PARTICIPANTS[number]
    return scaled_spec(nominal, p.scale, p.digit_length, p.girth, name=f"participant{number}", skin_rgb=p.skin_rgb,
                       participant=number)
