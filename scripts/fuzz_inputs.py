#!/usr/bin/env python3
"""Feed malformed scenario files, set files, overrides and model files to the command line and
count how it answers.

Every variant is derived, by a seeded generator, from a shipped scenario or set file: a field
set to a value of the wrong type or an extreme one, a key removed or misspelt or given twice,
a distribution with absurd bounds, deep nesting, a truncated or binary file, a referenced file
(BVH, keypoint mapping, object MJCF) replaced by garbage, a set whose case names or grid
values are paths, overrides that ask for enormous scenes. Each runs in-process through
``grasp-testbed validate`` (a dry run: resolve, and for scenarios build the MuJoCo scene), set
variants whose names could escape also through ``generate-set`` on a one-frame scene, with a
time limit. Outcomes:

- ``clean``: exit status 2 and one line ``grasp-testbed: error: ...`` naming the file (or the
  ``--set`` override) it is about;
- ``accepted``: exit status 0; counted as ``silent`` when the variant is invalid by
  construction (an unknown or duplicate key, a value of the wrong type, a path as a name);
- ``traceback``: an exception escaped the command line, or its error was not one line;
- ``hang``: it ran past the time limit;
- ``escape``: a file was written outside the output folder.

::

    python scripts/fuzz_inputs.py --variants 10000 --seed 0      # the full run (about 6 minutes)
    python scripts/fuzz_inputs.py --variants 300 --report out.json

tests/test_fuzz.py runs a few hundred variants in ``make test``.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import os
import random
import shutil
import signal
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

#: Values that no typed field of the schema accepts.
WRONG_TYPE = ["abc", [1, 2, 3, 4, 5, 6, 7], {"unexpected": 1}, True, [[1]], {"uniform": "x"}]
#: Values that may or may not be accepted depending on the field (range checks).
EXTREME = [None, 0, -1, 1e308, -1e308, 1e-320, float("inf"), 2**70, "", [], {}, "1/0", "2020-01-01",
           {"uniform": [-1e308, 1e308]}, {"normal": [0, 1e308]}, {"uniform": [5, 1]}, {"choice": []},
           {"uniform": [1]}, {"normal": [1, -1]}, {"choice": [1, "a", None]}, 0.5, 7, -0.0, "1e-320"]
HUGE_OVERRIDES = [
    ["objects=" + json.dumps([{"type": "box", "position_m": [0, 0, 1]}] * 100000)],
    ["physics_dt_s=1e-20"], ["camera_fps=1e-320"], ["duration_s=3600", "camera_fps=1000"],
    ["rig.size_px=[100000,100000]"], ["rig.size_px=[1,1]"], ["scene.background.clutter_count=10000000"],
    ["sensor_hz=1e-300"], ["physics_dt_s=1/0"], ["rig.focal_px=1e-300"], ["rig.baseline_m=1e300"],
    ["subject.others=" + json.dumps([{"person": 1}] * 50)],
]
PATH_NAMES = ["../escape", "/abs", "a/b", "", "..", ".", "x" * 300, "bad name", "ok\nname", "c:\\x"]


def _leaves(node, path=()):
    """Every (path, value) of a parsed document (mappings and lists walked)."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaves(v, path + (i,))
    yield path, node


def _set(doc, path, value):
    node = doc
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


def _delete(doc, path):
    node = doc
    for p in path[:-1]:
        node = node[p]
    del node[path[-1]]


def _dump(doc) -> str:
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)


class Variant:
    def __init__(self, kind, text, what, invalid=False, overrides=(), files=None, escape_check=False):
        self.kind, self.text, self.what, self.invalid = kind, text, what, invalid
        self.overrides, self.files, self.escape_check = list(overrides), dict(files or {}), escape_check


def _scenario_variants(rng: random.Random, path: Path, raw_text: str, doc: dict):
    leaves = [(p, v) for p, v in _leaves(doc) if p]
    mappings = [p for p, v in _leaves(doc) if isinstance(v, dict)]
    ops = ["wrong_type", "extreme", "delete", "unknown_key", "duplicate_key", "deep", "truncate", "binary",
           "huge", "bad_bvh", "bad_mapping", "bad_mjcf", "not_mapping", "tab", "alias_bomb"]
    op = rng.choice(ops)
    d = copy.deepcopy(doc)
    if op == "wrong_type" and leaves:
        p, old = rng.choice(leaves)
        _set(d, p, rng.choice(WRONG_TYPE))
        # invalid by construction where the field holds a number or a list of numbers (a string
        # field may well take "abc", a list item may be a free-form value)
        numeric = isinstance(old, (int, float)) and not isinstance(old, bool) or (
            isinstance(old, list) and old and all(isinstance(x, (int, float)) for x in old))
        return Variant("scenario", _dump(d), f"{op} {'.'.join(map(str, p))}",
                       invalid=numeric and not isinstance(p[-1], int) and "joints_deg" not in p)
    if op == "extreme" and leaves:
        p, _ = rng.choice(leaves)
        _set(d, p, rng.choice(EXTREME))
        return Variant("scenario", _dump(d), f"{op} {'.'.join(map(str, p))}")
    if op == "delete" and leaves:
        p, _ = rng.choice(leaves)
        _delete(d, p)
        return Variant("scenario", _dump(d), f"{op} {'.'.join(map(str, p))}")
    if op == "unknown_key":
        p = rng.choice(mappings)
        node = d
        for k in p:
            node = node[k]
        node["typo_" + rng.choice(["seed", "size", "color", "x"])] = 1
        return Variant("scenario", _dump(d), f"{op} at {'.'.join(map(str, p)) or '(top)'}",
                       invalid=not any(k in ("joints_deg",) for k in p))
    if op == "duplicate_key":
        return Variant("scenario", raw_text.rstrip("\n") + "\nseed: 5\nseed: 6\n", op, invalid=True)
    if op == "deep":
        depth = rng.choice([50, 500, 5000, 50000])
        return Variant("scenario", raw_text + f"\ndescription: {'[' * depth}{']' * depth}\n", f"{op} {depth}",
                       invalid=True)
    if op == "truncate":
        cut = rng.randrange(max(1, len(raw_text)))
        return Variant("scenario", raw_text[:cut], f"{op} at {cut}")
    if op == "binary":
        return Variant("scenario", bytes(rng.randrange(256) for _ in range(rng.randrange(1, 400))), op, invalid=True)
    if op == "huge":
        return Variant("scenario", raw_text, op, overrides=rng.choice(HUGE_OVERRIDES))
    if op == "bad_bvh":
        d.setdefault("subject", {})
        d["subject"].update(type="humanoid", motions=[{"type": "bvh", "file": "motion.bvh", "duration_s": 1.0}])
        d["subject"].pop("grasp", None), d["subject"].pop("motion", None), d["subject"].pop("posture", None)
        d["subject"].pop("participant", None), d["subject"].pop("joints_deg", None)
        junk = rng.choice([b"\x00\xff\xfe" * 50, b"HIERARCHY\nROOT Hips\n{", "HIERARCHY\n\u00e9\u00e9".encode("latin-1"), b""])
        return Variant("scenario", _dump(d), op, invalid=True, files={"motion.bvh": junk})
    if op == "bad_mapping":
        d.setdefault("subject", {})
        d["subject"].update(type="humanoid", model="mapping.yaml")
        for k in ("grasp", "motion", "posture", "participant", "joints_deg"):
            d["subject"].pop(k, None)
        junk = rng.choice([b"\x89PNG\r\n\x1a\n\x00\x00", b"model: [", b"root: 5\n", "\u00ff".encode("latin-1") * 20])
        return Variant("scenario", _dump(d), op, invalid=True, files={"mapping.yaml": junk})
    if op == "bad_mjcf":
        d["objects"] = [{"type": "mjcf", "file": "obj.xml", "position_m": [0, 0, 1]}]
        if isinstance(d.get("subject"), dict) and isinstance(d["subject"].get("grasp"), dict):
            d["subject"]["grasp"] = {"type": "none"}
        junk = rng.choice([b"<mujoco><worldbody/></mujoco>", b"<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>",
                           b"<mujoco>", b"\x00\x01", b"<mujoco><worldbody><body><body/></body><body/></worldbody></mujoco>"])
        return Variant("scenario", _dump(d), op, invalid=True, files={"obj.xml": junk})
    if op == "alias_bomb":
        levels = rng.choice([3, 10, 20])
        text = "a0: &a0 [1, 2, 3]\n" + "".join(f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 10)}]\n" for k in range(1, levels))
        nested = "".join("  " + ln + "\n" for ln in text.splitlines())
        return Variant("scenario", raw_text.rstrip("\n") + "\nextra:\n" + nested, f"{op} {levels}", invalid=True)
    if op == "not_mapping":
        return Variant("scenario", rng.choice(["- 1\n- 2\n", "just text\n", "42\n", "null\n"]), op, invalid=True)
    return Variant("scenario", raw_text.replace("\n  ", "\n\t", 1), "tab")


def _set_variants(rng: random.Random, path: Path, doc: dict, tiny_base: str):
    d = copy.deepcopy(doc)
    d["base"] = tiny_base
    op = rng.choice(["case_name", "grid_value", "cases_type", "date", "dup_case", "grid_type", "huge_range",
                     "unknown", "extreme_value", "no_cases"])
    if op == "case_name":
        d["cases"] = [{"name": rng.choice(PATH_NAMES), "set": {}}]
        d.pop("grid", None)
        return Variant("set", _dump(d), op, invalid=True, escape_check=True)
    if op == "grid_value":
        d["cases"] = [{"name": "c", "set": {}}]
        d["grid"] = {"description": [rng.choice(["../up", "a/b", "/abs"])]}
        # valid: a grid value that is no plain word names its sequence by its position instead
        return Variant("set", _dump(d), op, escape_check=True)
    if op == "cases_type":
        d["cases"] = rng.choice([5, "x", [5], [{"set": {}}], [{"name": "a", "set": 3}]])
        return Variant("set", _dump(d), op, invalid=True)
    if op == "date":
        d[rng.choice(["name", "description", "schema_version"])] = "DATE"
        return Variant("set", _dump(d).replace("DATE", "2020-01-01"), op)
    if op == "dup_case":
        d["cases"] = [{"name": "a", "set": {}}, {"name": "a", "set": {}}]
        d.pop("grid", None)
        return Variant("set", _dump(d), op, invalid=True)
    if op == "grid_type":
        d["grid"] = rng.choice([5, [1, 2], {"seed": 5}, {"seed": []}, {"seed": {"range": -1}}])
        return Variant("set", _dump(d), op, invalid=True)
    if op == "huge_range":
        d["grid"] = {"seed": {"range": rng.choice([10**7, 10**9])}}
        return Variant("set", _dump(d), op)
    if op == "unknown":
        d["casez"] = []
        return Variant("set", _dump(d), op, invalid=True)
    if op == "extreme_value":
        d["cases"] = [{"name": "c", "set": {rng.choice(["duration_s", "camera_fps", "seed"]): rng.choice(EXTREME)}}]
        d.pop("grid", None)
        return Variant("set", _dump(d), op)
    d.pop("cases", None)
    d.pop("grid", None)
    d["name"] = rng.choice(PATH_NAMES)
    return Variant("set", _dump(d), op, invalid=True, escape_check=True)


TINY_BASE = {"schema_version": 1, "name": "tiny", "duration_s": 0.04, "camera_fps": 25, "physics_dt_s": "1/500",
             "sensor_hz": 25, "rig": {"preset": "grasp-lab", "size_px": [32, 24], "focal_px": 40.0, "position_m": [-0.95, 0.0, 1.3],
                     "look_at_m": [0.0, 0.0, 0.8]},
             "scene": {"table": {"enabled": False}}}


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout()


def run_variant(v: Variant, work: Path, timeout_s: float) -> tuple[str, str]:
    """(outcome, detail) of one variant (module docstring)."""
    from sim import cli

    for name, data in v.files.items():
        (work / name).write_bytes(data)
    src = work / ("set.yaml" if v.kind == "set" else "scenario.yaml")
    src.write_bytes(v.text if isinstance(v.text, bytes) else v.text.encode())
    out_dir = work / "out"
    before = {p for p in work.parent.rglob("*")} | {work / name for name in v.files} | {src}
    argv = ["validate", str(src)] + [a for o in v.overrides for a in ("--set", o)]
    runs = [argv] + ([["generate-set", str(src), "-o", str(out_dir)]] if v.escape_check else [])
    outcome, detail = "accepted", ""
    old = signal.signal(signal.SIGALRM, _alarm)
    try:
        for args in runs:
            err, out = io.StringIO(), io.StringIO()
            signal.setitimer(signal.ITIMER_REAL, timeout_s)
            try:
                with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
                    rc = cli.main(args)
            except _Timeout:
                return "hang", " ".join(args[:1])
            except SystemExit as e:  # argparse
                rc = e.code
            except BaseException as e:  # noqa: BLE001 (an escaped exception is what we count)
                return "traceback", f"{type(e).__name__}: {str(e)[:200]}"
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
            lines = [ln for ln in err.getvalue().splitlines() if ln.startswith("grasp-testbed: error:")]
            if rc == 0:
                continue
            if rc != 2 or len(lines) != 1:
                return "traceback", f"exit {rc}: {err.getvalue()[-300:]}"
            msg = lines[0]
            if str(src) not in msg and src.name not in msg and "--set" not in msg and str(work) not in msg:
                return "unnamed", msg[:300]
            outcome, detail = "clean", msg[:300]
            break
    finally:
        signal.signal(signal.SIGALRM, old)
    after = {p for p in work.parent.rglob("*")}
    # the only new paths allowed: the output folder and what is inside it, and (the hidden
    # partial folder) its sibling ``.out.partial`` while a generation runs
    allowed = (out_dir, out_dir.parent / f".{out_dir.name}.partial")
    outside = [p for p in after - before if not any(p == a or a in p.parents for a in allowed)]
    if outside:
        return "escape", ", ".join(str(p) for p in outside[:3])
    if outcome == "accepted" and v.invalid:
        return "silent", v.what
    return outcome, detail


def _absolute_refs(doc: dict, base: Path) -> dict:
    """The document with its file references (external model, BVH motions, object MJCF) made
    absolute, so that a variant written elsewhere still finds them."""
    d = copy.deepcopy(doc)
    subj = d.get("subject") or {}
    if subj.get("model"):
        subj["model"] = str((base / subj["model"]).resolve())
    for m in subj.get("motions") or []:
        if isinstance(m, dict) and m.get("file"):
            m["file"] = str((base / m["file"]).resolve())
    for o in d.get("objects") or []:
        if isinstance(o, dict) and o.get("file"):
            o["file"] = str((base / o["file"]).resolve())
    return d


def variants(n: int, seed: int):
    rng = random.Random(seed)
    scen, sets = [], []
    for f in sorted((REPO / "scenarios").rglob("*.yaml")):
        doc = yaml.safe_load(f.read_text())
        if doc.get("kind") == "set":
            sets.append((f, None, doc))
        else:
            doc = _absolute_refs(doc, f.parent)
            scen.append((f, _dump(doc), doc))
    for i in range(n):
        if rng.random() < 0.8:
            f, text, doc = rng.choice(scen)
            v = _scenario_variants(rng, f, text, doc)
        else:
            f, _, doc = rng.choice(sets)
            v = _set_variants(rng, f, doc, "base.yaml")
            v.files["base.yaml"] = _dump(TINY_BASE).encode()
        v.what = f"{f.relative_to(REPO)}: {v.what}"
        yield v


def _limit_memory(gib: float):
    """Cap this process's address space, so that a variant asking for an enormous scene fails
    with MemoryError (counted) instead of taking the machine down."""
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    want = int(gib * 2**30)
    if hard == resource.RLIM_INFINITY or want < hard:
        resource.setrlimit(resource.RLIMIT_AS, (want, hard))


def fuzz(n: int, seed: int = 0, timeout_s: float = 20.0, progress=None, memory_gib: float | None = 12.0) -> dict:
    if memory_gib:
        _limit_memory(memory_gib)
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
    counts, examples = Counter(), {}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for i, v in enumerate(variants(n, seed)):
            work = Path(tmp) / "root" / f"v{i}"
            work.mkdir(parents=True)
            outcome, detail = run_variant(v, work, timeout_s)
            shutil.rmtree(Path(tmp) / "root")  # each variant starts from an empty root (and the scan stays small)
            counts[outcome] += 1
            examples.setdefault(outcome, []).append(f"{v.what} -> {detail}")
            if progress and (i + 1) % 50 == 0:
                progress(i + 1, n, counts)
    return {"variants": n, "seed": seed, "seconds": round(time.perf_counter() - t0, 1), "counts": dict(counts),
            "examples": {k: v[:15] for k, v in examples.items()}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variants", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds a variant may take before it counts as a hang")
    ap.add_argument("--report", help="write the counts and examples as JSON here")
    a = ap.parse_args(argv)
    rep = fuzz(a.variants, a.seed, a.timeout,
               progress=lambda i, n, c: print(f"{i}/{n} {dict(c)}", file=sys.stderr, flush=True))
    print(json.dumps({k: rep[k] for k in ("variants", "seed", "seconds", "counts")}))
    for k in ("traceback", "hang", "escape", "silent", "unnamed"):
        for e in rep["examples"].get(k, [])[:5]:
            print(f"{k}: {e}")
    if a.report:
        Path(a.report).write_text(json.dumps(rep, indent=1))
    bad = sum(rep["counts"].get(k, 0) for k in ("traceback", "hang", "escape", "silent", "unnamed"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
