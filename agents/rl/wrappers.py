"""Gymnasium wrappers that put the thesis's world model into any RL loop.

* :class:`BackwardModellingCuriosity` keeps an online world model of the wrapped env (any ``worldmodels``
  learner, R = 1) and adds an intrinsic reward ``coef * ||v||`` — the size of the backward-modelling
  shift, the thesis's information-gain measure (§5.1) — or ``coef * E`` (the plain squared prediction
  error), optionally on top of the task reward. The model's metrics go into ``info``.
* :class:`StrategyActionWrapper` applies a strategy of §5.2.2 / §6.2.1 (PASSIVE, MIDDLE, FAR, FARLIMIT,
  FARADAPT) between whatever chooses the action (an SB3 policy, a callable, random actions) and the world
  model's virtual controller value, so any policy plays the "restricted controller" of §6.1.

Neither changes the spaces. ``reset(seed=s)`` re-initialises the world model (and the strategy) from
``s``, so a seeded episode is reproducible (the env checkers test this); ``reset()`` without a seed keeps
the model: it learns online across episodes, as the thesis's robot does.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium.utils import RecordConstructorArgs

from agents.rl.world_model import OnlineWorldModel, Transition, WorldModelParams

INTRINSIC = ("shift", "error", "none")
# info keys, named like the Rerun recording's series (agents.rerun_log; turni enjoy logs them through it)
INFO_DET, INFO_SHIFT, INFO_ERROR = "model/det", "model/shift", "model/error"
INFO_VIRTUAL = "model/virtual_action"
INFO_INTRINSIC, INFO_TASK = "reward/intrinsic", "reward/task"
INFO_ACTIVE, INFO_Y_K, INFO_Y = "strategy/active", "strategy/y_K", "strategy/y"
INFO_THRESHOLD = "strategy/threshold"  # the threshold ||v|| was compared with (absent for passive, middle)


@dataclass
class CuriosityParams:
    """The intrinsic reward of :class:`BackwardModellingCuriosity`."""

    intrinsic: str = field(
        default="shift",
        metadata={"help": "intrinsic reward: 'shift' (coef*||v||, §5.1), 'error' (coef*E) or 'none'."},
    )
    coef: float = field(default=1.0, metadata={"help": "scale of the intrinsic reward.", "range": "[0, inf)"})
    task_reward: bool = field(
        default=True, metadata={"help": "add the intrinsic reward on top of the env's own (task) reward."}
    )
    clip: float = field(
        default=10.0,
        metadata={
            "help": "clip the intrinsic reward to [0, clip] (shifts grow like 1/det(W)); 0 = no clip.",
            "range": "[0, inf)",
        },
    )

    def __post_init__(self) -> None:
        if self.intrinsic not in INTRINSIC:
            close = difflib.get_close_matches(str(self.intrinsic), INTRINSIC, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"intrinsic must be one of {INTRINSIC}, got {self.intrinsic!r}{hint}")
        if not (np.isfinite(self.coef) and self.coef >= 0):
            raise ValueError(f"coef must be a finite number >= 0, got {self.coef}")
        if not self.clip >= 0:
            raise ValueError(f"clip must be >= 0, got {self.clip}")


def _flat_box(space: gym.Space, name: str) -> gym.spaces.Box:
    if not (isinstance(space, gym.spaces.Box) and len(space.shape) == 1):
        raise ValueError(f"{name} must be a 1-D gymnasium.spaces.Box, got {space}")
    return space


def model_info(transition: Transition) -> dict[str, Any]:
    """The world model's metrics of one transition as ``info`` entries (det only where it is defined:
    NaN != NaN would make equal steps look different to the env checkers)."""
    info = {
        INFO_SHIFT: transition.shift_norm,
        INFO_ERROR: transition.error,
        INFO_VIRTUAL: transition.virtual_action,
    }
    if np.isfinite(transition.det):
        info[INFO_DET] = transition.det
    return info


def _model_rng(seed: int | None) -> np.random.Generator:
    # The model's weights get their own stream, independent of the env's np_random (which the env owns).
    return np.random.default_rng(np.random.SeedSequence(0 if seed is None else seed, spawn_key=(6,)))


class BackwardModellingCuriosity(gym.Wrapper, RecordConstructorArgs):
    """Adds ``coef * ||v||`` (or ``coef * E``) to the reward; ``info`` gets det, shift, error.

    Each step learns the world model once on ``(action, obs) -> next_obs``; the reward of that step is
    the shift (or error) of this very transition, computed before the weights change (the shift is what
    the transition would teach; §5.1). ``world_model`` is the :class:`OnlineWorldModel`.
    """

    def __init__(
        self,
        env: gym.Env,
        params: CuriosityParams | None = None,
        model: WorldModelParams | None = None,
        target_index: tuple[int, ...] | None = None,
        seed: int | None = None,
    ) -> None:
        RecordConstructorArgs.__init__(self, params=params, model=model, target_index=target_index, seed=seed)
        gym.Wrapper.__init__(self, env)
        self.params = params if params is not None else CuriosityParams()
        self.model_params = model if model is not None else WorldModelParams()
        self._act_space = _flat_box(env.action_space, "the action space")
        self._obs_space = _flat_box(env.observation_space, "the observation space")
        self._target_index = target_index
        self.world_model = self._new_model(seed)
        self._obs: np.ndarray | None = None

    def _new_model(self, seed: int | None) -> OnlineWorldModel:
        return OnlineWorldModel(
            self.model_params,
            n_action=self._act_space.shape[0],
            n_obs=self._obs_space.shape[0],
            rng=_model_rng(seed),
            target_index=self._target_index,
        )

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        if seed is not None:
            self.world_model = self._new_model(seed)
        self._obs = np.array(obs, dtype=np.float64)
        return obs, info

    def intrinsic_reward(self, transition: Transition) -> float:
        """coef * ||v|| or coef * E of one transition, clipped to [0, clip] (clip > 0)."""
        if self.params.intrinsic == "none":
            return 0.0
        raw = transition.shift_norm if self.params.intrinsic == "shift" else transition.error
        value = self.params.coef * raw
        if self.params.clip > 0:
            value = min(value, self.params.clip)
        return float(value) if np.isfinite(value) else float(self.params.clip)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        # The model learns the action the env actually applies: clipped into the action space.
        y = np.clip(np.asarray(action, dtype=np.float64), self._act_space.low, self._act_space.high)
        obs, task_reward, terminated, truncated, info = self.env.step(action)
        transition = self.world_model.learn(y, self._obs, obs)
        self._obs = np.array(obs, dtype=np.float64)
        intrinsic = self.intrinsic_reward(transition)
        reward = intrinsic + (float(task_reward) if self.params.task_reward else 0.0)
        info = dict(info)
        info.update(model_info(transition))
        info.update({INFO_INTRINSIC: intrinsic, INFO_TASK: float(task_reward)})
        return obs, reward, terminated, truncated, info


class StrategyActionWrapper(gym.Wrapper, RecordConstructorArgs):
    """The action sent is ``strategy.mix(y_K, y_hat, ||v||)``: the policy's action ``y_K`` mixed with the
    virtual controller value ``y_hat`` of the world model (eq. 6.12 for MIDDLE), clipped to the space.

    ``y_hat`` comes from the previous transition (the thesis's controller "lives in the past", §6.1):
    after sending ``y_t`` and seeing ``x_{t+1}`` the model learns, its shift gives ``y_hat = y_t + v``,
    which is mixed with the policy's next action ``y_K(x_{t+1})``. The first step of an episode has no
    ``y_hat`` and sends ``y_K``. If a :class:`BackwardModellingCuriosity` sits inside this wrapper, its
    model (via ``info``) is used; otherwise this wrapper keeps its own world model (``model``).
    """

    def __init__(
        self,
        env: gym.Env,
        strategy: str = "middle",
        strategy_params: Any = None,
        model: WorldModelParams | None = None,
        seed: int | None = None,
    ) -> None:
        RecordConstructorArgs.__init__(
            self, strategy=strategy, strategy_params=strategy_params, model=model, seed=seed
        )
        gym.Wrapper.__init__(self, env)
        from agents.strategies import StrategyParams, make_strategy

        self._make_strategy = make_strategy
        self.strategy_name = strategy
        self.strategy_params = strategy_params if strategy_params is not None else StrategyParams()
        self.strategy = make_strategy(strategy, self.strategy_params, 1)
        self._act_space = _flat_box(env.action_space, "the action space")
        self._obs_space = _flat_box(env.observation_space, "the observation space")
        self.model_params = model if model is not None else WorldModelParams()
        self._own_model: OnlineWorldModel | None = None  # created lazily if no inner curiosity wrapper
        self._seed = seed
        self._obs: np.ndarray | None = None
        self._y_hat: np.ndarray | None = None
        self._shift_norm = 0.0

    @property
    def world_model(self) -> OnlineWorldModel | None:
        """The model whose virtual controller values are used: the inner curiosity's, else our own."""
        if self._own_model is not None:
            return self._own_model
        try:
            return self.env.get_wrapper_attr("world_model")
        except AttributeError:
            return None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        if seed is not None:
            self._seed = seed
            self.strategy = self._make_strategy(self.strategy_name, self.strategy_params, 1)
            self._own_model = None
        self._obs = np.array(obs, dtype=np.float64)
        self._y_hat, self._shift_norm = None, 0.0
        return obs, info

    def mix(self, y_K: np.ndarray) -> tuple[np.ndarray, bool]:
        """(n_action,) action to send and whether the strategy was active, for the policy's y_K."""
        y_K = np.asarray(y_K, dtype=np.float64).reshape(1, -1)
        if self._y_hat is None:  # first step of an episode: no pattern learnt yet (as the agents loop, t = 0)
            return np.clip(y_K[0], self._act_space.low, self._act_space.high), False
        y, active = self.strategy.mix(y_K, self._y_hat.reshape(1, -1), np.array([self._shift_norm]))
        y = np.clip(np.asarray(y, dtype=np.float64)[0], self._act_space.low, self._act_space.high)
        return y, bool(np.asarray(active).reshape(-1)[0])

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        threshold = float(self.strategy.threshold[0])
        y, active = self.mix(action)
        sent = y.astype(self._act_space.dtype)
        obs, reward, terminated, truncated, info = self.env.step(sent)
        if INFO_VIRTUAL in info and INFO_SHIFT in info:  # an inner curiosity wrapper learnt the model
            self._y_hat, self._shift_norm = np.asarray(info[INFO_VIRTUAL]), float(info[INFO_SHIFT])
        else:
            if self._own_model is None:
                n_act, n_obs = self._act_space.shape[0], self._obs_space.shape[0]
                self._own_model = OnlineWorldModel(self.model_params, n_act, n_obs, _model_rng(self._seed))
            transition = self._own_model.learn(sent, self._obs, obs)
            self._y_hat, self._shift_norm = transition.virtual_action, transition.shift_norm
            info = dict(info)
            info.update(model_info(transition))
        self._obs = np.array(obs, dtype=np.float64)
        info = dict(info)
        info.update({INFO_ACTIVE: active, INFO_Y_K: np.asarray(action, dtype=np.float64), INFO_Y: y})
        if np.isfinite(threshold):  # only switching strategies have one (NaN != NaN would fail the checker)
            info[INFO_THRESHOLD] = threshold
        return obs, reward, terminated, truncated, info
