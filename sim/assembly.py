"""The state a scene is assembled in: the MuJoCo spec being built and the bookkeeping that
the static world, the subjects and the cameras add to it in turn (:func:`sim.scene.build_scene`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco

#: Parts every scene has, in this order (part 0 is "no surface").
FIXED_PARTS = ("none", "floor", "wall", "clutter", "table", "furniture")


@dataclass
class Assembly:
    """A scene under construction.

    Attributes:
        spec: the ``mujoco.MjSpec`` being built.
        parts: part name -> names of its geoms (bodies that are parts of their own, such as the
            hand's segments, have an empty list: their geoms are found by body after compiling).
        keypoint_names / keypoint_parts: sites that become keypoints, and the part of each
            (None: the part of the site's body, filled in after compiling).
        extras: what was drawn or derived while building, stored with the sequence.
    """

    spec: mujoco.MjSpec
    parts: dict = field(default_factory=lambda: {name: [] for name in FIXED_PARTS})
    keypoint_names: list = field(default_factory=list)
    keypoint_parts: list = field(default_factory=list)
    extras: dict = field(default_factory=dict)
    skin: object = None  # the realistic hand's sim.hand.appearance.SkinLayout, when the scene has one
    images: bool = True  # False: the scene is stepped, never drawn (what only the cameras see is left out)

    @property
    def world(self):
        return self.spec.worldbody

    def keypoint(self, name: str, part: str | None):
        self.keypoint_names.append(name)
        self.keypoint_parts.append(part)
