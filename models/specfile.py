"""Checked reading of model-specification files (models/*/..._spec.yaml): numbers and lists
of numbers with ranges, and YAML mappings; every error names the file and the field."""

from __future__ import annotations

import re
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


#: How deeply a YAML document of the testbed may nest (a scenario needs about 6 levels).
MAX_YAML_DEPTH = 32
#: How long a YAML document of the testbed may be, in characters (the largest shipped file is
#: 5 kB; PyYAML takes about 5 s a megabyte, so a bound keeps a runaway file from looking like a hang).
MAX_YAML_BYTES = 1_000_000
#: How many values (scalars, lists, mappings) a document may expand into, aliases followed.
MAX_YAML_VALUES = 200_000


class StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader, stricter: a key given twice in one mapping is an error (PyYAML
    would keep the last silently), and dates stay strings (``2020-01-01`` is not a
    ``datetime.date`` that no field takes). And kinder: ``1e-3`` is a number, as in YAML 1.2
    and JSON (PyYAML's YAML 1.1 rules read it as a string unless written ``1.0e-3``)."""


StrictLoader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag != "tag:yaml.org,2002:timestamp"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
#: Floats in exponent notation without a dot (``1e-3``), which YAML 1.1 reads as strings.
_EXP_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$")
StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", _EXP_FLOAT, list("-+0123456789."))


class StrictDumper(yaml.SafeDumper):
    """The dumper that matches :class:`StrictLoader`: a string that the loader would read as a
    number (``"1e3"``) is written quoted, so a dumped document reads back as it was."""


StrictDumper.add_implicit_resolver("tag:yaml.org,2002:float", _EXP_FLOAT, list("-+0123456789."))


def dump_yaml(doc) -> str:
    """YAML text of ``doc`` (keys in their order) that :func:`load_yaml` reads back unchanged."""
    return yaml.dump(doc, Dumper=StrictDumper, sort_keys=False)


def _construct_mapping(loader, node, deep=False):
    seen = set()
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":  # ``<<: *anchor`` merges; its keys may be overridden
            continue
        key = loader.construct_object(key_node, deep=True)
        try:
            dup = key in seen
        except TypeError:  # an unhashable key: the base constructor says so
            break
        if dup:
            raise yaml.constructor.ConstructorError(None, None, f"the key {key!r} is given twice", key_node.start_mark)
        seen.add(key)
    return loader.construct_mapping_base(node, deep=deep)


StrictLoader.construct_mapping_base = yaml.SafeLoader.construct_mapping
StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


class NestingError(ValueError):
    """A YAML document nested more deeply than :data:`MAX_YAML_DEPTH`, longer than
    :data:`MAX_YAML_BYTES` characters, or expanding (through aliases) into more than
    :data:`MAX_YAML_VALUES` values."""


def load_yaml(text: str):
    """Parse YAML text with :class:`StrictLoader`; raises ``yaml.YAMLError`` for bad syntax or a
    duplicate key, :class:`NestingError` for a document nested too deeply or longer than
    :data:`MAX_YAML_BYTES`."""
    if len(text) > MAX_YAML_BYTES:
        raise NestingError(f"{len(text)} characters; a document of the testbed is at most {MAX_YAML_BYTES}")
    try:
        doc = yaml.load(text, Loader=StrictLoader)  # noqa: S506 (a SafeLoader subclass)
    except RecursionError:
        raise NestingError(f"nested more deeply than {MAX_YAML_DEPTH} levels") from None
    stack, visited = [(doc, 1)], 0
    while stack:
        node, depth = stack.pop()
        visited += 1
        if visited > MAX_YAML_VALUES:  # aliases (``*name``) can expand a small file enormously
            raise NestingError(f"expands into more than {MAX_YAML_VALUES} values (through aliases?)")
        if depth > MAX_YAML_DEPTH:
            raise NestingError(f"nested more deeply than {MAX_YAML_DEPTH} levels")
        if isinstance(node, dict):
            stack.extend((v, depth + 1) for v in node.values())
        elif isinstance(node, list):
            stack.extend((v, depth + 1) for v in node)
    return doc


def read_text(path, what: str, err=ValueError, kind: str = "text") -> str:
    """The text of ``path``; ``err`` (naming the file and ``what`` it should be) when it is
    missing, a folder, or not text (``kind`` says what text: "YAML", "BVH")."""
    path = Path(path)
    try:
        return path.read_text()
    except FileNotFoundError:
        raise err(f"{path}: {what} not found") from None
    except IsADirectoryError:
        raise err(f"{path}: {what} is a folder, not a file") from None
    except UnicodeDecodeError:
        raise err(f"{path}: not a text file (a {what} is {kind})") from None


def read_mapping(path, what: str, err=ValueError) -> dict:
    """The YAML mapping in ``path`` (``what`` names the kind of file in errors)."""
    path = Path(path)
    text = read_text(path, what, err, "YAML")
    try:
        raw = load_yaml(text)
    except NestingError as e:
        raise err(f"{path}: {e}") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise err(f"{path}: not valid YAML{where}: {getattr(e, 'problem', None) or e.__class__.__name__}") from None
    if not isinstance(raw, dict):
        raise err(f"{path}: a {what} is a YAML mapping")
    return raw
