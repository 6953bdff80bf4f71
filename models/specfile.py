"""Checked reading of model-specification files (models/*/..._spec.yaml): numbers and lists
of numbers with ranges, and YAML mappings; every error names the file and the field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml


def number(v, where: str, lo=None, *, hi=None, err=ValueError) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise err(f"{where}: expected a number, got {v!r}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise err(f"{where}: {v!r} is out of range [{lo}, {hi}]")
    return float(v)


def numbers(v, n: int, where: str, *, lo=None, hi=None, err=ValueError) -> tuple:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise err(f"{where}: expected a list of {n} numbers, got {v!r}")
    return tuple(number(x, f"{where}[{i}]", lo, hi=hi, err=err) for i, x in enumerate(v))


def read_mapping(path, what: str, err=ValueError) -> dict:
    """The YAML mapping in ``path`` (``what`` names the kind of file in errors)."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise err(f"{path}: {what} not found") from None
    except yaml.YAMLError as e:
        raise err(f"{path}: not valid YAML ({e.__class__.__name__})") from None
    if not isinstance(raw, dict):
        raise err(f"{path}: a {what} is a YAML mapping")
    return raw
