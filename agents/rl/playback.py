"""Running a trained SB3 policy on the env stack it was trained on (``turni enjoy``).

:func:`rollout` rebuilds the wrappers from ``run.json`` (curiosity, strategy; no Monitor), drives
``steps`` steps with the policy's deterministic action and returns a :class:`Rollout`: per-step arrays
of what the Rerun layer shows (model det/shift/error, rewards, actions, speeds, strategy activity, pose;
:meth:`Rollout.columns` in the schema of :mod:`agents.rerun_log`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.rl.training import TrainParams, make_env
from agents.rl.world_model import WorldModelParams
from agents.rl.wrappers import (
    INFO_ACTIVE,
    INFO_DET,
    INFO_ERROR,
    INFO_SHIFT,
    INFO_TASK,
    INFO_THRESHOLD,
    INFO_Y,
)

# on_step(t, values, pose): values by the Rerun schema's entity path (agents.rerun_log.SCHEMA), pose (x, y,
# theta) or None
StepCallback = Callable[[int, dict[str, Any], "tuple[float, float, float] | None"], None]


@dataclass
class Rollout:
    """Per-step arrays of a rollout, S steps.

    obs (S, n_obs) the observation after the step; action (S, n_action) the policy's action;
    sent (S, n_action) the command the env got (after a strategy); reward, task_reward (S,);
    det, shift, error, threshold (S,) (NaN where the stack has no world model / strategy);
    active (S,) bool; pose (S, 3) x, y (m), theta (rad), NaN if the env reports none;
    episode_returns: returns of the finished episodes; strategy: the stack has a strategy.
    """

    obs: np.ndarray
    action: np.ndarray
    sent: np.ndarray
    reward: np.ndarray
    task_reward: np.ndarray
    det: np.ndarray
    shift: np.ndarray
    error: np.ndarray
    threshold: np.ndarray
    active: np.ndarray
    pose: np.ndarray
    episode_returns: list[float]
    strategy: bool = False  # the stack has a strategy (its active flag means something)
    wheels: bool = True  # obs[:2] are two wheel speeds (turni's robots); else no robot/* series

    def columns(self) -> dict[str, np.ndarray]:
        """The rollout as the Rerun schema's series (agents.rerun_log.SCHEMA): entity path -> (S,) or
        (S, k). The world model's and the strategy's series only where the stack has them."""
        cols = {
            "model/det": self.det, "model/shift": self.shift, "model/error": self.error,
            "strategy/threshold": self.threshold,
            "action/y": self.sent, "action/policy": self.action,
            "reward": self.reward, "reward/task": self.task_reward,
        }  # fmt: skip
        if self.wheels:
            cols.update(wheel_series(self.obs.T))
        if self.strategy:
            cols["strategy/active"] = self.active.astype(np.float64)
        return cols

    def trace(self) -> Any:
        """The rollout as a one-replica :class:`agents.types.Trace` (what agents.rerun_log logs).

        forward / turn are ``(x1 + x2) / 2`` and ``(x2 - x1) / 2`` of the observation (two wheel speeds).
        """
        from agents.types import Trace

        S = self.obs.shape[0]
        tr = Trace.empty(
            S, 1, pose=bool(np.isfinite(self.pose).all()), motors=self.sent.shape[1], wheels=self.wheels
        )
        tr.det[:, 0], tr.shift_norm[:, 0], tr.error[:, 0] = self.det, self.shift, self.error
        tr.active[:, 0], tr.threshold[:, 0] = self.active, self.threshold
        if tr.forward is not None and tr.turn is not None:
            tr.forward[:, 0] = 0.5 * (self.obs[:, 0] + self.obs[:, 1])
            tr.turn[:, 0] = 0.5 * (self.obs[:, 1] - self.obs[:, 0])
        tr.y[:, 0] = self.sent
        if tr.pose is not None:
            tr.pose[:, 0] = self.pose
        return tr


def env_from_run(run: dict[str, Any]) -> Any:
    """The env stack of a training run (as :func:`agents.rl.training.make_env` built it), unmonitored."""
    from agents.strategies import StrategyParams

    params = TrainParams.from_run(run["train"])
    strategy_params = StrategyParams(**run["strategy_params"]) if run.get("strategy_params") else None
    return make_env(
        params.env,
        run.get("env_kwargs") or {},
        params.curiosity(),
        params.strategy,
        strategy_params,
        WorldModelParams(**run["model"]),
        monitor=False,
    )


def rollout(
    model: Any,
    run: dict[str, Any],
    steps: int,
    seed: int = 0,
    on_step: StepCallback | None = None,
    world_model_state: dict[str, Any] | None = None,
) -> Rollout:
    """``steps`` steps of ``model.predict(obs, deterministic=True)`` on the run's env, reset with ``seed``.

    on_step: called after every step (e.g. the live Rerun view) with the step's Trace-field values.
    world_model_state: a learner state (``world_model.npz`` of the run) to start the env's world model
    from, instead of a fresh model.
    """
    env = env_from_run(run)
    try:
        return drive(env, model, steps, seed, on_step, world_model_state)
    finally:
        env.close()


class Recorder:
    """Collects one env's steps (observation, action, reward, ``info``) into a :class:`Rollout`, and
    optionally hands each step to ``on_step`` (the live Rerun view). Used by :func:`drive` and by
    ``turni train --rerun`` (env 0 of the training VecEnv)."""

    def __init__(self, on_step: StepCallback | None = None, wheels: bool = True) -> None:
        self.on_step = on_step
        self.wheels = wheels  # obs[:2] are wheel speeds: log the robot/* series
        self.rows: dict[str, list[Any]] = {k: [] for k in _FIELDS}
        self.episode_returns: list[float] = []
        self._episode = 0.0
        self.strategy = False  # set once a step reports the strategy's flag

    def add(
        self, obs: np.ndarray, action: np.ndarray, reward: float, info: dict[str, Any], done: bool
    ) -> None:
        """One step: ``obs`` the observation it produced, ``action`` the policy's action."""
        t = len(self.rows["obs"])
        obs = np.asarray(obs, dtype=np.float64).reshape(-1)
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        pose = (info["x"], info["y"], info.get("theta", np.nan)) if "x" in info else (np.nan,) * 3
        row = {
            "obs": obs, "action": action, "sent": np.asarray(info.get(INFO_Y, action), dtype=np.float64),
            "reward": float(reward), "task_reward": float(info.get(INFO_TASK, reward)),
            "det": info.get(INFO_DET, np.nan), "shift": info.get(INFO_SHIFT, np.nan),
            "error": info.get(INFO_ERROR, np.nan), "threshold": info.get(INFO_THRESHOLD, np.nan),
            "active": bool(info.get(INFO_ACTIVE, False)), "pose": np.asarray(pose, dtype=np.float64),
        }  # fmt: skip
        for k, v in row.items():
            self.rows[k].append(v)
        self.strategy = self.strategy or INFO_ACTIVE in info
        if self.on_step is not None:
            values = {
                "action/y": row["sent"], "action/policy": action,
                "reward": row["reward"], "reward/task": row["task_reward"],
                **(wheel_series(obs) if self.wheels else {}),
            }  # fmt: skip
            for key, path in _INFO_PATHS:
                if key in info:
                    values[path] = info[key]
            if INFO_ACTIVE in info:
                values["strategy/active"] = float(row["active"])
            self.on_step(t, values, pose if "x" in info else None)
        self._episode += float(reward)
        if done:
            self.episode_returns.append(self._episode)
            self._episode = 0.0

    def rollout(self) -> Rollout:
        if not self.rows["obs"]:
            raise ValueError("the recorder has no steps")
        arrays = {k: np.asarray(v, dtype=bool if k == "active" else np.float64) for k, v in self.rows.items()}
        return Rollout(
            **arrays, episode_returns=list(self.episode_returns), strategy=self.strategy, wheels=self.wheels
        )


def wheel_series(obs: np.ndarray) -> dict[str, np.ndarray]:
    """The robot/* series of turni's robots from obs[:2] (the two wheel speeds; obs (n_obs,) or
    (n_obs, S)): forward (x1 + x2) / 2, turn (x2 - x1) / 2, the wheels themselves."""
    return {
        "robot/forward": 0.5 * (obs[0] + obs[1]),
        "robot/turn": 0.5 * (obs[1] - obs[0]),
        "robot/wheels": np.asarray(obs[:2]).T,
    }


def has_wheels(env_id: str) -> bool:
    """True for turni's robots, whose first two observations are the measured wheel speeds."""
    from agents.world import ENVS

    return str(env_id) in ENVS


_INFO_PATHS = ((INFO_DET, "model/det"), (INFO_SHIFT, "model/shift"), (INFO_ERROR, "model/error"),
               (INFO_THRESHOLD, "strategy/threshold"))  # fmt: skip  # info key -> the Rerun schema's entity
_FIELDS = (
    "obs",
    "action",
    "sent",
    "reward",
    "task_reward",
    "det",
    "shift",
    "error",
    "threshold",
    "active",
    "pose",
)


def drive(
    env: Any,
    policy: Any,
    steps: int,
    seed: int = 0,
    on_step: StepCallback | None = None,
    world_model_state: dict[str, Any] | None = None,
) -> Rollout:
    """Drive ``env`` for ``steps`` steps with ``policy``: an SB3 model (deterministic ``predict``) or
    any callable ``obs -> action`` — e.g. the thesis's Turni controller as the restricted controller of
    a :class:`~agents.rl.wrappers.StrategyActionWrapper`. The env is reset with ``seed`` first."""
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    act = (lambda o: policy.predict(o, deterministic=True)[0]) if hasattr(policy, "predict") else policy
    obs, _ = env.reset(seed=seed)
    if world_model_state is not None:
        env.get_wrapper_attr("world_model").load_state_dict(world_model_state)
    spec = getattr(env.unwrapped, "spec", None)
    recorder = Recorder(on_step, wheels=spec is None or has_wheels(spec.id))
    for _ in range(steps):
        action = np.asarray(act(obs), dtype=env.action_space.dtype)
        obs, reward, terminated, truncated, info = env.step(action)
        recorder.add(obs, action, float(reward), info, terminated or truncated)
        if terminated or truncated:
            obs, _ = env.reset()
    return recorder.rollout()
