"""BENCHMARKS.md sections: each benchmark script owns one section, opened by its marker
comment (``<!-- bench_NAME -->``) and running to the next marker or the end of the file."""

from __future__ import annotations

from pathlib import Path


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
