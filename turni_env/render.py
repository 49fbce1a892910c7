"""Top-down picture of the Turni-v0 arena as a numpy RGB image (no window, no pygame).

Pure numpy masks on a pixel grid: floor, walls, circular obstacles, the robot's body, wheels and a
heading line. Rendering is not on the hot path (only ``render()`` calls it).
"""

from __future__ import annotations

import math

import numpy as np

FLOOR = (235, 235, 225)
WALL = (70, 70, 70)
OBSTACLE = (140, 140, 140)
BODY = (40, 90, 200)
BODY_CONTACT = (210, 60, 40)  # body colour while touching a wall or obstacle
WHEEL = (20, 20, 20)
HEADING = (250, 250, 250)
RAY = (230, 40, 40)  # infra-red rays (TurniIR-v0)


class ArenaPainter:
    """Draws a square arena ``[-L/2, L/2]^2`` (metres) into ``size x size`` pixels, walls included."""

    def __init__(
        self,
        arena_size: float,
        wall_thickness: float,
        obstacles: tuple[tuple[float, float, float], ...],
        size: int = 256,
        boxes: tuple[tuple[float, float, float, float], ...] = (),
    ) -> None:
        self.size = size
        half = arena_size / 2 + wall_thickness
        self.scale = size / (2 * half)  # pixels per metre
        self.half = half
        centres = (np.arange(size) + 0.5) / self.scale - half
        self.X = centres[None, :]  # (1, size) world x of pixel columns
        self.Y = -centres[:, None]  # (size, 1) world y of pixel rows (y up)
        background = np.empty((size, size, 3), dtype=np.uint8)
        background[:] = WALL
        inside = (np.abs(self.X) <= arena_size / 2) & (np.abs(self.Y) <= arena_size / 2)
        background[inside] = FLOOR
        for ox, oy, r in obstacles:
            background[(self.X - ox) ** 2 + (self.Y - oy) ** 2 <= r * r] = OBSTACLE
        for x0, y0, x1, y1 in boxes:
            in_x = np.abs(self.X - 0.5 * (x0 + x1)) <= 0.5 * (x1 - x0)
            in_y = np.abs(self.Y - 0.5 * (y0 + y1)) <= 0.5 * (y1 - y0)
            background[in_x & in_y] = OBSTACLE
        self.background = background

    def _disc(self, x: float, y: float, r: float) -> np.ndarray:
        r = max(r, 0.75 / self.scale)
        return (self.X - x) ** 2 + (self.Y - y) ** 2 <= r * r

    def draw(
        self, x: float, y: float, theta: float, radius: float, wheel_base: float, contact: bool
    ) -> np.ndarray:
        """The image ``(size, size, 3) uint8`` with the robot at ``(x, y)`` m heading ``theta`` rad."""
        img = self.background.copy()
        img[self._disc(x, y, radius)] = BODY_CONTACT if contact else BODY
        c, s = math.cos(theta), math.sin(theta)
        for side in (1.0, -1.0):  # wheels at +-wheel_base/2 along the body's left normal
            wx, wy = x - s * side * wheel_base / 2, y + c * side * wheel_base / 2
            img[self._disc(wx, wy, radius * 0.22)] = WHEEL
        for k in range(1, 8):  # heading line from the centre towards the front rim
            f = radius * 0.85 * k / 7
            img[self._disc(x + c * f, y + s * f, radius * 0.08)] = HEADING
        return img

    def draw_rays(
        self, img: np.ndarray, rays: list[tuple[tuple[float, float], tuple[float, float]]]
    ) -> np.ndarray:
        """Draw rays ``((x0, y0), (x1, y1))`` (metres) into ``img`` in place, one pixel wide."""
        for (x0, y0), (x1, y1) in rays:
            n = max(2, int(2 * math.hypot(x1 - x0, y1 - y0) * self.scale))
            f = np.linspace(0.0, 1.0, n)
            cols = ((x0 + (x1 - x0) * f + self.half) * self.scale).astype(int)
            rows = ((self.half - (y0 + (y1 - y0) * f)) * self.scale).astype(int)
            ok = (cols >= 0) & (cols < self.size) & (rows >= 0) & (rows < self.size)
            img[rows[ok], cols[ok]] = RAY
        return img
