"""TurniLinear-v0: the thesis's robot world, ``x_{t+1} = A y_t + xi`` (eq. 6.1, §6.2).

The env class is the spec (docstring); :class:`TurniLinearParams` holds and checks its parameters, which
are shared with the vectorised version in ``linear_vector.py``.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from turni_env.noise import NoiseParams, NoiseStream

MOTOR_LIMIT = 1.0  # motor commands saturate at +-1 (normalised units)


def motor_commands(action: Any) -> tuple[float, float]:
    """The saturated motor values ``(y1, y2)`` of a 2-vector action; ValueError for a wrong shape or NaN/inf.

    Saturation: commands beyond the motor limit act like the limit, as a real motor's would. Shared by
    both single envs (the vector env does the same with numpy over its sub-envs).
    """
    if type(action) is not np.ndarray:
        action = np.asarray(action, dtype=np.float64)
    if action.shape != (2,):
        raise ValueError(f"action must have shape (2,) (left, right motor values), got shape {action.shape}")
    if action.dtype.kind not in "fiub":  # complex: float() would drop the imaginary part silently
        raise ValueError(f"action must be real numbers, got dtype {action.dtype}: {action.tolist()}")
    y1 = float(action[0])
    y2 = float(action[1])
    if not (math.isfinite(y1) and math.isfinite(y2)):
        raise ValueError(f"action must be finite, got {action.tolist()}")
    return min(max(y1, -MOTOR_LIMIT), MOTOR_LIMIT), min(max(y2, -MOTOR_LIMIT), MOTOR_LIMIT)


def _parse_matrix(A: Any) -> tuple[float, float, float, float]:
    """A as 4 floats, row-major: accepts a 2x2 nested sequence, 4 numbers, or the string "a,b,c,d"."""
    raw = A
    if isinstance(A, str):
        try:
            A = [float(p) for p in A.replace(";", ",").split(",") if p.strip() != ""]
        except ValueError as err:
            raise ValueError(f"A must be 4 comma-separated numbers (row-major 2x2), got {raw!r}") from err
    try:
        arr = np.asarray(A, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as err:
        raise ValueError(f"A must be a 2x2 matrix of numbers, got {raw!r}") from err
    if arr.shape != (4,) or (np.ndim(A) == 2 and np.shape(A) != (2, 2)):
        raise ValueError(f"A must be a 2x2 matrix (or 4 numbers, row-major), got shape {np.shape(A)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"A must be finite, got {raw!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]), float(arr[3]))


@dataclass
class TurniLinearParams(NoiseParams):
    """Parameters of TurniLinear-v0 (eq. 6.1): the world matrix A and the sensor noise xi."""

    A: Any = field(
        default=(1.0, 0.0, 0.0, 1.0),
        metadata={"help": "world matrix A of eq. 6.1, row-major 'a11,a12,a21,a22' (eq. 6.2: identity)"},
    )
    sensor_range: float | None = field(
        default=None,
        metadata={
            "help": "sensor values saturate at +-sensor_range; None: max row sum of |A| + noise bound",
            "range": "(0, inf)",
        },
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        self.A = _parse_matrix(self.A)
        if self.sensor_range is not None and not (
            isinstance(self.sensor_range, (int, float))
            and math.isfinite(self.sensor_range)
            and self.sensor_range > 0
        ):
            raise ValueError(f"sensor_range must be a finite number > 0 or None, got {self.sensor_range!r}")
        a11, a12, a21, a22 = self.A
        bound = max(abs(a11) + abs(a12), abs(a21) + abs(a22)) * MOTOR_LIMIT + self.noise_bound
        if self.sensor_range is None and not bound < float(np.finfo(np.float32).max):
            raise ValueError(
                f"A must keep the sensor values float32 numbers (row sums of |A| < 3.4e38), got {self.A}"
            )

    @property
    def obs_high(self) -> float:
        """The observation bound: ``sensor_range``, or ``max_i sum_j |A_ij| * MOTOR_LIMIT + noise bound``."""
        if self.sensor_range is not None:
            high = float(self.sensor_range)
        else:
            a11, a12, a21, a22 = self.A
            signal = max(abs(a11) + abs(a12), abs(a21) + abs(a22)) * MOTOR_LIMIT
            high = max(signal + self.noise_bound, 1e-6)
        return float(np.float32(high))  # representable: clipping in float64 then casting stays inside


def make_params(cls: type, params: Any, kwargs: dict[str, Any]) -> Any:
    """A params dataclass from ``params`` (an instance or None) updated by keyword arguments; unknown
    names raise a ValueError with a did-you-mean."""
    names = [f.name for f in dataclasses.fields(cls)]
    for key in kwargs:
        if key not in names:
            hint = difflib.get_close_matches(key, names, n=1)
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise ValueError(f"unknown parameter {key!r} for {cls.__name__}{extra}; known: {names}")
    if params is None:
        return cls(**kwargs)
    if not isinstance(params, cls):
        raise ValueError(f"params must be a {cls.__name__} or None, got {type(params).__name__}")
    return dataclasses.replace(params, **kwargs)  # type: ignore[type-var]  # cls is a dataclass


class TurniLinearEnv(gym.Env[np.ndarray, np.ndarray]):
    """The Turni robot of the thesis (§6.2): wheel sensors read the motor commands through A, plus noise.

    ## Description
    Eq. 6.1, ``x_{t+1} = A y_t + xi``: the action ``y_t`` holds the two motor values (left, right); the
    observation ``x_{t+1}`` the two measured wheel velocities. With the default ``A = I`` (eq. 6.2) the
    sensors return the motor commands plus noise ("The motor commands are just combined with additive
    white or coloured noise and are returned as wheel sensor values", §6.2.1). Forward speed is
    ``(x_1 + x_2) / 2`` and turning speed ``(x_2 - x_1) / 2`` in these units.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``. Commands outside ``[-1, 1]`` saturate (are clipped) like a real motor
    driver; NaN/inf or a shape other than ``(2,)`` raise ``ValueError``.

    | index | meaning             | unit       | range   |
    |-------|---------------------|------------|---------|
    | 0     | left motor value y1  | normalised | [-1, 1] |
    | 1     | right motor value y2 | normalised | [-1, 1] |

    ## Observation Space
    ``Box(-h, h, (2,), float32)`` with ``h = sensor_range`` or, by default, the largest row sum of |A|
    plus a noise bound (``10 sigma`` Gaussian, exact for uniform); values saturate at ``+-h``.

    | index | meaning                  | unit       | range  |
    |-------|--------------------------|------------|--------|
    | 0     | left wheel velocity x1   | normalised | [-h, h] |
    | 1     | right wheel velocity x2  | normalised | [-h, h] |

    ## Rewards
    0 on every step: the sensorimotor loop of chapter 6 is task-free.

    ## Starting State
    The previous motor command is 0, so ``x_0 = xi_0``; coloured noise starts in its stationary
    distribution.

    ## Episode End
    Never terminates. Truncation only by the registration's ``max_episode_steps`` (20000 for
    ``TurniLinear-v0``, the length of the thesis-scale runs).

    ## Arguments
    ``gym.make("TurniLinear-v0", A=(1, 0, 0, 1), noise="gaussian", sigma=0.05, tau=1.0, sensor_range=None)``
    (fields of :class:`TurniLinearParams`), or ``params=TurniLinearParams(...)``. ``tau`` > 1 gives coloured
    (low-pass) noise with the same stationary variance ``sigma**2`` and autocorrelation ``(1 - 1/tau)**k``.
    Vectorised: ``gym.make_vec("TurniLinear-v0", num_envs=N, vectorization_mode="vector_entry_point")``.

    ## Version History
    * v0: initial version.
    """

    metadata: dict[str, Any] = {"render_modes": [], "render_fps": 10}

    def __init__(
        self, params: TurniLinearParams | None = None, render_mode: str | None = None, **kwargs: Any
    ) -> None:
        if render_mode is not None:
            raise ValueError(
                f"render_mode must be None (TurniLinear-v0 has nothing to draw), got {render_mode!r}"
            )
        self.params: TurniLinearParams = make_params(TurniLinearParams, params, kwargs)
        self.render_mode = render_mode
        high = self.params.obs_high
        self.action_space = spaces.Box(-MOTOR_LIMIT, MOTOR_LIMIT, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, shape=(2,), dtype=np.float32)
        self._high = high
        self._A = self.params.A
        self._identity = self._A == (1.0, 0.0, 0.0, 1.0)
        self._noise = NoiseStream(self.params, n=2)

    def _observe(self, y1: float, y2: float, eta: list[float]) -> np.ndarray:
        if self._identity:
            x1 = y1 + eta[0]
            x2 = y2 + eta[1]
        else:
            a11, a12, a21, a22 = self._A
            x1 = a11 * y1 + a12 * y2 + eta[0]  # eq. 6.1
            x2 = a21 * y1 + a22 * y2 + eta[1]
        h = self._high
        return np.array((min(max(x1, -h), h), min(max(x2, -h), h)), dtype=np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        eta = self._noise.reset(self.np_random, new_rng=seed is not None)
        return self._observe(0.0, 0.0, eta), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        y1, y2 = motor_commands(action)
        return self._observe(y1, y2, self._noise.next()), 0.0, False, False, {}
