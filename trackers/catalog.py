"""The shipped trackers, made by name. Importing this module registers every tracker of this
repository (a tracker of a user's own registers itself with :func:`trackers.registry.register`
when its module is imported)."""

from __future__ import annotations

from .blobs import tracker as _skin_blobs  # noqa: F401  (registers skin-blobs)
from .hand import rigid_ukf as _rigid_ukf  # noqa: F401  (registers ukf-rigid-hand)
from .registry import TRACKERS


def get_tracker(name: str, **params):
    """A new tracker of the registered ``name``, made with ``params``; KeyError naming the
    known trackers for an unknown name."""
    if name not in TRACKERS:
        raise KeyError(f"unknown tracker {name!r} (known: {', '.join(sorted(TRACKERS))})")
    return TRACKERS[name](**params)
