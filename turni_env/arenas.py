"""Named arenas of the Turni envs: the walled square plus circular pillars or rectangular blocks.

All in metres, arena centre at (0, 0), side ``L = arena_size`` (default 1 m); positions scale with L so
an arena keeps its shape in a larger square.

* ``empty``: the walls only.
* ``obstacles``: five pillars of 5 cm radius, one in the centre and four on the diagonals at +-L/4
  (a Khepera-scale obstacle course: free lanes of ~15 cm between pillars and walls).
* ``corridor``: a square block in the middle leaving a ring corridor ``CORRIDOR_WIDTH = 0.2 m`` wide
  along the walls (a closed track: a wall on both sides everywhere).

User obstacles (``obstacles="x,y,r;..."``) are added to the arena's own.
"""

from __future__ import annotations

import difflib
import math
from typing import NamedTuple

ARENAS: tuple[str, ...] = ("empty", "obstacles", "corridor")
PILLAR_RADIUS = 0.05  # m
CORRIDOR_WIDTH = 0.2  # m


class ArenaGeometry(NamedTuple):
    """Static shapes besides the four walls: circles ``(x, y, r)`` and boxes ``(x0, y0, x1, y1)``."""

    circles: tuple[tuple[float, float, float], ...]
    boxes: tuple[tuple[float, float, float, float], ...]


def check_arena(name: str) -> str:
    """``name`` if known, else a ValueError with a did-you-mean."""
    if name not in ARENAS:
        hint = difflib.get_close_matches(str(name), ARENAS, n=1)
        extra = f" (did you mean {hint[0]!r}?)" if hint else ""
        raise ValueError(f"arena must be one of {list(ARENAS)}, got {name!r}{extra}")
    return name


def arena_geometry(
    name: str, arena_size: float, obstacles: tuple[tuple[float, float, float], ...] = ()
) -> ArenaGeometry:
    """The static shapes of arena ``name`` in a square of side ``arena_size``, plus ``obstacles``."""
    L = arena_size
    circles: list[tuple[float, float, float]] = []
    boxes: list[tuple[float, float, float, float]] = []
    if check_arena(name) == "obstacles":
        q = L / 4
        circles += [(0.0, 0.0, PILLAR_RADIUS)] + [
            (sx * q, sy * q, PILLAR_RADIUS) for sx in (-1, 1) for sy in (-1, 1)
        ]
    elif name == "corridor":
        h = L / 2 - CORRIDOR_WIDTH
        if h <= 0:
            raise ValueError(f"arena 'corridor' needs arena_size > {2 * CORRIDOR_WIDTH} m, got {L}")
        boxes.append((-h, -h, h, h))
    circles += list(obstacles)
    return ArenaGeometry(tuple(circles), tuple(boxes))


def clearance(geometry: ArenaGeometry, arena_size: float, x: float, y: float) -> float:
    """Distance from the point (x, y) to the nearest wall, circle or box surface (negative inside one)."""
    half = arena_size / 2
    d = min(half - abs(x), half - abs(y))
    for ox, oy, r in geometry.circles:
        d = min(d, math.hypot(x - ox, y - oy) - r)
    for x0, y0, x1, y1 in geometry.boxes:
        dx = max(x0 - x, 0.0, x - x1)
        dy = max(y0 - y, 0.0, y - y1)
        inside = x0 <= x <= x1 and y0 <= y <= y1
        d = min(d, -min(x - x0, x1 - x, y - y0, y1 - y) if inside else math.hypot(dx, dy))
    return d
