"""The SB3 callbacks of ``turni train``: the learning curve and progress bar, evaluation and checkpoints.

:class:`CurveCallback` records, over windows of about 1 % of the run, the mean reward per step the agent
optimised and the task reward (without the intrinsic part) — a curve that is never empty, also when the
episodes outlast the run (TurniLinear-v0's are 20,000 steps) — and the returns of finished episodes
(from SB3's ``Monitor``). It warns once when the reward has been 0 on every step of the first 1,000
steps (or of the whole run if shorter). :func:`eval_callbacks` are SB3's ``EvalCallback`` (periodic
deterministic evaluation on a separate env, ``best_model.zip``) and ``CheckpointCallback``, plus the
best policy weights-only (``eval/policy.pt``). :class:`WorldModelLogger` writes the world model's figures
(det, shift, error, the strategy's active fraction) into SB3's logger (``logs/progress.csv``, TensorBoard).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback

from agents.rl.wrappers import INFO_ACTIVE, INFO_DET, INFO_ERROR, INFO_SHIFT, INFO_TASK


class CurveCallback(BaseCallback):  # type: ignore[misc]
    """Reward per step over windows, episode returns, a tqdm bar of ``total`` steps, the zero-reward check.

    recorder: an :class:`agents.rl.playback.Recorder` that gets every step of env 0 (``turni train
    --rerun``: the world model's det, shift, error while the agent trains).
    """

    def __init__(
        self,
        total: int,
        progress: bool,
        recorder: Any = None,
        zero_reward_hint: str = "",
        warn: Callable[[str], None] | None = None,
    ) -> None:
        super().__init__()
        self.total, self.progress, self.recorder, self.hint = total, progress, recorder, zero_reward_hint
        self.warn = warn if warn is not None else (lambda m: warnings.warn(m, UserWarning, stacklevel=3))
        self.window = max(total // 100, 1)
        self.steps: list[int] = []
        self.returns: list[float] = []
        self.task_returns: list[float] = []
        self.envs: list[int] = []  # the env each finished episode ran in
        self.window_steps: list[int] = []
        self.reward_per_step: list[float] = []
        self.task_reward_per_step: list[float] = []
        self._sums = np.zeros(2)  # optimised, task reward in the current window
        self._count = 0
        self._abs_reward = 0.0  # sum of |optimised reward| over the run
        self._warned = False
        self._task: np.ndarray = np.zeros(1)
        self._bar: Any = None
        self._start = 0  # the model's step count at the start (> 0 when continuing a trained agent)

    def _on_training_start(self) -> None:
        self._start = int(self.model.num_timesteps)
        self._task = np.zeros(self.training_env.num_envs)
        space = self.training_env.action_space
        assert isinstance(space, gym.spaces.Box), f"turni train needs a Box action space, got {space}"
        self._low, self._high = space.low, space.high
        if self.progress:
            from tqdm.auto import tqdm

            self._bar = tqdm(total=self.total, desc="train", unit="step", smoothing=0.1)

    def _on_step(self) -> bool:
        infos, rewards = self.locals["infos"], np.asarray(self.locals["rewards"], dtype=np.float64)
        if self.recorder is not None:
            info0, done0 = infos[0], bool(self.locals["dones"][0])
            obs0 = self.locals["new_obs"][0]
            if done0 and "terminal_observation" in info0:  # the VecEnv has reset already
                obs0 = info0["terminal_observation"]
            action0 = np.clip(self.locals["actions"][0], self._low, self._high)
            self.recorder.add(obs0, action0, float(rewards[0]), info0, done0)
        task = np.array([float(info.get(INFO_TASK, r)) for info, r in zip(infos, rewards, strict=True)])
        self._task += task
        self._sums += (rewards.sum(), task.sum())
        self._count += len(rewards)
        self._abs_reward += float(np.abs(rewards).sum())
        for i, info in enumerate(infos):
            if "episode" in info:  # Monitor / VecMonitor: the episode just ended
                self.steps.append(int(self.num_timesteps))
                self.returns.append(float(info["episode"]["r"]))
                self.task_returns.append(float(self._task[i]))
                self.envs.append(i)
                self._task[i] = 0.0
        if self._count >= self.window:
            self._flush()
        if self._bar is not None:
            self._bar.update(self.num_timesteps - self._start - self._bar.n)
        return True

    def _flush(self) -> None:
        if self._count == 0:
            return
        self.window_steps.append(int(self.num_timesteps))
        self.reward_per_step.append(float(self._sums[0] / self._count))
        self.task_reward_per_step.append(float(self._sums[1] / self._count))
        self._sums[:] = 0.0
        self._count = 0
        if not self._warned and self._abs_reward == 0.0 and self.num_timesteps >= min(self.total, 1000):
            self._warned = True
            self.warn(f"after {self.num_timesteps} steps: {self.hint}")

    def _on_training_end(self) -> None:
        self._flush()
        if self._bar is not None:
            self._bar.close()

    def zero_reward(self) -> bool:
        """True if the optimised reward was 0 on every step of the run."""
        return self._abs_reward == 0.0

    def data(self) -> dict[str, Any]:
        """The curve as JSON-ready lists (curve.json)."""
        return {
            "window_steps": self.window_steps,
            "reward_per_step": self.reward_per_step,
            "task_reward_per_step": self.task_reward_per_step,
            "steps": self.steps,
            "returns": self.returns,
            "task_returns": self.task_returns,
            "envs": self.envs,
        }


class WorldModelLogger(BaseCallback):  # type: ignore[misc]
    """The world model's figures in SB3's logger, averaged over each rollout and all envs:
    ``world_model/det``, ``world_model/shift`` (|v|), ``world_model/error`` (E) and
    ``strategy/active_fraction`` — each only when the env stack reports it (curiosity or strategy
    wrappers; a NaN det, e.g. of a model whose target is not the action's size, is left out)."""

    KEYS = {INFO_DET: "world_model/det", INFO_SHIFT: "world_model/shift", INFO_ERROR: "world_model/error",
            INFO_ACTIVE: "strategy/active_fraction"}  # fmt: skip

    def __init__(self) -> None:
        super().__init__()
        self._sums: dict[str, float] = {}
        self._counts: dict[str, int] = {}

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            for key, name in self.KEYS.items():
                if key in info:
                    value = float(info[key])
                    if np.isfinite(value):
                        self._sums[name] = self._sums.get(name, 0.0) + value
                        self._counts[name] = self._counts.get(name, 0) + 1
        return True

    def _on_rollout_end(self) -> None:
        for name, total in self._sums.items():
            self.logger.record_mean(name, total / self._counts[name])  # a mean of the rollouts
        self._sums.clear()
        self._counts.clear()


def checkpoint_callbacks(params: Any, out: Path) -> list[Any]:
    """SB3's CheckpointCallback (``out/checkpoints``) every ``save_freq`` env steps (0: every
    ``eval_freq``; -1: none). SB3 counts calls: ``freq // n_envs``."""
    steps = params.eval_freq if params.save_freq == 0 else params.save_freq
    if steps <= 0:
        return []
    freq = max(steps // params.n_envs, 1)
    buffer = bool(getattr(params, "save_replay_buffer", False))
    checkpoint = CheckpointCallback(
        save_freq=freq, save_path=str(out / "checkpoints"), name_prefix="model", save_replay_buffer=buffer
    )
    return [checkpoint]


def eval_callbacks(params: Any, eval_env: Any, out: Path, save_policy: Any) -> list[Any]:
    """SB3's EvalCallback (into ``out/eval``) every ``params.eval_freq`` env steps (SB3 counts calls:
    ``eval_freq // n_envs``) and the checkpoints of :func:`checkpoint_callbacks`."""
    freq = max(params.eval_freq // params.n_envs, 1)

    class SaveBestPolicy(BaseCallback):  # type: ignore[misc]
        """On a new best evaluation: the policy weights-only into ``out/eval`` (turni enjoy --model)."""

        def _on_step(self) -> bool:
            save_policy(self.model, out / "eval", params.algo)
            return True

    evaluate = EvalCallback(
        eval_env, callback_on_new_best=SaveBestPolicy(), n_eval_episodes=params.eval_episodes,
        eval_freq=freq, log_path=str(out / "eval"), best_model_save_path=str(out / "eval"),
        deterministic=True, verbose=0,
    )  # fmt: skip
    return [evaluate, *checkpoint_callbacks(params, out)]


MAX_LABELLED_ENVS = 8  # more envs than this: one line each, one legend entry for all


def curve_figure(curve: dict[str, Any]) -> Any:
    """Mean reward per step over the run (left) and the returns of finished episodes, one line per env
    (right; an env's episodes follow each other, the envs run side by side). Ticks in steps (20k)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import EngFormatter, MaxNLocator

    fig, (ax, ax_ep) = plt.subplots(1, 2, figsize=(10, 3.6), layout="constrained")
    intrinsic = curve.get("intrinsic", "none") != "none"
    ax.plot(curve["window_steps"], curve["reward_per_step"], ".-", lw=1, ms=3, label="reward (optimised)")
    if intrinsic:
        ax.plot(curve["window_steps"], curve["task_reward_per_step"], ".-", lw=1, ms=3, label="task reward")
    ax.set_xlabel("env steps (all envs)")
    ax.set_ylabel("mean reward per step")
    ax.set_title("reward per step, over windows of 1 % of the run", fontsize=9)
    ax.legend(loc="best", fontsize=8)
    if curve["steps"]:
        steps, returns = np.asarray(curve["steps"]), np.asarray(curve["returns"])
        tasks = np.asarray(curve["task_returns"])
        envs = np.asarray(curve.get("envs") or [0] * len(steps))
        ids = sorted(set(envs.tolist()))
        colours = plt.get_cmap("tab10" if len(ids) <= 10 else "viridis")(np.linspace(0, 1, max(len(ids), 2)))
        for k, i in enumerate(ids):
            sel = envs == i
            many = len(ids) > MAX_LABELLED_ENVS
            label = (
                (f"env {i}" if not many else f"one line per env ({len(ids)} envs)")
                if k == 0 or not many
                else None
            )
            ax_ep.plot(steps[sel], returns[sel], ".-", lw=1, ms=3, color=colours[k], label=label)
            if intrinsic:
                ax_ep.plot(steps[sel], tasks[sel], ":", lw=1, color=colours[k],
                           label="task return (dotted)" if k == 0 else None)  # fmt: skip
        ax_ep.legend(loc="best", fontsize=7, ncol=2 if len(ids) > 4 else 1)
    else:
        ax_ep.text(0.5, 0.5, "no episode finished\n(episodes outlast the run)", ha="center", va="center",
                   transform=ax_ep.transAxes)  # fmt: skip
    ax_ep.set_xlabel("env steps (all envs) at the episode's end")
    ax_ep.set_ylabel("episode return" + (" (optimised)" if intrinsic else ""))
    ax_ep.set_title("returns of finished episodes", fontsize=9)
    for a in (ax, ax_ep):
        a.xaxis.set_major_locator(MaxNLocator(5))
        a.xaxis.set_major_formatter(EngFormatter(sep=""))
    fig.suptitle(f"{curve['algo'].upper()} on {curve['env']}")
    return fig


def plot_curve(curve: dict[str, Any], path: Path) -> Path:
    """:func:`curve_figure` written to ``path`` (atomically)."""
    import matplotlib.pyplot as plt

    from agents.storage import atomic_write

    fig = curve_figure(curve)
    with atomic_write(path) as fh:  # a killed run leaves no half-written PNG
        fig.savefig(fh, dpi=100, format="png")
    plt.close(fig)
    return path
