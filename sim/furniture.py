"""Office furniture along the back wall (``scene.background.furniture``): the layout as data.

:func:`office_layout` draws a desk with a monitor and an office chair on one side of the
look-at point and a bookshelf filled with books on the other, plus a picture on the wall
above the desk. Sizes are those of ordinary office furniture (a 1.2 m x 0.7 m desk 0.74 m
high, a 0.8 m x 0.3 m x 1.8 m shelf; EN 527-1 and EN 1335-1 give desk and seat heights).

Frame. Everything is placed in the *wall frame*: x from the wall into the room, y along
the wall (to the left as seen from the rig), z up from the floor; its origin is the wall's
face at the point straight behind the look-at point. :mod:`sim.scene` turns this frame into
the world and adds the geoms; every geom is static and belongs to the part ``furniture``.

Placement. The desk goes 0.95-1.4 m to one side of the look-at point and the shelf
0.95-1.5 m to the other (the side drawn at random), both against the wall, so that the
0.9 m-wide band in front of the look-at point where a person stands and moves the arms
stays free. Randomness: sides, offsets, colours and the books come from the generator the
caller passes (the scene's stream 6 of the scenario seed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Half-width of the band about the look-at point kept free for a person, m.
FREE_HALF_WIDTH_M = 0.45
_WOODS = ((0.62, 0.48, 0.33), (0.80, 0.78, 0.74), (0.40, 0.30, 0.22), (0.92, 0.92, 0.90))


@dataclass(frozen=True)
class Geom:
    """One static geom in the wall frame: ``kind`` box (``size``: half extents) or cylinder
    (``size``: radius, half length; axis vertical)."""

    name: str
    kind: str
    size: tuple
    pos: tuple
    rgba: tuple


def _shift(geoms, dx, dy, dz=0.0):
    return [Geom(g.name, g.kind, g.size, (g.pos[0] + dx, g.pos[1] + dy, g.pos[2] + dz), g.rgba) for g in geoms]


def _desk(rng, wood) -> list[Geom]:
    """Desk (its back edge on the wall, centred on y = 0), monitor and chair."""
    w, d, h, t = 0.60, 0.35, 0.74, 0.015  # half width, half depth, height, half thickness of the top
    leg = tuple(0.6 * c for c in wood)
    g = [Geom("desk_top", "box", (d, w, t), (d, 0.0, h - t), (*wood, 1)),
         Geom("desk_side0", "box", (d - 0.02, t, (h - 2 * t) / 2), (d, w - t, (h - 2 * t) / 2), (*leg, 1)),
         Geom("desk_side1", "box", (d - 0.02, t, (h - 2 * t) / 2), (d, -w + t, (h - 2 * t) / 2), (*leg, 1)),
         Geom("desk_panel", "box", (t, w - 2 * t, 0.2), (0.05, 0.0, h - 2 * t - 0.2), (*leg, 1))]
    dark = (0.08, 0.08, 0.09, 1)
    mx = 0.18
    g += [Geom("monitor_foot", "box", (0.08, 0.11, 0.006), (mx, 0.0, h + 0.006), dark),
          Geom("monitor_neck", "box", (0.015, 0.03, 0.06), (mx - 0.035, 0.0, h + 0.072), dark),
          Geom("monitor_screen", "box", (0.02, 0.28, 0.17), (mx, 0.0, h + 0.30), dark)]
    cloth = tuple(float(c) for c in rng.uniform(0.1, 0.5, 3))
    cx, cy = 0.95, float(rng.uniform(-0.2, 0.2))
    chair = [Geom("chair_base", "cylinder", (0.28, 0.02), (0.0, 0.0, 0.05), dark),
             Geom("chair_post", "cylinder", (0.03, 0.18), (0.0, 0.0, 0.25), dark),
             Geom("chair_seat", "box", (0.23, 0.23, 0.04), (0.0, 0.0, 0.47), (*cloth, 1)),
             Geom("chair_back", "box", (0.03, 0.22, 0.24), (0.24, 0.0, 0.80), (*cloth, 1))]
    return g + _shift(chair, cx, cy)


def _shelf(rng, wood) -> list[Geom]:
    """Bookshelf against the wall, centred on y = 0, with a row of books on each shelf."""
    w, d, h, t = 0.40, 0.15, 1.80, 0.012
    g = [Geom("shelf_side0", "box", (d, t, h / 2), (d, w - t, h / 2), (*wood, 1)),
         Geom("shelf_side1", "box", (d, t, h / 2), (d, -w + t, h / 2), (*wood, 1)),
         Geom("shelf_back", "box", (0.004, w - 2 * t, h / 2), (0.004, 0.0, h / 2), (*wood, 1))]
    levels = (0.06, 0.50, 0.94, 1.38, h - t)
    for k, z in enumerate(levels):
        g.append(Geom(f"shelf_board{k}", "box", (d - 0.004, w - 2 * t, t), (d + 0.004, 0.0, z), (*wood, 1)))
    for k, z in enumerate(levels[:-1]):
        y = -w + 2 * t + float(rng.uniform(0.0, 0.08))
        n = 0
        while True:
            bw = float(rng.uniform(0.012, 0.028))  # half thickness of a book
            bh = float(rng.uniform(0.09, 0.17))  # half height
            if y + 2 * bw > w - 2 * t or bh * 2 > levels[k + 1] - z - 2 * t:
                break
            rgb = tuple(float(c) for c in rng.uniform(0.08, 0.9, 3))
            g.append(Geom(f"book{k}_{n}", "box", (0.10, bw, bh), (0.12, y + bw, z + t + bh), (*rgb, 1)))
            y += 2 * bw + (float(rng.uniform(0.05, 0.15)) if rng.random() < 0.1 else 0.0)
            n += 1
    return g


def _picture(rng) -> list[Geom]:
    """A framed picture on the wall, its centre 1.5-1.7 m up (above a monitor on the desk)."""
    z = float(rng.uniform(1.5, 1.7))
    inner = tuple(float(c) for c in rng.uniform(0.2, 0.9, 3))
    return [Geom("picture_frame", "box", (0.01, 0.32, 0.22), (0.01, 0.0, z), (0.15, 0.12, 0.1, 1)),
            Geom("picture", "box", (0.002, 0.28, 0.18), (0.022, 0.0, z), (*inner, 1))]  # on the frame


def office_layout(rng: np.random.Generator) -> list[Geom]:
    """Desk with monitor and chair, a filled bookshelf and a picture, in the wall frame
    (see the module docstring); names are unique."""
    side = 1.0 if rng.random() < 0.5 else -1.0
    wood = _WOODS[int(rng.integers(len(_WOODS)))]
    desk_y = side * float(rng.uniform(0.95, 1.4) + 0.60)  # desk centre: its inner edge 0.95-1.4 m off
    shelf_y = -side * float(rng.uniform(0.95, 1.5) + 0.40)
    return (_shift(_desk(rng, wood), 0.0, desk_y) + _shift(_shelf(rng, wood), 0.0, shelf_y)
            + _shift(_picture(rng), 0.0, desk_y))
