"""A tracker in another process (its own environment, any language), spoken to through the
frame protocol: JSON lines on its standard input and output (FORMAT.md, "The frame protocol").

The harness starts the command (``track --tracker-cmd 'CMD'``) and sends one JSON object per
line; the program answers each with one JSON object per line (anything else it prints must go to
its standard error):

1. ``{"type": "hello"}`` -> ``{"kind": "hand" | "keypoints", "needs": "hand" | "people",
   "name": "...", "params": {...}}`` (name and params optional, recorded in the results);
2. ``{"type": "reset", "rig": RIG, "init": INIT | null}`` -> ``{"ok": true}``; RIG is
   ``{"cameras": [{"name", "K" (3x3), "dist" (5), "world_from_cam" (4x4), "size_px" [w, h]}]}``,
   INIT the declared initialisation (the first frame's ``world_from_hand`` 4x4, ``joints_rad``
   and ``time_s``) or null;
3. per frame ``{"type": "frame", "index": i, "time_s": t, "images": {"left": PNG, ...}, "rig":
   RIG | null}`` -> ``{"lost": "reason"}`` or an estimate: for kind ``hand`` the keys of a hand
   results frame (``world_from_hand``, ``joints_rad``, optional ``pose_cov``, ``nis``,
   ``nis_dof``), for kind ``keypoints`` ``keypoints_3d_m`` and/or ``keypoints_2d_px`` and
   optional ``confidence``. The PNG paths are files the harness writes for this frame into a
   private temporary folder (8-bit RGB); they are overwritten by the next frame;
4. ``{"type": "end"}``: the program should exit.

The program never learns where the sequence lies. A program that dies, answers something
that is not JSON, or takes longer than ``timeout_s`` for one answer is an error naming the
command and the frame.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import tempfile
import threading
from pathlib import Path

import cv2
import numpy as np


class ProtocolError(ValueError):
    """The program broke the frame protocol (the message names the command and the step)."""


def _rig_doc(rig) -> dict:
    return {"cameras": [{"name": c.name, "K": np.asarray(c.K).tolist(), "dist": np.asarray(c.dist).tolist(),
                         "world_from_cam": np.asarray(c.world_from_cam).tolist(), "size_px": list(c.size_px)}
                        for c in rig.cameras]}


def _jsonable(x):
    import dataclasses

    if dataclasses.is_dataclass(x) and not isinstance(x, type):  # e.g. a skin model: its fields
        return {f.name: _jsonable(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def _absolute_paths(argv: list[str]) -> list[str]:
    """The program runs in its private frame folder, so a relative path of the command line
    (``examples/x/.venv/bin/python examples/x/detect.py``) would point nowhere there: every
    word that contains a ``/`` and names an existing file or folder relative to the caller's
    working folder is made absolute. Other words are left as they are."""
    out = []
    for word in argv:
        p = Path(word)
        # abspath, not resolve: a virtual environment's python is a symlink that must stay one
        out.append(os.path.abspath(word) if "/" in word and not p.is_absolute() and p.exists() else word)
    return out


class SubprocessTracker:
    """The harness's side of the frame protocol: looks like a tracker (``kind``, ``needs``,
    ``reset``, ``step``) and forwards to the program."""

    def __init__(self, command: str, *, timeout_s: float = 60.0):
        self.command, self.timeout_s = command, timeout_s
        self._tmp = tempfile.TemporaryDirectory(prefix="grasp-testbed-frames-")
        try:
            self.proc = subprocess.Popen(_absolute_paths(shlex.split(command)), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         text=True, bufsize=1, cwd=self._tmp.name)
        except (OSError, ValueError) as e:
            raise ProtocolError(f"--tracker-cmd {command!r}: cannot start it ({e})") from None
        hello = self._ask({"type": "hello"}, "hello")
        self.kind, self.needs = hello.get("kind"), hello.get("needs")
        if self.kind not in ("hand", "keypoints") or self.needs not in ("hand", "people"):
            self.close()
            raise ProtocolError(f"--tracker-cmd {command!r}: hello: expected kind hand or keypoints and needs hand or "
                                f"people, got {hello!r}")
        self.name = str(hello.get("name", command))
        self.params = hello.get("params", {})

    def _ask(self, msg: dict, step: str) -> dict:
        if self.proc.poll() is not None:
            raise ProtocolError(f"--tracker-cmd {self.command!r}: {step}: the program has exited "
                                f"(status {self.proc.returncode})")
        try:
            self.proc.stdin.write(json.dumps(_jsonable(msg)) + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            raise ProtocolError(f"--tracker-cmd {self.command!r}: {step}: the program stopped reading") from None
        line: list = []
        reader = threading.Thread(target=lambda: line.append(self.proc.stdout.readline()), daemon=True)
        reader.start()
        reader.join(self.timeout_s)
        if reader.is_alive():
            self.close()
            raise ProtocolError(f"--tracker-cmd {self.command!r}: {step}: no answer within {self.timeout_s:g} s")
        if not line or not line[0]:
            raise ProtocolError(f"--tracker-cmd {self.command!r}: {step}: the program closed its output "
                                f"(status {self.proc.poll()})")
        try:
            doc = json.loads(line[0])
        except ValueError:
            raise ProtocolError(f"--tracker-cmd {self.command!r}: {step}: the answer is not one JSON object: "
                                f"{line[0][:80]!r}") from None
        if not isinstance(doc, dict):
            raise ProtocolError(f"--tracker-cmd {self.command!r}: {step}: the answer is not a JSON object")
        return doc

    def reset(self, rig, init):
        self.rig = rig
        ok = self._ask({"type": "reset", "rig": _rig_doc(rig), "init": init}, "reset")
        if ok.get("ok") is not True:
            raise ProtocolError(f"--tracker-cmd {self.command!r}: reset: expected {{\"ok\": true}}, got {ok!r}")

    def step(self, frame):
        from trackers.protocol import Estimate, KeypointEstimate, Lost

        images = {}
        for cam, img in frame.images.items():
            p = Path(self._tmp.name) / f"{cam}.png"
            cv2.imwrite(str(p), np.ascontiguousarray(img[..., ::-1]))
            images[cam] = str(p)
        ans = self._ask({"type": "frame", "index": frame.index, "time_s": frame.time_s, "images": images,
                         "rig": _rig_doc(frame.rig) if frame.rig is not None else None}, f"frame {frame.index}")
        where = f"--tracker-cmd {self.command!r}: frame {frame.index}"
        if "lost" in ans:
            return Lost(str(ans["lost"]))
        try:
            if self.kind == "hand":
                return Estimate(np.asarray(ans["world_from_hand"], float).reshape(4, 4),
                                np.asarray(ans["joints_rad"], float).reshape(20),
                                pose_cov=None if ans.get("pose_cov") is None else np.asarray(ans["pose_cov"], float),
                                nis=ans.get("nis"), nis_dof=ans.get("nis_dof"))
            return KeypointEstimate(ans.get("keypoints_3d_m"), ans.get("keypoints_2d_px"), ans.get("confidence"))
        except (KeyError, ValueError, TypeError) as e:
            raise ProtocolError(f"{where}: not a {self.kind} estimate ({e.__class__.__name__}: {e})") from None

    def close(self):
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write(json.dumps({"type": "end"}) + "\n")
                self.proc.stdin.flush()
                self.proc.wait(5)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()
        self._tmp.cleanup()
