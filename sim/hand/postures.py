"""Named hand postures (joint angles in degrees, :data:`models.hand.spec.JOINT_NAMES` order).

``open``: digits straight, the thumb abducted away from the palm (the start posture of the
grasp protocol, report section 3.3). ``relaxed``: the resting hand, digits slightly flexed
[est]. ``fist``: every digit flexed close to its limit. ``point``: the index straight, the
other fingers as in the fist, the thumb flexed over the middle finger [est]. Angles beyond a
participant's limits are clipped to them.

The thumb against the anthropometric sources of models/hand/hand_spec.yaml (tested in
tests/test_hand_appearance.py): its segment lengths are [B92]'s fractions of hand length
(metacarpal 0.251, proximal 0.196, distal 0.158), so from the carpometacarpal joint to the tip
the thumb is 0.605 hand lengths against the middle finger's 0.544 from its knuckle, and it ends
beside the index's proximal phalanx when adducted (``relaxed``, ``point``). In ``open`` its
metacarpal stands 61 degrees from the index's proximal phalanx (within [A65]'s 70 degrees of
carpometacarpal abduction) and 37 degrees palmar of the palm's plane, with the tip 25 mm
proximal of the index knuckle: the wide end of a flat hand's spread. It is kept there because
``open`` is where every grasp program starts, and the study's grasps are validated from it.
"""

from __future__ import annotations

import numpy as np

from models.hand.spec import DIGITS, JOINT_NAMES

_DEG = {
    "open": {"thumb": (40, 0, 0, 0), "finger": (0, 0, 0, 0)},
    "relaxed": {"thumb": (25, 15, 10, 10), "finger": (0, 20, 25, 10)},
    "fist": {"thumb": (10, 45, 55, 70), "finger": (0, 85, 100, 70)},
    "point": {"thumb": (15, 40, 45, 40), "finger": (0, 85, 100, 70), "index": (0, 0, 0, 0)},
}
#: finger splay (abduction, degrees) in the open posture, thumb side positive
_SPLAY = {"index": 8, "middle": 0, "ring": -6, "little": -14}


def posture_deg(name: str) -> dict:
    """Joint name -> angle in degrees for a named posture."""
    if name not in _DEG:
        raise ValueError(f"unknown posture {name!r} (one of {', '.join(_DEG)})")
    out = {}
    for d in DIGITS:
        table = _DEG[name]
        vals = list(table.get(d, table["thumb" if d == "thumb" else "finger"]))
        if d != "thumb" and name == "open":
            vals[0] = _SPLAY[d]
        for j, v in zip(("abduction", "flexion0", "flexion1", "flexion2"), vals):
            out[f"{d}_{j}"] = float(v)
    return out


def posture_rad(name: str, limits_rad, overrides_deg: dict | None = None) -> np.ndarray:
    """(20,) radians: the named posture, ``overrides_deg`` applied, clipped to the limits."""
    deg = posture_deg(name)
    deg.update(overrides_deg or {})
    q = np.radians([deg[n] for n in JOINT_NAMES])
    return np.clip(q, limits_rad[:, 0], limits_rad[:, 1])
