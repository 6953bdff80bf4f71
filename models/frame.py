"""What one camera tick gives: the vocabulary shared by the sequence reader (:mod:`sim.dataset`)
and the trackers (:mod:`trackers.protocol`)."""

from __future__ import annotations

from dataclasses import dataclass

from .camera import StereoRig


@dataclass(frozen=True)
class Frame:
    """One camera tick.

    Attributes:
        index: frame number, 0-based.
        time_s: its time, seconds from the start of the sequence.
        images: camera name -> image, in the rig's camera order (RGB (H, W, 3) uint8 for a
            tracker; a sequence reader also gives depth or part images this way).
        rig: the calibrated cameras *at this frame*: for a robot head that pans, the head's
            own pose (odometry, which a robot knows), in the same world frame as the
            calibration. ``None`` when the harness declares no odometry: a tracker then
            has only the calibration it was reset with.
    """

    index: int
    time_s: float
    images: dict
    rig: StereoRig | None = None
