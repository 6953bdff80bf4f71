"""Shared by the benchmark scripts: their environment, and their sections of BENCHMARKS.md
(each script owns one section, opened by its marker comment ``<!-- bench_NAME -->`` and
running to the next marker or the end of the file).

The scripts run as ``python bench/NAME.py``, so this folder is on ``sys.path`` and
``import benchmd`` comes first, before NumPy: :func:`environment` must set the thread
counts before any BLAS library starts.
"""

from __future__ import annotations

import os
from pathlib import Path


def environment(one_core: bool = False):
    """Headless OpenGL for MuJoCo and PyOpenGL (EGL unless the caller chose), and with
    ``one_core`` BLAS and OpenMP held to one thread (figures quoted "on one core")."""
    if one_core:
        for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[v] = "1"
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])


def replace_section(path, mark: str, lines: list[str]) -> Path:
    """Put ``lines`` (starting with ``mark``) in place of the file's section ``mark``, or at
    its end when there is none; every other section stays as it is."""
    path = Path(path)
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    tail = ""
    if mark in text:
        start = text.index(mark)
        nxt = text.find("<!-- bench_", start + len(mark))
        tail = text[nxt:] if nxt >= 0 else ""
        text = text[:start]
    parts = [text.rstrip(), "\n".join(lines).strip()] + ([tail.strip()] if tail.strip() else [])
    path.write_text("\n\n".join(parts) + "\n")
    return path


def section_blocks(path, mark: str) -> dict[str, list[str]]:
    """The file's section ``mark`` split at its ``### `` headings: heading line -> the block's
    lines (heading included, up to the next heading or the section's end); empty when the
    file or the section is missing. For a script that reruns only some parts of its section
    and keeps the others' text as measured."""
    path = Path(path)
    text = path.read_text() if path.exists() else ""
    if mark not in text:
        return {}
    start = text.index(mark)
    end = text.find("<!-- bench_", start + len(mark))
    blocks: dict[str, list[str]] = {}
    key = None
    for line in text[start:end if end >= 0 else len(text)].splitlines():
        if line.startswith("### "):
            key = line
            blocks[key] = []
        if key is not None:
            blocks[key].append(line)
    return blocks


def reusable(seq_dir) -> bool:
    """Whether a sequence a benchmark generated earlier can stand for a fresh one: it is
    complete (its manifest verifies) and made by this generator version (an older one renders
    differently: its figures would be of another testbed)."""
    import json
    from pathlib import Path

    from sim.dataset import verify
    from sim.simulate import GENERATOR_VERSION

    seq_dir = Path(seq_dir)
    if not seq_dir.is_dir() or verify(seq_dir):
        return False
    try:
        return json.loads((seq_dir / "meta.json").read_text()).get("generator_version", 1) == GENERATOR_VERSION
    except (OSError, ValueError):
        return False


def machine_line() -> str:
    """The machine a section's figures come from (architecture, cores, Python)."""
    import platform

    return f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}."


def saved_main(mark: str, saved, run, render, add_arguments=None):
    """The main of a benchmark that saves its figures: ``--append`` (BENCHMARKS.md), ``-j``,
    ``--render-only`` (rebuild the section from ``saved`` without running), and what
    ``add_arguments(parser)`` adds; ``run(args) -> dict`` (timed into ``wall_s`` and saved as
    JSON), ``render(doc, args) -> lines`` (the section, starting with ``mark``)."""
    import argparse
    import json
    import sys
    import time

    repo = Path(__file__).resolve().parent.parent
    ap = argparse.ArgumentParser()
    ap.add_argument("--append", default=str(repo / "BENCHMARKS.md"))
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--render-only", action="store_true", help="rebuild the section from the saved figures")
    if add_arguments:
        add_arguments(ap)
    a = ap.parse_args()
    sys.path.insert(0, str(repo))
    saved = Path(saved)
    saved.parent.mkdir(parents=True, exist_ok=True)
    if not a.render_only:
        t0 = time.perf_counter()
        doc = run(a)
        doc["wall_s"], doc["jobs"] = time.perf_counter() - t0, a.jobs
        saved.write_text(json.dumps(doc, indent=1))
    doc = json.loads(saved.read_text())
    print(f"appended to {replace_section(a.append, mark, render(doc, a))}")


def saved_main_in(mark: str, default_out, saved_name: str, run, render, add_arguments=None):
    """:func:`saved_main` for a benchmark with an ``--output`` folder (default ``default_out``)
    that holds its work and its saved figures (``saved_name`` in it)."""
    import argparse

    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--output", default=str(default_out))
    known, _ = pre.parse_known_args()

    def arguments(ap):
        ap.add_argument("--output", default=str(default_out), help=f"the benchmark's folder (default {default_out})")
        if add_arguments:
            add_arguments(ap)

    saved_main(mark, Path(known.output) / saved_name, run, render, arguments)
