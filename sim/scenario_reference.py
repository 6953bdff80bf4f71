"""The reference page of every scenario field (docs/SCENARIO_FIELDS.md), generated from
:data:`sim.scenario.SCHEMA` so it cannot drift from what the validator accepts
(tests/test_scenario_reference.py compares the page with this output)::

    python -m sim.scenario_reference > docs/SCENARIO_FIELDS.md
"""

from __future__ import annotations

import json

from .scenario import MAX_FRAMES, MAX_OBJECTS, MAX_PHYSICS_STEPS, SCHEMA, SCHEMA_VERSION, STREAMS
from .schema import REQUIRED, F


def _default(f: F) -> str:
    if f.default is REQUIRED:
        return "**required**"
    if f.default is None:
        return "none"
    return "`" + json.dumps(f.default) + "`"


def _range(f: F) -> str:
    if f.kind == "enum":
        return ", ".join(f"`{c}`" for c in f.choices)
    if f.kind == "list":
        return f"at most {f.hi:g} items" if f.hi is not None else ""
    if f.kind == "str" and f.pattern:
        return f"pattern `{f.pattern}`"
    if f.lo is None and f.hi is None:
        return ""
    lo = "" if f.lo is None else f"{'>' if f.lo_open else '>='} {f.lo:g}"
    hi = "" if f.hi is None else f"<= {f.hi:g}"
    return ", ".join(x for x in (lo, hi) if x)


def _type(f: F) -> str:
    if f.kind == "vec":
        return f"{f.length} numbers" if f.length else "numbers"
    if f.kind == "rate":
        return "number or fraction"
    if f.kind == "list":
        return "list of sections" if f.fields else "list"
    return f.kind


def rows(spec: dict, prefix: str = ""):
    """(path, type, default, range, random, meaning) of every field, depth first."""
    for key, f in spec.items():
        path = f"{prefix}{key}"
        if f.kind == "section":
            if f.doc:
                yield path, "section", "", "", "", f.doc
            yield from rows(f.fields, path + ".")
        elif f.kind == "list" and f.fields:
            yield path, _type(f), _default(f), _range(f), "", f.doc
            yield from rows(f.fields, path + "[i].")
        else:
            yield path, _type(f), _default(f), _range(f), "yes" if f.random else "", f.doc


def markdown() -> str:
    out = ["# Scenario fields", "",
           "Generated from `sim/scenario.py` (`SCHEMA`) by `python -m sim.scenario_reference`; do not edit.",
           f"A scenario file is a YAML mapping with `schema_version: {SCHEMA_VERSION}`. A field marked *random* takes "
           "a value or a distribution: `{uniform: [lo, hi]}`, `{normal: [mean, sd]}` or `{choice: [a, b, ...]}`, "
           "drawn from the scenario's seed (one generator per field). `grasp-testbed validate FILE` checks a "
           "file and prints it resolved.", "",
           f"Bounds on a whole scenario: at most {MAX_FRAMES} camera frames, {MAX_PHYSICS_STEPS:.0e} physics steps "
           f"and {MAX_OBJECTS} objects; YAML documents are at most 1 MB, nested at most 32 levels, and a key may "
           "not be given twice. Named random streams for everything else that is random: "
           + ", ".join(f"`{k}`" for k in STREAMS) + ".", "",
           "| field | type | default | range | random | meaning |", "|---|---|---|---|---|---|"]
    for path, typ, default, rng, random, doc in rows(SCHEMA):
        doc = doc.replace("|", "\\|")
        out.append(f"| `{path}` | {typ} | {default} | {rng.replace('|', chr(92) + '|')} | {random} | {doc} |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    print(markdown(), end="")
