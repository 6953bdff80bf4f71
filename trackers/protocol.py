"""What a tracker is to the harness (docs/ARCHITECTURE.md): ``reset(rig, init)`` then
``step(frame) -> Estimate | BlobEstimate | Lost``, registered under a name.

A tracker sees what a real stereo camera gives: the calibrated rig
(:class:`models.camera.StereoRig`: ``K``, ``dist``, ``world_from_cam``, ``size_px`` of each
camera) and per frame a :class:`models.frame.Frame` (``index``, ``time_s``, ``images``: camera
name -> RGB array in the rig's order, and ``rig``: the cameras at that frame where the
harness declares odometry, else None). The only other input is the declared ``init`` of
:meth:`reset`, which the harness fills for methods that need a manual initialisation, and
records that it did. Losing track is a result (:class:`Lost`), not an exception.

Registration is :mod:`trackers.registry` (``register``), the shipped trackers by name are
:func:`trackers.catalog.get_tracker`. A registered tracker class declares ``kind`` (what it estimates: ``"hand"``, an
:class:`Estimate` per frame, or ``"blobs"``, a :class:`BlobEstimate`) and ``needs`` (what a
sequence must show for it to be run and scored: ``"hand"``, the 26-DOF hand, or
``"people"``, persons with skin regions); the harness refuses other sequences with a
one-line error, and tests/test_tracker_suite.py runs every tracker on every kind of scene it
declares.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Estimate:
    """A tracker's answer for one frame: the palm pose (world_from_hand, 4x4) and the 20
    joint angles of the hand (JOINT_NAMES order); ``pose_cov`` (6, 6) where the method has one,
    over the position error (m, world frame) and the rotation error as the rotation vector
    of ``R_est^T R_true`` (rad, in the estimated hand frame); ``nis`` and ``nis_dof`` of the frame's
    measurement update where it has one; ``info`` for anything else."""

    world_from_hand: np.ndarray
    joints_rad: np.ndarray
    pose_cov: np.ndarray | None = None
    nis: float | None = None
    nis_dof: int | None = None
    info: dict = field(default_factory=dict)


@dataclass
class BlobEstimate:
    """A blob tracker's answer for one frame: ``labels`` (H, W) int32, the hypothesis id of
    every pixel it assigned (0: none), and per supported hypothesis a dict with ``id``,
    ``centre_px`` (2,), ``position_ellipse`` and ``velocity_ellipse`` (centre, semi-axes,
    angle: 95 %)."""

    labels: np.ndarray
    hypotheses: list


@dataclass
class KeypointEstimate:
    """A keypoint tracker's or detector's answer for one frame, by the sequence's keypoint
    names (``hand/index_tip``, ``person/head``, ...): ``points_3d_m`` {name: (3,) world, m}
    and/or ``points_2d_px`` {camera: {name: (2,) distorted pixel}}, and optional ``confidence``
    {name: score}. A keypoint left out counts as missed."""

    points_3d_m: dict | None = None
    points_2d_px: dict | None = None
    confidence: dict | None = None


@dataclass
class Lost:
    reason: str


#: What a tracker estimates (its ``kind``) and what a sequence must show for it (its ``needs``).
KINDS = ("hand", "blobs", "keypoints")
NEEDS = ("hand", "people")
