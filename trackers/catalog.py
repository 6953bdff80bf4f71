"""The shipped trackers, made by name. Importing this module registers every tracker of this
repository (a tracker of a user's own registers itself with :func:`trackers.registry.register`
when its module is imported)."""

from __future__ import annotations

import inspect

import numpy as np

from .blobs import tracker as _skin_blobs  # noqa: F401  (registers skin-blobs)
from .body import tracker as _body  # noqa: F401  (registers mass-spring-body)
from .hand import rigid_ukf as _rigid_ukf  # noqa: F401  (registers ukf-rigid-hand)
from .hand import pf_hand as _pf_hand  # noqa: F401  (registers pf-hand)
from .hand import ukf_hand as _ukf_hand  # noqa: F401  (registers ukf-hand)
from .protocol import KINDS, NEEDS
from .registry import TRACKERS


def tracker_class(name: str):
    """The class of a registered tracker ``name``, or of a user's tracker given by import path,
    ``package.module:Class`` (it need not be registered; it must declare ``kind`` and ``needs``
    as :mod:`trackers.protocol` says). KeyError or ValueError naming what is wrong."""
    if ":" in name:
        import importlib

        module, _, attr = name.partition(":")
        try:
            mod = importlib.import_module(module)
        except ImportError as e:
            raise ValueError(f"tracker {name!r}: cannot import {module!r} ({e})") from None
        cls = getattr(mod, attr, None)
        if cls is None or not isinstance(cls, type):
            raise ValueError(f"tracker {name!r}: {module!r} has no class {attr!r}")
        if getattr(cls, "kind", None) not in KINDS or getattr(cls, "needs", None) not in NEEDS:
            raise ValueError(f"tracker {name!r}: the class must declare kind (one of {', '.join(KINDS)}) and needs "
                             f"(one of {', '.join(NEEDS)})")
        for method in ("reset", "step"):
            if not callable(getattr(cls, method, None)):
                raise ValueError(f"tracker {name!r}: the class has no {method}() method")
        return cls
    if name not in TRACKERS:
        raise KeyError(f"unknown tracker {name!r} (known: {', '.join(sorted(TRACKERS))}; or give "
                       "package.module:Class)")
    return TRACKERS[name]


def get_tracker(name: str, **params):
    """A new tracker (:func:`tracker_class`) made with ``params``; a parameter the tracker does
    not take is a ValueError naming it."""
    cls = tracker_class(name)
    try:
        sig = inspect.signature(cls)
    except (TypeError, ValueError):  # no introspectable signature: the constructor's own error below
        sig = None
    if sig is not None and not any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        known = [k for k, p in sig.parameters.items() if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
        unknown = [k for k in params if k not in known]
        if unknown:
            raise ValueError(f"tracker {name}: unknown parameter{'s' if len(unknown) > 1 else ''} "
                             f"{', '.join(map(repr, unknown))} (it takes: {', '.join(known) or 'none'})")
        for k, v in params.items():
            _check_type(name, k, v, sig.parameters[k].default, optional="None" in str(sig.parameters[k].annotation))
    try:
        return cls(**params)
    except TypeError as e:
        raise ValueError(f"tracker {name}: {e}") from None


def _check_type(tracker: str, key: str, value, default, optional: bool = False) -> None:
    """A value given for a parameter whose default is a number or a flag must be one too (an
    integer default takes a whole number): otherwise a ValueError naming the parameter, before
    the constructor's own conversion says something vaguer or, for a flag, turns any string
    true. ``optional`` (the parameter's annotation admits None): None (``null``) is accepted too."""
    if optional and value is None:
        return
    if isinstance(default, bool):
        ok, what = isinstance(value, (bool, np.bool_)), "true or false"
    elif isinstance(default, int):
        ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool) or (
            isinstance(value, (float, np.floating)) and float(value).is_integer())
        what = "a whole number"
    elif isinstance(default, float):
        ok, what = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool), "a number"
    else:
        return
    if not ok:
        raise ValueError(f"tracker {tracker}: parameter {key}: expected {what}, got {value!r}")
