"""Training a stable-baselines3 agent on a Turni env: the env stack, the outputs, honest step counts.

``train(params, out_dir)`` builds ``n_envs`` copies of ``gym.make(env, **env_kwargs)`` wrapped (inside
out) in :class:`BackwardModellingCuriosity` (if ``intrinsic != 'none'``), :class:`StrategyActionWrapper`
(if ``strategy`` is set) and SB3's ``Monitor``, vectorised with SB3's ``DummyVecEnv`` / ``SubprocVecEnv``
— or, without per-env wrappers, the env's own Gymnasium vector env through :func:`agents.rl.to_sb3`
(``vec='native'``; ``'auto'`` picks it when it exists and ``n_envs > 1``); trains PPO, SAC or TD3 and writes

* ``policy.pt`` + ``policy.json`` — the policy, weights only (no pickle; what ``turni enjoy`` loads);
* ``model.zip``  — the SB3 model (``PPO.load`` unpickles it: only for files you trust);
* ``run.json``   — every parameter and the real step count, so ``turni enjoy`` rebuilds the env stack;
* ``world_model.npz`` — env 0's world-model state at the end (if the stack has one);
* ``monitor/*.monitor.csv`` — SB3's Monitor episode files; ``logs/progress.csv`` — SB3's logger
  (and TensorBoard event files in ``logs/`` when ``tensorboard`` is installed);
* ``eval/`` — with ``eval_freq > 0``: SB3's ``EvalCallback`` (``evaluations.npz``, ``best_model.zip``,
  the best policy weights-only) and ``checkpoints/`` (SB3's ``CheckpointCallback``);
* ``curve.json`` / ``curve.png`` — the mean reward per step over windows of the run (never empty) and
  the returns of finished episodes (the optimised and the task return).

**Steps.** SB3 always finishes the rollout it started: PPO trains whole rollouts of
``n_steps × n_envs`` steps, SAC/TD3 whole vector steps of ``n_envs``. ``steps`` is the minimum; the run
trains :func:`planned_timesteps` (``ceil(steps / rollout) * rollout``) and every output reports the real
count (``model.num_timesteps``).

torch and SB3 are imported lazily; ``torch.set_num_threads(threads)`` (default 1: for these small MLPs on
2 cores one thread is 4-17x faster than two, docs/interpretation/rl.md "Timing").
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import importlib.util
import inspect
import json
import math
import time
import typing
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.rl import INSTALL
from agents.rl.world_model import WorldModelParams
from agents.rl.wrappers import BackwardModellingCuriosity, CuriosityParams, StrategyActionWrapper

ALGOS = ("ppo", "sac", "td3")
VEC = ("auto", "native", "dummy", "subproc")
ZERO_REWARD_HINT = (
    "the reward was 0 on every step so far: the agent has nothing to learn (the Turni envs are task-free "
    "by default); pass --env-kwargs task:forward, or --intrinsic shift for the curiosity reward"
)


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
    steps: int = field(
        default=100_000,
        metadata={
            "help": "env steps to train, at least: SB3 finishes the rollout it started (PPO: whole "
            "rollouts of n_steps x n_envs), the outputs report the real count.",
            "range": "[1, inf)",
        },
    )
    seed: int = field(default=0, metadata={"help": "seed of the agent and the envs.", "range": "[0, 2**32)"})
    n_envs: int = field(
        default=1, metadata={"help": "envs stepped together (SB3 VecEnv).", "range": "[1, 256]"}
    )
    vec: str = field(
        default="auto",
        metadata={
            "help": "vectorisation: 'native' (the env's own Gymnasium vector env through agents.rl.to_sb3; "
            "not with --intrinsic/--strategy), 'dummy' (SB3 DummyVecEnv), 'subproc' (SB3 SubprocVecEnv) "
            "or 'auto' (native when the env has one and n_envs > 1, else dummy)."
        },
    )
    intrinsic: str = field(
        default="none", metadata={"help": "intrinsic reward: 'shift' (||v||, §5.1), 'error' or 'none'."}
    )
    intrinsic_coef: float = field(
        default=1.0, metadata={"help": "scale of the intrinsic reward.", "range": "[0, inf)"}
    )
    intrinsic_clip: float = field(
        default=10.0, metadata={"help": "clip of the intrinsic reward; 0 = none.", "range": "[0, inf)"}
    )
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
    learning_rate: float = field(
        default=0.0, metadata={"help": "SB3 learning_rate; 0 = SB3's default.", "range": "[0, inf)"}
    )
    n_steps: int = field(
        default=0,
        metadata={"help": "PPO rollout length per env; 0 = SB3's default (2048).", "range": "[0, inf)"},
    )
    batch_size: int = field(
        default=0, metadata={"help": "minibatch size; 0 = SB3's default.", "range": "[0, inf)"}
    )
    n_epochs: int = field(
        default=0, metadata={"help": "PPO epochs per rollout; 0 = SB3's default (10).", "range": "[0, inf)"}
    )
    discount: float = field(
        default=0.0, metadata={"help": "SB3 gamma, the RL discount; 0 = SB3's default.", "range": "[0, 1]"}
    )
    ent_coef: float = field(default=0.0, metadata={"help": "PPO entropy coefficient.", "range": "[0, inf)"})
    net_arch: str = field(
        default="", metadata={"help": "hidden sizes of the MLPs, e.g. '64,64' (default: SB3's)."}
    )
    eval_freq: int = field(
        default=25_000,
        metadata={
            "help": "evaluate the deterministic policy every this many env steps (SB3 EvalCallback, "
            "rl-zoo3's default) and keep a checkpoint; 0 = never.",
            "range": "[0, inf)",
        },
    )
    eval_episodes: int = field(
        default=5, metadata={"help": "episodes per evaluation (on a separate env).", "range": "[1, inf)"}
    )
    eval_max_steps: int = field(
        default=1000,
        metadata={
            "help": "steps of an evaluation episode at most (TurniLinear-v0's episodes are 20,000 steps: "
            "evaluating them would cost more than training); 0 = the env's own limit.",
            "range": "[0, inf)",
        },
    )
    threads: int = field(
        default=1, metadata={"help": "torch threads (1 is fastest for small MLPs).", "range": "[1, 64]"}
    )
    progress: bool = field(default=True, metadata={"help": "show a tqdm progress bar."})

    def __post_init__(self) -> None:
        check_types(self)
        for name, value, allowed in (("algo", self.algo, ALGOS), ("vec", self.vec, VEC)):
            if value not in allowed:
                close = difflib.get_close_matches(str(value), allowed, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ValueError(f"{name} must be one of {allowed}, got {value!r}{hint}")
        if self.steps < 1:
            raise ValueError(f"steps must be an integer >= 1, got {self.steps}")
        if not 0 <= self.seed < 2**32:
            raise ValueError(f"seed must be an integer in [0, 2**32), got {self.seed}")
        if not 1 <= self.n_envs <= 256:
            raise ValueError(f"n_envs must be an integer in [1, 256], got {self.n_envs}")
        for name in ("learning_rate", "n_steps", "batch_size", "n_epochs", "ent_coef", "eval_freq",
                     "eval_max_steps"):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0 (0 = SB3's default), got {value}")
        if not (math.isfinite(self.discount) and 0 <= self.discount <= 1):
            raise ValueError(f"discount must be in [0, 1] (0 = SB3's default), got {self.discount}")
        if self.eval_episodes < 1:
            raise ValueError(f"eval_episodes must be an integer >= 1, got {self.eval_episodes}")
        if not 1 <= self.threads <= 64:
            raise ValueError(f"threads must be an integer in [1, 64], got {self.threads}")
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

    def wrapped(self) -> bool:
        """True if every env carries a wrapper of its own (curiosity or strategy)."""
        return self.intrinsic != "none" or bool(self.strategy)


def check_types(obj: Any) -> None:
    """TypeError naming the field when a dataclass field holds a value of the wrong kind (e.g. from
    TOML: ``learning_rate = "fast"``); ints are accepted for float fields and converted."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        tp, value = hints[f.name], getattr(obj, f.name)
        if tp is float and isinstance(value, int) and not isinstance(value, bool):
            object.__setattr__(obj, f.name, float(value))
            continue
        kinds = {bool: (bool,), int: (int,), float: (float,), str: (str,)}.get(tp)
        if kinds is None:
            continue
        if not isinstance(value, kinds) or (tp is int and isinstance(value, bool)):
            what = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}[tp]
            raise TypeError(f"{f.name} must be {what}, got {value!r}")


def parse_net_arch(text: str) -> list[int]:
    try:
        sizes = [int(part) for part in text.split(",") if part.strip()]
    except ValueError as err:
        raise ValueError(f"net_arch must be comma-separated integers like '64,64', got {text!r}") from err
    if not sizes or min(sizes) < 1:
        raise ValueError(f"net_arch must be comma-separated integers >= 1 like '64,64', got {text!r}")
    return sizes


def algo_class(algo: str) -> Any:
    sb3 = require_sb3()
    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]


def make_env(
    env_id: str,
    env_kwargs: dict[str, Any] | None = None,
    curiosity: CuriosityParams | None = None,
    strategy: str = "",
    strategy_params: Any = None,
    model: WorldModelParams | None = None,
    monitor: bool = True,
    monitor_file: str | None = None,
) -> gym.Env:
    """``gym.make(env_id)`` wrapped in curiosity (inside), strategy, then SB3's Monitor (outside;
    ``monitor_file``: its CSV, SB3 appends ``.monitor.csv``)."""
    import turni_env  # noqa: F401  (registers Turni-v0, TurniLinear-v0)

    env = gym.make(env_id, **(env_kwargs or {}))
    if curiosity is not None and curiosity.intrinsic != "none":
        env = BackwardModellingCuriosity(env, curiosity, model)
    if strategy:
        env = StrategyActionWrapper(env, strategy, strategy_params, model)
    if monitor:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env, filename=monitor_file)
    return env


def vec_kind(params: TrainParams) -> str:
    """'native', 'dummy' or 'subproc': what ``params.vec`` means for this env and stack."""
    import turni_env  # noqa: F401

    native = gym.spec(params.env).vector_entry_point is not None
    if params.vec == "native":
        if not native:
            raise ValueError(f"vec 'native': {params.env} has no vector entry point (use dummy or subproc)")
        if params.wrapped():
            raise ValueError(
                "vec 'native' steps the env's own vector env, which cannot hold the per-env wrappers of "
                "--intrinsic / --strategy (use dummy or subproc)"
            )
        return "native"
    if params.vec == "auto":
        return "native" if native and params.n_envs > 1 and not params.wrapped() else "dummy"
    return params.vec


def make_vec(
    params: TrainParams,
    env_kwargs: dict[str, Any] | None = None,
    model: WorldModelParams | None = None,
    strategy_params: Any = None,
    monitor_dir: Path | None = None,
) -> Any:
    """``params.n_envs`` envs as an SB3 VecEnv (:func:`vec_kind`): per-env Monitors, or a VecMonitor
    around the native vector env; their CSV files go to ``monitor_dir`` if given."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    kind = vec_kind(params)
    if monitor_dir is not None:
        monitor_dir.mkdir(parents=True, exist_ok=True)
    if kind == "native":
        from agents.rl.vec_env import to_sb3

        envs = gym.make_vec(
            params.env, num_envs=params.n_envs, vectorization_mode="vector_entry_point", **(env_kwargs or {})
        )
        return VecMonitor(to_sb3(envs), filename=None if monitor_dir is None else str(monitor_dir / "vec"))
    factories: list[Callable[[], gym.Env]] = [
        functools.partial(
            make_env, params.env, env_kwargs, params.curiosity(), params.strategy, strategy_params, model,
            monitor_file=None if monitor_dir is None else str(monitor_dir / str(i)),
        )
        for i in range(params.n_envs)
    ]  # fmt: skip
    return (DummyVecEnv if kind == "dummy" else SubprocVecEnv)(factories)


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


def check_setup(
    params: TrainParams,
    env_kwargs: dict[str, Any] | None = None,
    hyperparams: dict[str, Any] | None = None,
    model: WorldModelParams | None = None,
    strategy_params: Any = None,
) -> None:
    """ValueError (naming the flag) for everything that would otherwise fail once the work started:
    the env id, the env kwargs, the spaces, the world model, the hyperparameter names and values."""
    import turni_env  # noqa: F401

    try:
        gym.spec(params.env)
    except gym.error.Error as err:
        raise ValueError(f"--env: {err}") from err
    vec_kind(params)
    try:
        env = make_env(params.env, env_kwargs, params.curiosity(), params.strategy, strategy_params, model,
                       monitor=False)  # fmt: skip
    except (TypeError, ValueError) as err:
        raise ValueError(f"--env-kwargs {env_kwargs or {}} for {params.env}: {err}") from err
    try:
        space = env.action_space
        if not (isinstance(space, gym.spaces.Box) and len(space.shape) == 1):
            raise ValueError(f"--env {params.env}: turni train needs a 1-D Box action space, got {space}")
    finally:
        env.close()
    cls = algo_class(params.algo)
    known = set(inspect.signature(cls.__init__).parameters) - {"self", "policy", "env", "_init_setup_model"}
    for key in hyperparams or {}:
        if key not in known:
            close = difflib.get_close_matches(key, sorted(known), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"--hyperparams: {params.algo.upper()} has no parameter {key!r}{hint}")
    for key in ("seed", "device", "verbose"):
        if key in (hyperparams or {}):
            raise ValueError(f"--hyperparams: {key!r} is set by turni train (use --{key} if it is a flag)")


def planned_timesteps(params: TrainParams, agent: Any) -> tuple[int, int]:
    """(the steps the run will train, its chunk): SB3 trains whole rollouts of ``chunk`` env steps."""
    n_envs = agent.n_envs
    if hasattr(agent, "n_steps"):  # on-policy: rollouts of n_steps per env
        chunk = agent.n_steps * n_envs
    else:
        freq = agent.train_freq
        unit = getattr(freq.unit, "value", freq.unit)
        chunk = freq.frequency * n_envs if unit == "step" else n_envs
    return math.ceil(params.steps / chunk) * chunk, chunk


@dataclass
class TrainResult:
    """Where a run wrote its outputs, how many steps it trained and how fast."""

    out_dir: Path
    model_path: Path
    policy_path: Path
    curve_path: Path
    png_path: Path
    seconds: float
    timesteps: int  # model.num_timesteps: what was trained
    steps_per_s: float  # timesteps / seconds
    rollout: int  # SB3's chunk: timesteps is a multiple of it
    zero_reward: bool  # the optimised reward was 0 on every step
    agent: Any = None  # the trained SB3 model (in memory)


def _logger_formats() -> list[str]:
    return ["csv"] + (["tensorboard"] if importlib.util.find_spec("tensorboard") is not None else [])


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, default=str, allow_nan=False) + "\n")
    tmp.replace(path)


def train(
    params: TrainParams,
    out_dir: str | Path,
    env_kwargs: dict[str, Any] | None = None,
    hyperparams: dict[str, Any] | None = None,
    model: WorldModelParams | None = None,
    strategy_params: Any = None,
    rerun: Any = None,
    warn: Callable[[str], None] | None = None,
) -> TrainResult:
    """Train ``params.algo`` on ``params.env``; write the outputs listed in the module docstring.

    rerun: an :class:`agents.rerun_log.RerunLog`; env 0's steps go to it (live per step in spawn /
    connect mode, in bulk at the end when saving). The caller closes it. warn: where the zero-reward
    warning goes (default ``warnings.warn``).
    """
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.logger import configure

    from agents.rl.callbacks import CurveCallback, eval_callbacks, plot_curve
    from agents.rl.policy_file import save_policy

    require_sb3()
    set_threads(params.threads)
    model_params = model if model is not None else WorldModelParams()
    check_setup(params, env_kwargs, hyperparams, model_params, strategy_params)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    vec = make_vec(params, env_kwargs, model_params, strategy_params, monitor_dir=out / "monitor")
    agent = algo_class(params.algo)(
        "MlpPolicy", vec, seed=params.seed, verbose=0, device="cpu", **algo_kwargs(params, hyperparams)
    )
    agent.set_logger(configure(str(out / "logs"), _logger_formats()))
    planned, chunk = planned_timesteps(params, agent)
    recorder = None
    if rerun is not None:
        from agents.rl.playback import Recorder

        recorder = Recorder(rerun.log_step if rerun.mode != "save" else None)
    curve = CurveCallback(planned, params.progress, recorder, ZERO_REWARD_HINT, warn)
    callbacks: list[Any] = [curve]
    eval_env = None
    if params.eval_freq > 0:
        limit = {"max_episode_steps": params.eval_max_steps} if params.eval_max_steps else {}
        eval_env = make_vec(  # the training env's kind (SB3 warns otherwise), one env
            dataclasses.replace(params, n_envs=1, vec=vec_kind(params)),
            {**(env_kwargs or {}), **limit}, model_params, strategy_params,
        )  # fmt: skip
        eval_env.seed(params.seed + 10_000)  # its own episodes, reproducible
        callbacks += eval_callbacks(params, eval_env, out, save_policy)
    start = time.perf_counter()
    agent.learn(total_timesteps=params.steps, callback=CallbackList(callbacks))
    seconds = time.perf_counter() - start
    timesteps = int(agent.num_timesteps)
    if eval_env is not None:
        eval_env.close()
    if recorder is not None and rerun.mode == "save":
        rerun.log_trace(recorder.rollout().trace())
    world_model = vec.get_attr("world_model", indices=[0])[0] if vec.has_attr("world_model") else None
    if world_model is not None:
        np.savez(out / "world_model.npz", **world_model.state_dict())
    vec.close()
    model_path = out / "model.zip"
    agent.save(model_path)
    policy_path, _ = save_policy(agent, out, params.algo)
    zero = curve.zero_reward()
    run = {
        "train": asdict(params),
        "env_kwargs": env_kwargs or {},
        "hyperparams": hyperparams or {},
        "model": asdict(model_params),
        "strategy_params": asdict(strategy_params) if strategy_params is not None else None,
        "vec": vec_kind(params),
        "steps_requested": params.steps,
        "timesteps": timesteps,
        "rollout": chunk,
        "seconds": seconds,
        "steps_per_s": timesteps / seconds,
        "zero_reward": zero,
    }
    _write_json(out / "run.json", run)
    curve_data = {"env": params.env, "algo": params.algo, "intrinsic": params.intrinsic, **curve.data()}
    curve_path = out / "curve.json"
    _write_json(curve_path, curve_data)
    png_path = plot_curve(curve_data, out / "curve.png")
    return TrainResult(
        out, model_path, policy_path, curve_path, png_path, seconds, timesteps, timesteps / seconds, chunk,
        zero, agent,
    )  # fmt: skip
