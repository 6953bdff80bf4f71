"""The registry of trackers: a tracker class registers under a name (:func:`register`) and the
harness makes it by that name (:func:`trackers.catalog.get_tracker`, which also loads the
shipped ones). What a registered class must declare is in :mod:`trackers.protocol`."""

from __future__ import annotations

from .protocol import KINDS, NEEDS

TRACKERS: dict = {}


def register(name: str):
    """Class decorator: make the tracker available to ``grasp-testbed track NAME``. The class
    must declare ``kind`` and ``needs`` (module docstring)."""
    def deco(cls):
        if name in TRACKERS:
            raise ValueError(f"a tracker named {name!r} is already registered")
        if getattr(cls, "kind", None) not in KINDS or getattr(cls, "needs", None) not in NEEDS:
            raise ValueError(f"tracker {name!r}: declare kind (one of {', '.join(KINDS)}) and needs "
                             f"(one of {', '.join(NEEDS)})")
        TRACKERS[name] = cls
        cls.name = name
        return cls
    return deco


