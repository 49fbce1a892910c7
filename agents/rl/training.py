"""Training a stable-baselines3 agent on a Turni env: the env stack, the learning curve, the outputs.

``train(params, out_dir)`` builds ``n_envs`` copies of ``gym.make(env, **env_kwargs)`` wrapped (inside
out) in :class:`BackwardModellingCuriosity` (if ``intrinsic != 'none'``), :class:`StrategyActionWrapper`
(if ``strategy`` is set) and SB3's ``Monitor``, vectorised with SB3's ``DummyVecEnv`` or
``SubprocVecEnv``; trains PPO, SAC or TD3 for ``steps`` env steps with a tqdm bar; writes

* ``model.zip``  — the SB3 model (``PPO.load``);
* ``run.json``   — every parameter, so ``turni enjoy`` rebuilds the same env stack;
* ``world_model.npz`` — the learner state of env 0's world model at the end (if the stack has one),
  so ``turni enjoy`` continues with the model the agent trained with;
* ``curve.json`` — the learning curve: per finished episode the total step count, the return the agent
  optimised and the task return (without the intrinsic reward);
* ``curve.png``  — that curve.

torch and SB3 are imported lazily; ``torch.set_num_threads(threads)`` (default 1: for these small MLPs on
2 cores one thread is 4-17x faster than two, docs/interpretation/rl.md "Timing").
"""

from __future__ import annotations

import difflib
import functools
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.rl import INSTALL
from agents.rl.world_model import WorldModelParams
from agents.rl.wrappers import (
    INFO_TASK,
    BackwardModellingCuriosity,
    CuriosityParams,
    StrategyActionWrapper,
)

ALGOS = ("ppo", "sac", "td3")
VEC = ("dummy", "subproc")


def require_sb3() -> Any:
    """The stable_baselines3 module; a missing extra names the pip install that fixes it."""
    try:
        import stable_baselines3
    except ImportError as err:  # pragma: no cover - the rl extra is installed in CI
        raise ImportError(f"stable-baselines3 and torch are needed for RL: {INSTALL}") from err
    return stable_baselines3


def set_threads(threads: int) -> None:
    """torch.set_num_threads(threads) (1 by default everywhere in turni)."""
    import torch

    torch.set_num_threads(int(threads))


@dataclass
class TrainParams:
    """One SB3 training run (the flags of ``turni train``)."""

    env: str = field(default="Turni-v0", metadata={"help": "registered Gymnasium env id."})
    algo: str = field(default="ppo", metadata={"help": f"SB3 algorithm, one of {', '.join(ALGOS)}."})
    steps: int = field(default=100_000, metadata={"help": "env steps to train.", "range": "[1, inf)"})
    seed: int = field(default=0, metadata={"help": "seed of the agent and the envs."})
    n_envs: int = field(default=1, metadata={"help": "envs per process (SB3 VecEnv).", "range": "[1, 256]"})
    vec: str = field(default="dummy", metadata={"help": "vectorisation: 'dummy' (one process) or 'subproc'."})
    intrinsic: str = field(
        default="none", metadata={"help": "intrinsic reward: 'shift' (||v||, §5.1), 'error' or 'none'."}
    )
    intrinsic_coef: float = field(default=1.0, metadata={"help": "scale of the intrinsic reward."})
    intrinsic_clip: float = field(default=10.0, metadata={"help": "clip of the intrinsic reward; 0 = none."})
    task_reward: bool = field(
        default=True, metadata={"help": "keep the env's task reward besides the intrinsic."}
    )
    strategy: str = field(
        default="",
        metadata={
            "help": "if set, the policy is the restricted controller of this strategy "
            "(passive, middle, far, farlimit, faradapt)."
        },
    )
    # SB3 hyperparameters; 0 = SB3's default for the algorithm (ent_coef's default is 0 anyway)
    learning_rate: float = field(default=0.0, metadata={"help": "SB3 learning_rate; 0 = SB3's default."})
    n_steps: int = field(
        default=0, metadata={"help": "PPO rollout length per env; 0 = SB3's default (2048)."}
    )
    batch_size: int = field(default=0, metadata={"help": "minibatch size; 0 = SB3's default."})
    n_epochs: int = field(default=0, metadata={"help": "PPO epochs per rollout; 0 = SB3's default (10)."})
    discount: float = field(default=0.0, metadata={"help": "SB3 gamma, the RL discount; 0 = SB3's default."})
    ent_coef: float = field(default=0.0, metadata={"help": "PPO entropy coefficient.", "range": "[0, inf)"})
    net_arch: str = field(
        default="", metadata={"help": "hidden sizes of the MLPs, e.g. '64,64' (default: SB3's)."}
    )
    threads: int = field(default=1, metadata={"help": "torch threads (1 is fastest for small MLPs)."})
    progress: bool = field(default=True, metadata={"help": "show a tqdm progress bar."})

    def __post_init__(self) -> None:
        for name, value, allowed in (("algo", self.algo, ALGOS), ("vec", self.vec, VEC)):
            if value not in allowed:
                close = difflib.get_close_matches(str(value), allowed, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ValueError(f"{name} must be one of {allowed}, got {value!r}{hint}")
        if not (isinstance(self.steps, int) and self.steps >= 1):
            raise ValueError(f"steps must be an integer >= 1, got {self.steps}")
        if not (isinstance(self.n_envs, int) and 1 <= self.n_envs <= 256):
            raise ValueError(f"n_envs must be an integer in [1, 256], got {self.n_envs}")
        for name in ("learning_rate", "n_steps", "batch_size", "n_epochs", "discount", "ent_coef"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0 (0 = SB3's default), got {getattr(self, name)}")
        if self.threads < 1:
            raise ValueError(f"threads must be >= 1, got {self.threads}")
        CuriosityParams(intrinsic=self.intrinsic, coef=self.intrinsic_coef, clip=self.intrinsic_clip)
        if self.net_arch:
            parse_net_arch(self.net_arch)

    def curiosity(self) -> CuriosityParams:
        return CuriosityParams(
            intrinsic=self.intrinsic,
            coef=self.intrinsic_coef,
            task_reward=self.task_reward,
            clip=self.intrinsic_clip,
        )


def parse_net_arch(text: str) -> list[int]:
    try:
        sizes = [int(part) for part in text.split(",") if part.strip()]
    except ValueError as err:
        raise ValueError(f"net_arch must be comma-separated integers like '64,64', got {text!r}") from err
    if not sizes or min(sizes) < 1:
        raise ValueError(f"net_arch must be comma-separated integers >= 1 like '64,64', got {text!r}")
    return sizes


def make_env(
    env_id: str,
    env_kwargs: dict[str, Any] | None = None,
    curiosity: CuriosityParams | None = None,
    strategy: str = "",
    strategy_params: Any = None,
    model: WorldModelParams | None = None,
    monitor: bool = True,
) -> gym.Env:
    """``gym.make(env_id)`` wrapped in curiosity (inside), strategy, then SB3's Monitor (outside)."""
    import turni_env  # noqa: F401  (registers Turni-v0, TurniLinear-v0)

    env = gym.make(env_id, **(env_kwargs or {}))
    if curiosity is not None and curiosity.intrinsic != "none":
        env = BackwardModellingCuriosity(env, curiosity, model)
    if strategy:
        env = StrategyActionWrapper(env, strategy, strategy_params, model)
    if monitor:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env)
    return env


def make_vec(
    params: TrainParams,
    env_kwargs: dict[str, Any] | None = None,
    model: WorldModelParams | None = None,
    strategy_params: Any = None,
) -> Any:
    """``params.n_envs`` envs of :func:`make_env` in an SB3 DummyVecEnv / SubprocVecEnv."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    factory = functools.partial(
        make_env, params.env, env_kwargs, params.curiosity(), params.strategy, strategy_params, model
    )
    cls = DummyVecEnv if params.vec == "dummy" else SubprocVecEnv
    return cls([factory] * params.n_envs)


def algo_kwargs(params: TrainParams, hyperparams: dict[str, Any] | None = None) -> dict[str, Any]:
    """SB3 constructor kwargs: the flags that are set, then ``hyperparams`` (key:value) on top."""
    names = {"learning_rate": "learning_rate", "batch_size": "batch_size", "discount": "gamma"}
    if params.algo == "ppo":
        names.update({"n_steps": "n_steps", "n_epochs": "n_epochs", "ent_coef": "ent_coef"})
    kwargs = {sb3: getattr(params, ours) for ours, sb3 in names.items() if getattr(params, ours) != 0}
    if params.net_arch:
        kwargs["policy_kwargs"] = {"net_arch": parse_net_arch(params.net_arch)}
    kwargs.update(hyperparams or {})
    return kwargs


class _CurveCallback:
    """SB3 callback recording finished episodes (step, return, task return) and driving a tqdm bar.

    recorder: an :class:`agents.rl.playback.Recorder` that gets every step of env 0 (``turni train
    --rerun``: the world model's det, shift, error while the agent trains).
    """

    def __new__(cls, total: int, progress: bool, recorder: Any = None) -> Any:
        from stable_baselines3.common.callbacks import BaseCallback

        class CurveCallback(BaseCallback):
            def __init__(self) -> None:
                super().__init__()
                self.steps: list[int] = []
                self.returns: list[float] = []
                self.task_returns: list[float] = []
                self._task = None
                self._bar = None

            def _on_training_start(self) -> None:
                self._task = np.zeros(self.training_env.num_envs)
                space = self.training_env.action_space
                self._low, self._high = space.low, space.high
                if progress:
                    from tqdm.auto import tqdm

                    self._bar = tqdm(total=total, desc="train", unit="step", smoothing=0.1)

            def _on_step(self) -> bool:
                infos, rewards = self.locals["infos"], self.locals["rewards"]
                if recorder is not None:
                    info0, done0 = infos[0], bool(self.locals["dones"][0])
                    obs0 = self.locals["new_obs"][0]
                    if done0 and "terminal_observation" in info0:  # the VecEnv has reset already
                        obs0 = info0["terminal_observation"]
                    action0 = np.clip(self.locals["actions"][0], self._low, self._high)
                    recorder.add(obs0, action0, float(rewards[0]), info0, done0)
                for i, info in enumerate(infos):
                    self._task[i] += float(info.get(INFO_TASK, rewards[i]))
                    if "episode" in info:  # Monitor: the episode just ended
                        self.steps.append(int(self.num_timesteps))
                        self.returns.append(float(info["episode"]["r"]))
                        self.task_returns.append(float(self._task[i]))
                        self._task[i] = 0.0
                if self._bar is not None:
                    self._bar.update(self.num_timesteps - self._bar.n)
                return True

            def _on_training_end(self) -> None:
                if self._bar is not None:
                    self._bar.close()

        return CurveCallback()


@dataclass
class TrainResult:
    """Where a run wrote its outputs and how fast it was."""

    out_dir: Path
    model_path: Path
    curve_path: Path
    png_path: Path
    seconds: float
    steps_per_s: float
    agent: Any = None  # the trained SB3 model (in memory)


def train(
    params: TrainParams,
    out_dir: str | Path,
    env_kwargs: dict[str, Any] | None = None,
    hyperparams: dict[str, Any] | None = None,
    model: WorldModelParams | None = None,
    strategy_params: Any = None,
    rerun: Any = None,
) -> TrainResult:
    """Train ``params.algo`` on ``params.env``; write model.zip, run.json, curve.json, curve.png.

    rerun: an :class:`agents.rerun_log.RerunLog`; env 0's steps go to it (live per step in spawn /
    connect mode, in bulk at the end when saving). The caller closes it.
    """
    sb3 = require_sb3()
    set_threads(params.threads)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model_params = model if model is not None else WorldModelParams()
    vec = make_vec(params, env_kwargs, model_params, strategy_params)
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[params.algo]
    agent = cls(
        "MlpPolicy", vec, seed=params.seed, verbose=0, device="cpu", **algo_kwargs(params, hyperparams)
    )
    recorder = None
    if rerun is not None:
        from agents.rl.playback import Recorder

        recorder = Recorder(rerun.log_step if rerun.mode != "save" else None)
    callback = _CurveCallback(params.steps, params.progress, recorder)
    start = time.perf_counter()
    agent.learn(total_timesteps=params.steps, callback=callback)
    seconds = time.perf_counter() - start
    if recorder is not None and rerun.mode == "save":
        rerun.log_trace(recorder.rollout().trace())
    world_model = vec.get_attr("world_model", indices=[0])[0] if vec.has_attr("world_model") else None
    if world_model is not None:
        np.savez(out / "world_model.npz", **world_model.state_dict())
    vec.close()
    model_path = out / "model.zip"
    agent.save(model_path)
    run = {
        "train": asdict(params),
        "env_kwargs": env_kwargs or {},
        "hyperparams": hyperparams or {},
        "model": asdict(model_params),
        "strategy_params": asdict(strategy_params) if strategy_params is not None else None,
        "seconds": seconds,
        "steps_per_s": params.steps / seconds,
    }
    (out / "run.json").write_text(json.dumps(run, indent=1, default=str) + "\n")
    curve = {
        "env": params.env,
        "algo": params.algo,
        "intrinsic": params.intrinsic,
        "steps": callback.steps,
        "returns": callback.returns,
        "task_returns": callback.task_returns,
    }
    curve_path = out / "curve.json"
    curve_path.write_text(json.dumps(curve, indent=1) + "\n")
    png_path = plot_curve(curve, out / "curve.png")
    return TrainResult(out, model_path, curve_path, png_path, seconds, params.steps / seconds, agent)


def plot_curve(curve: dict[str, Any], path: Path) -> Path:
    """Episode returns over env steps (and the task return when an intrinsic reward was added)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(curve["steps"], curve["returns"], ".-", lw=1, ms=3, label="return (optimised)")
    if curve.get("intrinsic", "none") != "none":
        ax.plot(curve["steps"], curve["task_returns"], ".-", lw=1, ms=3, label="task return")
    ax.set_xlabel("env steps")
    ax.set_ylabel("episode return")
    ax.set_title(f"{curve['algo'].upper()} on {curve['env']}")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def load_run(model_path: str | Path) -> tuple[Any, dict[str, Any]]:
    """(SB3 model, run.json dict) of a model written by :func:`train`."""
    model_path = Path(model_path)
    run_path = model_path.parent / "run.json"
    if not model_path.exists():
        raise ValueError(f"model file {str(model_path)!r} does not exist")
    if not run_path.exists():
        raise ValueError(f"run.json next to the model ({str(run_path)!r}) does not exist")
    sb3 = require_sb3()
    run = json.loads(run_path.read_text())
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[run["train"]["algo"]]
    return cls.load(model_path, device="cpu"), run
