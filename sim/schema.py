"""The schema engine behind scenario files: field declarations (:class:`F`), validation with
defaults, random draws per field, ``--set`` overrides, and YAML reading with errors that
name the file and the field. It knows nothing of the testbed; :mod:`sim.scenario` declares
the testbed's schema with it.

Randomness. A field declared *random* may be given as a distribution instead of a value:
``{uniform: [lo, hi]}`` (scalars, or vectors drawn element-wise), ``{normal: [mean, sd]}``,
or ``{choice: [a, b, ...]}``. Each field draws from its own generator,
``SeedSequence([seed, crc32(dotted field path)])``, so a document and seed always resolve to
the same values, and changing one field leaves every other draw as it was.
"""

from __future__ import annotations

import copy
import math
import re
import zlib
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from models.specfile import NestingError, load_yaml

#: The default of a field that must be given.
REQUIRED = object()


class ScenarioError(ValueError):
    """A scenario is malformed. ``str(err)`` is one line: ``FILE: FIELD: what is wrong``."""

    def __init__(self, source: str, field: str, message: str):
        self.source, self.field, self.message = source, field, message
        super().__init__(f"{source}: {field}: {message}" if field else f"{source}: {message}")



@dataclass(frozen=True)
class F:
    """One field: ``kind`` is int, float, str, bool, enum, vec, rate, section, list."""

    kind: str
    default: Any = REQUIRED
    doc: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple = ()
    length: int | None = None
    random: bool = False
    fields: dict | None = None  # for section / list-of-section
    pattern: str | None = None


def vec(n, default=REQUIRED, doc="", *, lo=None, hi=None, random=False):
    """A field of ``n`` numbers."""
    return F("vec", default, doc, lo=lo, hi=hi, length=n, random=random)


class Resolver:
    """Validates a document against the schema and draws its random values. Each field draws
    from its own generator, ``SeedSequence([seed, crc32(field path)])``, so changing one
    field (or making it random) never moves the values drawn for the others."""

    def __init__(self, source: str, seed: int):
        self.source, self.seed = source, seed

    def rng(self, path: str) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([self.seed, zlib.crc32(path.encode())]))

    def fail(self, path, msg):
        raise ScenarioError(self.source, path, msg)

    def section(self, spec: dict, value, path: str) -> dict:
        if value is None:
            value = {}
        if not isinstance(value, dict):
            self.fail(path or "(top level)", f"expected a mapping, got {type(value).__name__}")
        for key in value:
            if key not in spec:
                close = ", ".join(spec)
                self.fail(_join(path, key), f"unknown key (expected one of: {close})")
        return {key: self.field(f, value.get(key, MISSING), _join(path, key)) for key, f in spec.items()}

    def field(self, f: F, value, path: str):
        if value is MISSING:
            if f.kind == "section":
                return self.section(f.fields, {}, path)
            if f.default is REQUIRED:
                self.fail(path, "required field is missing")
            if f.default is None:
                return None
            value = copy.deepcopy(f.default)
        if f.kind == "section":
            return self.section(f.fields, value, path)
        if f.kind == "list":
            if not isinstance(value, list):
                self.fail(path, f"expected a list, got {type(value).__name__}")
            if f.hi is not None and len(value) > f.hi:
                self.fail(path, f"{len(value)} items; at most {f.hi:g}")
            return [self.section(f.fields, item, f"{path}[{i}]") for i, item in enumerate(value)]
        if value is None and f.default is None:
            return None
        if f.random and isinstance(value, dict):
            value = self.draw(f, value, path)
        return self.scalar(f, value, path)

    def draw(self, f: F, spec: dict, path: str):
        if len(spec) != 1 or next(iter(spec)) not in ("uniform", "normal", "choice"):
            self.fail(path, "a random value is {uniform: [lo, hi]}, {normal: [mean, sd]} or {choice: [...]}")
        kind, args = next(iter(spec.items()))
        if not isinstance(args, list) or (kind != "choice" and len(args) != 2) or (kind == "choice" and not args):
            self.fail(f"{path}.{kind}", "expected a list ([lo, hi], [mean, sd] or the choices)")
        rng = self.rng(path)
        if kind == "choice":
            return copy.deepcopy(args[int(rng.integers(len(args)))])
        a = [self.scalar(F("vec" if f.kind == "vec" else "float", length=f.length), x, f"{path}.{kind}[{i}]") for i, x in enumerate(args)]
        lo, hi = np.asarray(a[0], float), np.asarray(a[1], float)
        with np.errstate(over="ignore", invalid="ignore"):
            if kind == "uniform":
                if np.any(hi < lo):
                    self.fail(f"{path}.uniform", "upper bound is below the lower bound")
                if not np.all(np.isfinite(hi - lo)):
                    self.fail(f"{path}.uniform", "the range is too wide to draw from (its width overflows)")
                out = rng.uniform(lo, hi)
            else:
                if np.any(hi < 0):
                    self.fail(f"{path}.normal", "standard deviation must be >= 0")
                out = rng.normal(lo, hi)
        if not np.all(np.isfinite(out)):
            self.fail(f"{path}.{kind}", "the drawn value is not a finite number")
        if f.kind == "int":
            return int(np.round(out))
        return out.tolist() if f.kind == "vec" else float(out)

    def scalar(self, f: F, value, path: str):
        k = f.kind
        if k == "bool":
            if not isinstance(value, bool):
                self.fail(path, f"expected true or false, got {value!r}")
            return value
        if k == "str":
            if not isinstance(value, str):
                self.fail(path, f"expected a string, got {type(value).__name__}")
            if f.pattern and not re.fullmatch(f.pattern, value):
                self.fail(path, f"{value!r} is not a valid name (letters, digits, '_', '-', '.')")
            return value
        if k == "enum":
            if value not in f.choices:
                self.fail(path, f"{value!r} is not one of: {', '.join(map(str, f.choices))}")
            return value
        if k == "vec":
            if not isinstance(value, (list, tuple)) or (f.length and len(value) != f.length):
                self.fail(path, f"expected a list of {f.length} numbers, got {value!r}")
            return [self.number(f, x, f"{path}[{i}]") for i, x in enumerate(value)]
        if k == "mapping":
            if not isinstance(value, dict):
                self.fail(path, f"expected a mapping of names to numbers, got {value!r}")
            return {str(key): self.number(F("float"), v, f"{path}.{key}") for key, v in value.items()}
        if k == "rate":
            if isinstance(value, str):
                try:
                    value = float(Fraction(value.replace(" ", "")))
                except (ValueError, ZeroDivisionError):
                    self.fail(path, f"expected a number or a fraction like 1/960, got {value!r}")
            return self.number(F("float", lo=f.lo, hi=f.hi, lo_open=f.lo_open), value, path)
        return self.number(f, value, path)

    def number(self, f: F, value, path: str):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, f"expected a number, got {value!r}")
        if isinstance(value, int) and abs(value) > 2**63:
            self.fail(path, f"{str(value)[:20]}... is out of range (at most 2**63 in size)")
        if f.kind == "int":
            if isinstance(value, float) and not value.is_integer():
                self.fail(path, f"expected an integer, got {value!r}")
            value = int(value)
        else:
            value = float(value)
        if not math.isfinite(value):
            self.fail(path, f"expected a finite number, got {value!r}")
        if f.lo is not None and (value < f.lo or (f.lo_open and value == f.lo)):
            self.fail(path, f"{value!r} is out of range (must be {'>' if f.lo_open else '>='} {f.lo:g})")
        if f.hi is not None and value > f.hi:
            self.fail(path, f"{value!r} is out of range (must be <= {f.hi:g})")
        return value


class _Missing:
    pass


#: What :meth:`Resolver.field` is given for a key the document does not have.
MISSING = _Missing()


def _join(path, key):
    return f"{path}.{key}" if path else str(key)


def apply_overrides(raw: dict, overrides: list[str], source: str = "--set") -> dict:
    """Apply ``key.path=value`` overrides to a raw scenario document (a deep copy)."""
    raw = copy.deepcopy(raw) if raw is not None else {}
    for item in overrides or []:
        if "=" not in item:
            raise ScenarioError(source, item, "an override is KEY.PATH=VALUE")
        key, text = item.split("=", 1)
        try:
            value = load_yaml(text)
        except NestingError as e:
            raise ScenarioError(source, key, f"value is {e}") from None
        except yaml.YAMLError as e:
            raise ScenarioError(source, key, f"value is not valid YAML: {getattr(e, 'problem', None) or e.__class__.__name__}") from None
        parts = key.strip().split(".")
        node = raw
        for j, part in enumerate(parts):
            last = j == len(parts) - 1
            if isinstance(node, list):
                if not (part.isascii() and part.isdigit()) or int(part) >= len(node):
                    raise ScenarioError(source, key, f"{part!r} is not an index of a list of {len(node)}")
                idx = int(part)
                if last:
                    node[idx] = value
                else:
                    node = node[idx]
            elif isinstance(node, dict):
                if last:
                    node[part] = value
                else:
                    if node.get(part) is None:
                        node[part] = {}
                    node = node[part]
            else:
                raise ScenarioError(source, key, f"{'.'.join(parts[:j])} is not a mapping or list")
    return raw


def read_yaml(path: str | Path, what: str = "scenario file"):
    """Parse a YAML file; a missing file or a syntax error raises ScenarioError naming the
    file (and the line and column of the error)."""
    path = Path(path)
    source = str(path)
    if not path.is_file():
        raise ScenarioError(source, "", f"{what} not found" if not path.exists() else f"{what} is not a file")
    try:
        return load_yaml(path.read_text())
    except NestingError as e:
        raise ScenarioError(source, "", str(e)) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "(unknown position)"
        problem = getattr(e, "problem", None) or e.__class__.__name__
        raise ScenarioError(source, where, f"not valid YAML: {problem}") from None
    except UnicodeDecodeError:
        raise ScenarioError(source, "", "not a text file") from None
