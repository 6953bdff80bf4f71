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
