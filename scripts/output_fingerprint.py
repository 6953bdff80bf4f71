#!/usr/bin/env python3
"""Fingerprint of what the generator writes for every shipped scenario, to show that a change
of the code's structure left the outputs byte-identical.

For every scenario file under ``scenarios/`` (and, for a set file, its first and last
sequence), it runs ``grasp-testbed generate`` with the duration capped at ``--max-duration``
seconds (so the whole check takes minutes) and records the SHA-256 of every file of the
sequence, as its manifest lists them, in one JSON file. ``meta.json`` is fingerprinted per
top-level entry (``meta.json#scene_extras``, ...), without its ``versions`` entry (the
package versions, which a refactor of this repository does not change but an upgrade would).
A fingerprint written before that change (one hash for the whole ``meta.json``) compares
file by file only for the other files::

    python scripts/output_fingerprint.py -o before.json     # on the old tree
    python scripts/output_fingerprint.py -o after.json      # on the new tree
    python scripts/output_fingerprint.py --compare before.json after.json [--allow meta.json#KEY]

``--compare`` prints every entry that differs, is new or is gone, and exits 1 when any does
(other than those given with ``--allow``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _jobs(path: Path, max_duration: float):
    sys.path.insert(0, str(REPO))
    """(name, scenario file, overrides) for a scenario or the first and last sequence of a set."""
    import yaml

    raw = yaml.safe_load(path.read_text())
    cap = f"duration_s={max_duration}"
    if isinstance(raw, dict) and raw.get("kind") == "set":
        from sim.studyset import expand

        _, jobs = expand(path, trials=1)
        for job in {j["name"]: j for j in (jobs[0], jobs[-1])}.values():
            over = list(job["overrides"])
            dur = [o for o in over if o.startswith("duration_s=")]
            base_dur = float(dur[-1].split("=", 1)[1]) if dur else float(yaml.safe_load(Path(job["base"]).read_text())["duration_s"])
            yield f"{path.relative_to(REPO)}:{job['name']}", Path(job["base"]), over + ([cap] if base_dur > max_duration else [])
    else:
        yield str(path.relative_to(REPO)), path, ([cap] if float(raw["duration_s"]) > max_duration else [])


def _file_hashes(seq: Path) -> dict:
    manifest = json.loads((seq / "manifest.json").read_text())["sha256"]
    out = {}
    for rel, digest in sorted(manifest.items()):
        if rel == "meta.json":  # per top-level key, so a comparison says which entry changed
            meta = json.loads((seq / rel).read_text())
            meta.pop("versions", None)
            for key, value in meta.items():
                out[f"meta.json#{key}"] = hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()
            continue
        out[rel] = digest
    return out


def fingerprint(max_duration: float, only: str | None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(REPO))  # this checkout's code, whatever is installed
    result = {}
    scenarios = sorted(REPO.glob("scenarios/**/*.yaml"))
    with tempfile.TemporaryDirectory() as tmp:
        for path in scenarios:
            for name, scenario, overrides in _jobs(path, max_duration):
                if only and only not in name:
                    continue
                out = Path(tmp) / f"seq{len(result)}"
                cmd = [sys.executable, "-m", "sim.cli", "generate", str(scenario), "-o", str(out)]
                for o in overrides:
                    cmd += ["--set", o]
                t0 = time.perf_counter()
                run = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, env=env)
                if run.returncode != 0:
                    result[name] = {"error": (run.stderr.strip().splitlines() or ["?"])[-1]}
                else:
                    result[name] = {"overrides": overrides, "files": _file_hashes(out)}
                print(f"{name}: {time.perf_counter() - t0:.1f} s, "
                      f"{len(result[name].get('files', {}))} files {result[name].get('error', '')}", flush=True)
    return result


def compare(a_path: str, b_path: str, allow=()) -> int:
    """Print what differs between two fingerprints; entries named in ``allow`` (a file, or a
    ``meta.json#key``) may differ. Returns 1 when anything else does."""
    a, b = json.loads(Path(a_path).read_text()), json.loads(Path(b_path).read_text())
    bad = 0
    allowed_seen = set()
    for name in sorted(set(a) | set(b)):
        if name not in a or name not in b:
            print(f"{name}: only in {'the first' if name in a else 'the second'}")
            bad += 1
            continue
        fa, fb = a[name].get("files", a[name]), b[name].get("files", b[name])
        changed = sorted(k for k in set(fa) & set(fb) if fa[k] != fb[k])
        added, removed = sorted(set(fb) - set(fa)), sorted(set(fa) - set(fb))
        allowed_seen |= {k for k in changed + added + removed if k in allow}
        changed, added, removed = ([k for k in ks if k not in allow] for ks in (changed, added, removed))
        if changed or added or removed:
            bad += 1
            print(f"{name}: " + "; ".join(f"{what}: {', '.join(ks[:6])}{' ...' if len(ks) > 6 else ''}"
                                          for what, ks in (("differ", changed), ("new", added), ("gone", removed)) if ks))
    n = len(set(a) | set(b))
    print(f"{n - bad} of {n} sequences identical" + (f" (allowed to differ: {', '.join(sorted(allowed_seen))})"
                                                     if allowed_seen else ""))
    return 1 if bad else 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--output", help="write the fingerprint JSON here")
    ap.add_argument("--max-duration", type=float, default=2.0, help="cap on each sequence's duration_s (default 2)")
    ap.add_argument("--only", help="only scenarios whose name contains this")
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"), help="compare two fingerprint files")
    ap.add_argument("--allow", action="append", default=[], metavar="ENTRY",
                    help="with --compare: an entry that may differ (a file, or meta.json#KEY); repeatable")
    args = ap.parse_args(argv)
    if args.compare:
        return compare(*args.compare, allow=set(args.allow))
    if not args.output:
        ap.error("give -o OUTPUT or --compare A B")
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
    fp = fingerprint(args.max_duration, args.only)
    Path(args.output).write_text(json.dumps(fp, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
