"""TurniIR-v0: the Turni robot of Fig. 6.1, "two wheels, a number of infra-red sensors and a controller".

Turni-v0's pymunk robot with a Khepera's eight infra-red proximity sensors (:mod:`turni_env.ir`) and
motors that are not ideal: a first-order lag, a miscalibrated right wheel and a dead band. Its sensor
vector is the §6.1 one, "controller and sensor values": two wheel speeds and eight IR readings.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces

from turni_env.ir import IR_BLOCK, N_IR, IRArray
from turni_env.turni import BODY_RADIUS, TurniEnv, TurniParams, _check


@dataclass
class TurniIRParams(TurniParams):
    """Parameters of TurniIR-v0: Turni-v0's, with the motor model on, and the IR sensors'."""

    motor_tau: float = field(
        default=0.1,
        metadata={
            "help": "time constant of the first-order motor lag, s (one control period: a command "
            "reaches 63 percent of its speed by the next step)",
            "range": "[0, 10]",
        },
    )
    wheel_gains: Any = field(
        default="1,0.85",
        metadata={
            "help": "gains gl,gr of the left and right motor (right wheel 15 percent slow)",
            "range": "[0.1, 2] each",
        },
    )
    dead_band: float = field(
        default=0.05,
        metadata={"help": "motor dead band: |y| below it does not move the wheel", "range": "[0, 0.5]"},
    )
    arena: str = field(
        default="obstacles",
        metadata={
            "help": "named arena: empty, obstacles or corridor",
            "range": "{empty, obstacles, corridor}",
        },
    )
    ir_range: float = field(
        default=0.05, metadata={"help": "IR sensor range, m (Khepera: ~5 cm)", "range": "[0.005, 0.5]"}
    )
    ir_half: float = field(
        default=0.01,
        metadata={"help": "distance at which an IR reading is about 1/2, m", "range": "[0.001, ir_range)"},
    )
    ir_sigma: float = field(
        default=0.02, metadata={"help": "IR reading noise standard deviation", "range": "[0, 0.5]"}
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        _check("ir_range", self.ir_range, 0.005, 0.5)
        _check("ir_half", self.ir_half, 0.001, 0.5)
        if self.ir_half >= self.ir_range:
            raise ValueError(f"ir_half must be below ir_range = {self.ir_range}, got {self.ir_half!r}")
        _check("ir_sigma", self.ir_sigma, 0.0, 0.5)


class TurniIREnv(TurniEnv):
    """Turni-v0 with motor dynamics and eight infra-red proximity sensors (thesis Fig. 6.1, §6.1).

    ## Description
    Turni-v0's robot (see :class:`turni_env.turni.TurniEnv`) in the ``obstacles`` arena by default, with

    * motors: set speed ``g_i sign(y_i) max(|y_i| - dead_band, 0) / (1 - dead_band) * max_wheel_speed``
      (gains ``wheel_gains = (1, 0.85)``, ``dead_band = 0.05``), reached through a first-order lag with
      time constant ``motor_tau = 0.1 s`` integrated exactly per physics substep;
    * wheel encoders: the measured wheel speed is the ground speed of the wheel's contact point
      (wheels do not slip: against a wall they stall with the body, and the motor restarts from rest);
    * eight IR sensors, Khepera layout (table in :mod:`turni_env.ir`), range ``ir_range = 5 cm``,
      reading ``s(d) = (f(d) - f(R)) / (1 - f(R))``, ``f(d) = 1 / (1 + (d / ir_half)^2)``, plus Gaussian
      noise ``ir_sigma = 0.02``, clipped to [0, 1]; pymunk ray queries against every shape but the robot.

    ## Action Space
    As Turni-v0: ``Box(-1, 1, (2,), float32)``, left and right wheel commands.

    ## Observation Space
    ``Box((-2, -2, 0 x 8), (2, 2, 1 x 8), (10,), float32)``.

    | index | meaning                                  | unit                      | range   |
    |-------|------------------------------------------|---------------------------|---------|
    | 0, 1  | measured left, right wheel speed (+noise) | ``max_wheel_speed`` (m/s) | [-2, 2] |
    | 2..9  | IR sensors 0..7 (left ... right, rear)   | reflected light, 1 = contact | [0, 1] |

    ``info`` as Turni-v0 plus ``ir_distance`` (8,) m (``ir_range`` where nothing is seen).

    ## Rewards, Starting State, Episode End
    As Turni-v0 (random free start pose in the arena; truncation at ``max_episode_steps = 1000``).

    ## Arguments
    The fields of :class:`TurniIRParams` (Turni-v0's plus ``ir_range``, ``ir_half``, ``ir_sigma``).

    ## Version History
    * v0: initial version.
    """

    params: TurniIRParams  # TurniEnv.__init__ stores the TurniIRParams passed to it

    def __init__(
        self, params: TurniIRParams | None = None, render_mode: str | None = None, **kwargs: Any
    ) -> None:
        from turni_env.linear import make_params

        p = make_params(TurniIRParams, params, kwargs)
        super().__init__(p, render_mode=render_mode)
        high = self._high
        low_v = np.array([-high, -high] + [0.0] * N_IR, dtype=np.float32)
        high_v = np.array([high, high] + [1.0] * N_IR, dtype=np.float32)
        self.observation_space = spaces.Box(low_v, high_v, shape=(2 + N_IR,), dtype=np.float32)
        self._ir = IRArray(BODY_RADIUS, p.ir_range, p.ir_half)
        self._ir_sigma = p.ir_sigma
        self._ir_noise: list[list[float]] = []
        self._ir_k = IR_BLOCK

    def _ir_eta(self) -> list[float]:
        if self._ir_k >= IR_BLOCK:
            self._ir_noise = (self.np_random.standard_normal((IR_BLOCK, N_IR)) * self._ir_sigma).tolist()
            self._ir_k = 0
        k = self._ir_k
        self._ir_k = k + 1
        return self._ir_noise[k]

    def _ir_values(self) -> tuple[list[float], list[float]]:
        """(noisy readings, distances) of the eight sensors at the robot's current pose."""
        assert self._world is not None, "call reset() first"
        robot = self._world.robot
        x, y = robot.position
        c, s = robot.rotation_vector
        dist = self._ir.distances(self._world.space, x, y, c, s)
        clean = self._ir.readings(dist)
        eta = self._ir_eta()
        return [min(max(v + e, 0.0), 1.0) for v, e in zip(clean, eta, strict=True)], dist

    def _full(self, wheels: np.ndarray) -> np.ndarray:
        ir, dist = self._ir_values()
        self._info["ir_distance"] = dist
        return np.array([wheels[0], wheels[1], *ir], dtype=np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._ir_k = IR_BLOCK  # a new Generator: drop buffered IR noise
        wheels, _ = super().reset(seed=seed, options=options)
        obs = self._full(wheels)
        return obs, dict(self._info)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        wheels, reward, terminated, truncated, info = super().step(action)
        return self._full(wheels), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """``rgb_array`` as Turni-v0, with the IR rays drawn up to what each sensor sees."""
        img = super().render()
        if img is None:
            return None
        assert self._world is not None, "render() after reset()"
        assert self._painter is not None, "the parent's render() sets up the painter"
        robot = self._world.robot
        x, y = robot.position
        c, s = robot.rotation_vector
        dist = self._ir.distances(self._world.space, x, y, c, s)
        rays = []
        for (start, end), d in zip(self._ir.rays(x, y, c, s), dist, strict=True):
            f = d / self._ir.range
            rays.append((start, (start[0] + (end[0] - start[0]) * f, start[1] + (end[1] - start[1]) * f)))
        return self._painter.draw_rays(img, rays)
