"""TurniLinear-v0 vectorised in numpy: N independent copies of eq. 6.1 per ``step`` call.

``gym.make_vec("TurniLinear-v0", num_envs=N, vectorization_mode="vector_entry_point")`` builds it, or
construct it directly: ``TurniLinearVectorEnv(num_envs=N, sigma=0.1, max_episode_steps=None)``.

Equal to N single envs: ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i`` (as ``SyncVectorEnv`` does;
a list of N seeds is used as given), each sub-env draws its noise from its own Generator
(``gymnasium.utils.seeding.np_random``, the single env's), in the same blocks, and the arithmetic is the
single env's, element by element; so observations are bit-identical to ``SyncVectorEnv`` over
``gym.make("TurniLinear-v0")`` envs with the same seeds, through autoresets too.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from turni_env.linear import MOTOR_LIMIT, TurniLinearParams, make_params
from turni_env.noise import VectorNoiseStream


class TurniLinearVectorEnv(VectorEnv):
    """``num_envs`` TurniLinear-v0 envs (see :class:`turni_env.TurniLinearEnv` for the spec).

    Shapes: ``step(actions)`` takes ``actions: (N, 2)`` motor values (saturated to ``[-1, 1]``; NaN/inf or
    another shape raise ``ValueError``) and returns ``obs: (N, 2) float32``, ``rewards: (N,)`` zeros,
    ``terminations: (N,)`` False, ``truncations: (N,)`` and ``infos = {}``.

    Episode end: all sub-envs start together and never terminate, so they truncate together after
    ``max_episode_steps`` steps (``None``: never, the default when constructed directly; ``make_vec``
    passes the registration's 20000). Autoreset is ``NEXT_STEP``: the step after the truncation returns
    the reset observations with reward 0 and ignores its actions.

    ``noise_block``: steps of noise drawn per Generator call (default 1024, fewer above 128 envs so the
    two noise buffers stay ~4 MB); it changes neither values nor results, only memory and speed.
    """

    metadata: dict[str, Any] = {
        "render_modes": [],
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        params: TurniLinearParams | None = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        noise_block: int | None = None,
        **kwargs: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be an integer >= 1 or None, got {max_episode_steps!r}")
        if render_mode is not None:
            raise ValueError(
                f"render_mode must be None (TurniLinear-v0 has nothing to draw), got {render_mode!r}"
            )
        self.params: TurniLinearParams = make_params(TurniLinearParams, params, kwargs)
        self.num_envs = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.render_mode = render_mode
        high = self.params.obs_high
        self._high = high
        self.single_action_space = spaces.Box(-MOTOR_LIMIT, MOTOR_LIMIT, shape=(2,), dtype=np.float32)
        self.single_observation_space = spaces.Box(-high, high, shape=(2,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._A = self.params.A
        self._identity = self._A == (1.0, 0.0, 0.0, 1.0)
        self._noise = VectorNoiseStream(self.params, self.num_envs, n=2, block=noise_block)
        self._shape = (self.num_envs, 2)
        self._t = 0
        self._prev_done = False
        self._started = False
        self._false = np.zeros(self.num_envs, dtype=np.bool_)
        self._true = np.ones(self.num_envs, dtype=np.bool_)
        self._rewards = np.zeros(self.num_envs, dtype=np.float64)

    def _observe(self, y: np.ndarray, eta: np.ndarray) -> np.ndarray:
        """``clip(A y + eta)`` as float32; ``y, eta: (N, 2)`` float64 (same operations as the single env)."""
        if self._identity:
            x = y + eta
        else:
            a11, a12, a21, a22 = self._A
            x = np.empty(self._shape)
            y1, y2 = y[:, 0], y[:, 1]
            x[:, 0] = a11 * y1 + a12 * y2 + eta[:, 0]  # eq. 6.1
            x[:, 1] = a21 * y1 + a22 * y2 + eta[:, 1]
        h = self._high
        np.maximum(x, -h, out=x)
        np.minimum(x, h, out=x)
        return x.astype(np.float32)

    def draw_noise(self, steps: int) -> np.ndarray:
        """The noise xi of the next ``steps`` steps, ``(steps, N, 2)``, in the order ``step`` would use it.

        For callers that evaluate eq. 6.1 themselves (the compiled loop in ``agents.fast``, which uses
        ``params.A`` and ``params.obs_high``): the env's clock advances by ``steps`` as if ``step`` had
        been called, so a later ``step`` continues the same noise stream.
        """
        if not self._started:
            raise RuntimeError("call reset() before draw_noise()")
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
            raise ValueError(f"steps must be an integer >= 0, got {steps!r}")
        if self.max_episode_steps is not None and self._t + steps > self.max_episode_steps:
            raise ValueError(
                f"steps={steps} would run past max_episode_steps={self.max_episode_steps} "
                f"(at step {self._t}); draw_noise does not truncate episodes"
            )
        eta = self._noise.take(int(steps))
        self._t += int(steps)
        return eta

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all sub-envs; ``seed``: int ``s`` (sub-env i gets ``s + i``), a list of N seeds, or None."""
        if seed is None:
            seeds: list[int | None] | None = None if self._started else [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        elif isinstance(seed, (list, tuple)):
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(
                    f"seed must be an int, None or a list of num_envs={self.num_envs} seeds, "
                    f"got a list of length {len(seeds)}"
                )
        else:
            raise ValueError(
                f"seed must be an int, None or a list of num_envs={self.num_envs} seeds, got {seed!r}"
            )
        super().reset(seed=seed if isinstance(seed, (int, np.integer)) else None)
        rngs = None if seeds is None else [seeding.np_random(s)[0] for s in seeds]
        eta = self._noise.reset(rngs)
        self._started = True
        self._t = 0
        self._prev_done = False
        return self._observe(np.zeros(self._shape), eta), {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One step of every sub-env; ``actions: (N, 2)``."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if self._prev_done:  # NEXT_STEP autoreset of all sub-envs (they truncate together)
            obs, info = self.reset()
            return obs, self._rewards.copy(), self._false.copy(), self._false.copy(), info
        y = np.asarray(actions, dtype=np.float64)
        if y.shape != self._shape:
            raise ValueError(f"actions must have shape {self._shape} (num_envs, 2), got shape {y.shape}")
        if not np.isfinite(y).all():
            raise ValueError(
                f"actions must be finite, got non-finite values in rows "
                f"{np.flatnonzero(~np.isfinite(y).all(axis=1)).tolist()}"
            )
        if y is actions:
            y = y.copy()  # do not clip the caller's array in place
        np.maximum(y, -MOTOR_LIMIT, out=y)  # saturation, as in the single env
        np.minimum(y, MOTOR_LIMIT, out=y)
        obs = self._observe(y, self._noise.next())
        self._t += 1
        if self.max_episode_steps is not None and self._t >= self.max_episode_steps:
            self._prev_done = True
            return obs, self._rewards.copy(), self._false.copy(), self._true.copy(), {}
        return obs, self._rewards.copy(), self._false.copy(), self._false.copy(), {}
