"""Khepera-like infra-red proximity sensors: geometry, response curve and the pymunk ray queries.

Geometry (Khepera I/II, K-Team user manual's sensor layout, angles from the heading, counter-clockwise
positive, i.e. positive = the robot's left). Each sensor sits on the body's rim at its mount angle and
looks outwards along its beam angle:

| index | where         | mount angle | beam angle |
|-------|---------------|-------------|------------|
| 0     | left          | +90 deg     | +90 deg    |
| 1     | front-left    | +45 deg     | +45 deg    |
| 2     | front, left   | +12 deg     | +12 deg    |
| 3     | front, right  | -12 deg     | -12 deg    |
| 4     | front-right   | -45 deg     | -45 deg    |
| 5     | right         | -90 deg     | -90 deg    |
| 6     | rear, right   | -160 deg    | 180 deg    |
| 7     | rear, left    | +160 deg    | 180 deg    |

Each sensor is one thin ray of length ``ir_range`` (default 5 cm: the Khepera's IR sensors see white
objects from about 5 cm down to contact). The ray is a ``space.segment_query_first`` against every
shape except the robot's own (the robot's shapes share a ``ShapeFilter`` group): walls, obstacles and
any other body in the space.

Response (a reflected-light sensor: bright and saturated close to an object, falling off roughly with
the inverse square of the distance, nothing beyond its range)::

    f(d) = 1 / (1 + (d / ir_half)^2)
    s(d) = (f(d) - f(ir_range)) / (f(0) - f(ir_range))   for d < ir_range, else 0

so ``s(0) = 1`` (contact), ``s(ir_half) ~ 1/2``, ``s(ir_range) = 0``, continuous at the range; then
additive Gaussian noise with standard deviation ``ir_sigma``, clipped to ``[0, 1]`` (a reading is a
non-negative light level below saturation). A before-query test (``point_query_nearest`` within
``BODY_RADIUS + ir_range``) skips the eight rays when nothing is near: most steps in an open arena cost
one query.

Speed: the queries call Chipmunk2D's ``cpSpaceSegmentQueryFirst`` / ``cpSpacePointQueryNearest``
through pymunk's own cffi binding (``pymunk._chipmunk``) with preallocated result structs: the same C
functions ``Space.segment_query_first`` / ``point_query_nearest`` call, without their per-call Python
wrapping (~6 us -> ~1.7 us a query; tests/turni_env/test_ir.py checks both give the same distances).
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
from pymunk._chipmunk import ffi, lib

N_IR = 8
MOUNT_DEG = (90.0, 45.0, 12.0, -12.0, -45.0, -90.0, -160.0, 160.0)
BEAM_DEG = (90.0, 45.0, 12.0, -12.0, -45.0, -90.0, 180.0, 180.0)
ROBOT_GROUP = 1  # pymunk ShapeFilter group of the robot's own shapes: its rays do not see them
IR_BLOCK = 1024  # control steps of IR noise drawn per Generator call


def response(d: float | np.ndarray, ir_range: float, ir_half: float) -> float | np.ndarray:
    """The noise-free reading ``s(d)`` in [0, 1] of an object at distance ``d`` m from the sensor."""
    f_range = 1.0 / (1.0 + (ir_range / ir_half) ** 2)
    d = np.asarray(d, dtype=np.float64)
    s = (1.0 / (1.0 + (d / ir_half) ** 2) - f_range) / (1.0 - f_range)
    out = np.where(d < ir_range, np.clip(s, 0.0, 1.0), 0.0)
    return float(out) if out.ndim == 0 else out


class IRArray:
    """The eight sensors of one robot of radius ``body_radius`` m.

    ``distances(space, x, y, c, s)`` gives the (8,) distances from each sensor to the first shape its
    ray hits (``ir_range`` when nothing is hit), for the robot at ``(x, y)`` with heading
    ``(c, s) = (cos theta, sin theta)``; ``readings`` the noise-free values ``s(d)``.
    """

    def __init__(self, body_radius: float, ir_range: float, ir_half: float) -> None:
        self.radius = body_radius
        self.range = ir_range
        self.half = ir_half
        self.f_range = 1.0 / (1.0 + (ir_range / ir_half) ** 2)
        # sensor positions and beam directions in the body frame (x forward, y left)
        self.mount = [
            (body_radius * math.cos(math.radians(a)), body_radius * math.sin(math.radians(a)))
            for a in MOUNT_DEG
        ]
        self.beam = [(math.cos(math.radians(a)), math.sin(math.radians(a))) for a in BEAM_DEG]
        self.filter = pymunk.ShapeFilter(group=ROBOT_GROUP)
        self._cfilter = ffi.new("cpShapeFilter *", tuple(self.filter))[0]
        self._seg_info = ffi.new("cpSegmentQueryInfo *")
        self._point_info = ffi.new("cpPointQueryInfo *")
        self.reach = body_radius + ir_range

    def rays(
        self, x: float, y: float, c: float, s: float
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """(start, end) world points of the eight rays at full range."""
        out = []
        r = self.range
        for (mx, my), (bx, by) in zip(self.mount, self.beam, strict=True):
            sx, sy = x + c * mx - s * my, y + s * mx + c * my
            out.append(((sx, sy), (sx + r * (c * bx - s * by), sy + r * (s * bx + c * by))))
        return out

    def rays_at(self, pose: np.ndarray) -> np.ndarray:
        """(n, 8, 2, 2) start and end world points of the eight rays at full range at each of the n
        poses (x, y, theta): :meth:`rays` vectorised (the same operations in the same order), so a run's
        rays can be drawn in one call (agents.rerun_log logs them as one column)."""
        mount, beam = np.asarray(self.mount), np.asarray(self.beam)  # (8, 2) each, body frame
        x, y = pose[:, 0:1], pose[:, 1:2]
        c, s = np.cos(pose[:, 2:3]), np.sin(pose[:, 2:3])
        sx = x + c * mount[:, 0] - s * mount[:, 1]
        sy = y + s * mount[:, 0] + c * mount[:, 1]
        ex = sx + self.range * (c * beam[:, 0] - s * beam[:, 1])
        ey = sy + self.range * (s * beam[:, 0] + c * beam[:, 1])
        return np.stack([np.stack([sx, sy], axis=-1), np.stack([ex, ey], axis=-1)], axis=2)

    def distances(self, space: pymunk.Space, x: float, y: float, c: float, s: float) -> list[float]:
        """(8,) distances in m, ``ir_range`` where a ray hits nothing."""
        r = self.range
        sp, flt, null = space._space, self._cfilter, ffi.NULL
        if lib.cpSpacePointQueryNearest(sp, (x, y), self.reach, flt, self._point_info) == null:
            return [r] * N_IR
        query, info = lib.cpSpaceSegmentQueryFirst, self._seg_info
        out = []
        for start, end in self.rays(x, y, c, s):
            out.append(r if query(sp, start, end, 0.0, flt, info) == null else info.alpha * r)
        return out

    def distances_public(self, space: pymunk.Space, x: float, y: float, c: float, s: float) -> list[float]:
        """:meth:`distances` through pymunk's public ``Space.segment_query_first`` (the reference)."""
        r = self.range
        out = []
        for start, end in self.rays(x, y, c, s):
            hit = space.segment_query_first(start, end, 0.0, self.filter)
            out.append(r if hit is None else hit.alpha * r)
        return out

    def readings(self, distances: list[float]) -> list[float]:
        """Noise-free ``s(d)`` of each distance (Python floats: the step is Python-speed)."""
        r, h, fr = self.range, self.half, self.f_range
        k = 1.0 / (1.0 - fr)
        return [
            0.0 if d >= r else min(max((1.0 / (1.0 + (d / h) ** 2) - fr) * k, 0.0), 1.0) for d in distances
        ]
