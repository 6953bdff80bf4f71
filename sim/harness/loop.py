"""The one tracking loop: a tracker's ``step`` on every frame of a sequence.

What a tracker is given is decided here and nowhere else: per frame, a
:class:`models.frame.Frame` with the frame index, its time and the RGB images of the rig's
cameras, and, where odometry is declared, the rig at that frame (a robot knows its own head
pose; it is the calibration moved to the frame's camera poses, nothing of the scene). The
tracker's own time for each step is measured around ``step`` alone.
"""

from __future__ import annotations

import time


def run(tracker, seq, frames, *, odometry: bool = True, progress=None, after_step=None) -> list[tuple]:
    """Step ``tracker`` (already reset) over ``frames`` (frame indices) of ``seq``.

    Returns one ``(index, result, step_s)`` per frame, ``result`` being what ``step``
    returned (an estimate or a :class:`trackers.protocol.Lost`). ``after_step(index,
    tracker)`` runs after each step, outside the timing (visualisation); ``progress(done,
    total)`` after each frame.
    """
    frames = list(frames)
    out = []
    for n, i in enumerate(frames):
        f = seq.frame(i, "rgb", odometry=odometry)
        t0 = time.perf_counter()
        try:
            r = tracker.step(f)
        except ArithmeticError as e:  # trackers.filters' FilterError: a filter diverged (non-finite state)
            raise ValueError(f"{seq.path}: frame {i}: the tracker failed: {str(e).splitlines()[0] if str(e) else e!r}") from None
        dt = time.perf_counter() - t0
        if after_step is not None:
            after_step(i, tracker)
        out.append((i, r, dt))
        if progress:
            progress(n + 1, len(frames))
    return out
