"""Running a trained SB3 policy on the env stack it was trained on (``turni enjoy``).

:func:`rollout` rebuilds the wrappers from ``run.json`` (curiosity, strategy; no Monitor), drives
``steps`` steps with the policy's deterministic action and returns a :class:`Rollout`: per-step arrays
of what the Rerun layer shows (model det/shift/error, rewards, speeds, strategy activity, pose).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.rl.training import TrainParams, make_env
from agents.rl.world_model import WorldModelParams
from agents.rl.wrappers import INFO_ACTIVE, INFO_DET, INFO_ERROR, INFO_SHIFT, INFO_TASK


@dataclass
class Rollout:
    """Per-step arrays of a rollout, S steps.

    obs (S, n_obs) the observation after the step; action (S, n_action) the policy's action;
    reward, task_reward, det, shift, error (S,) (NaN where the stack has no world model);
    active (S,) bool; pose (S, 3) x, y (m), theta (rad), NaN if the env reports none;
    episode_returns: returns of the finished episodes.
    """

    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    task_reward: np.ndarray
    det: np.ndarray
    shift: np.ndarray
    error: np.ndarray
    active: np.ndarray
    pose: np.ndarray
    episode_returns: list[float]


def env_from_run(run: dict[str, Any]) -> Any:
    """The env stack of a training run (as :func:`agents.rl.training.make_env` built it), unmonitored."""
    from agents.strategies import StrategyParams

    params = TrainParams(**run["train"])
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


def rollout(model: Any, run: dict[str, Any], steps: int, seed: int = 0) -> Rollout:
    """``steps`` steps of ``model.predict(obs, deterministic=True)`` on the run's env, reset with ``seed``."""
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    env = env_from_run(run)
    obs, _ = env.reset(seed=seed)
    n_obs, n_act = env.observation_space.shape[0], env.action_space.shape[0]
    out = Rollout(
        obs=np.empty((steps, n_obs)), action=np.empty((steps, n_act)),
        reward=np.empty(steps), task_reward=np.empty(steps), det=np.full(steps, np.nan),
        shift=np.full(steps, np.nan), error=np.full(steps, np.nan), active=np.zeros(steps, bool),
        pose=np.full((steps, 3), np.nan), episode_returns=[],
    )  # fmt: skip
    episode = 0.0
    for t in range(steps):
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        out.obs[t], out.action[t], out.reward[t] = obs, action, float(reward)
        out.task_reward[t] = float(info.get(INFO_TASK, reward))
        out.det[t] = info.get(INFO_DET, np.nan)
        out.shift[t] = info.get(INFO_SHIFT, np.nan)
        out.error[t] = info.get(INFO_ERROR, np.nan)
        out.active[t] = bool(info.get(INFO_ACTIVE, False))
        if "x" in info:
            out.pose[t] = info["x"], info["y"], info.get("theta", np.nan)
        episode += float(reward)
        if terminated or truncated:
            out.episode_returns.append(episode)
            episode = 0.0
            obs, _ = env.reset()
    env.close()
    return out
