"""Training a stable-baselines3 agent on any Gymnasium Box env: the env stack, outputs, honest step counts.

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

The parameters are in :mod:`agents.rl.train_params`, the env stack in :mod:`agents.rl.env_stack`
(both re-exported here). torch and SB3 are imported lazily; ``torch.set_num_threads(threads)``
(default 1: for these small MLPs on 2 cores one thread is 4-17x faster than two,
docs/interpretation/rl.md "Training script defaults").
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.rl import INSTALL
from agents.rl.env_stack import check_setup, make_env, make_vec, vec_kind
from agents.rl.train_params import (
    ALGOS,
    ON_POLICY,
    VEC,
    TrainParams,
    algo_class,
    algo_kwargs,
    check_types,
    parse_net_arch,
    require_sb3,
    set_threads,
)
from agents.rl.world_model import WorldModelParams

__all__ = [  # the parameters and the env stack are re-exported: their names were here first
    "ALGOS", "VEC", "TrainParams", "TrainResult", "algo_class", "algo_kwargs", "check_setup", "check_types",
    "make_env", "make_vec", "parse_net_arch", "planned_timesteps", "require_sb3", "set_threads", "train",
    "vec_kind",
]  # fmt: skip

ZERO_REWARD_HINT = (
    "the reward was 0 on every step so far: the agent has nothing to learn (the Turni envs are task-free "
    "by default); pass --env-kwargs task:forward, or --intrinsic shift for the curiosity reward"
)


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
    interrupted: bool = False  # Ctrl-C/SIGTERM stopped learn(): everything up to then is saved


def make_logger(params: TrainParams, out: Path) -> Any:
    """SB3's logger: ``out/logs/progress.csv`` (and TensorBoard files there when tensorboard is installed,
    as it is with the ``rl`` extra), stdout tables with ``verbose >= 1``, and with ``tensorboard_log``
    SB3's own layout, a run folder ``<tensorboard_log>/<ALGO>_<N>`` numbered after the last one."""
    from stable_baselines3.common.logger import Logger, make_output_format
    from stable_baselines3.common.utils import get_latest_run_id

    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    tb = importlib.util.find_spec("tensorboard") is not None
    formats = [make_output_format("csv", str(logs))] + (
        [make_output_format("tensorboard", str(logs))] if tb else []
    )
    if params.verbose >= 1:
        formats.append(make_output_format("stdout", str(logs)))
    if params.tensorboard_log:
        if not tb:
            raise ImportError(f"--tensorboard-log needs tensorboard: {INSTALL}")
        name = params.algo.upper()
        folder = (
            Path(params.tensorboard_log) / f"{name}_{get_latest_run_id(params.tensorboard_log, name) + 1}"
        )
        formats.append(make_output_format("tensorboard", str(folder)))
    return Logger(str(logs), formats)


def trained_agent_path(path: str) -> Path:
    """The model.zip of ``-i/--trained-agent`` (a turni train folder or a zip); ValueError if missing."""
    zip_path = Path(path) / "model.zip" if Path(path).is_dir() else Path(path)
    if not zip_path.is_file():
        raise ValueError(
            f"--trained-agent: no SB3 model at {str(zip_path)!r} (a turni train folder or a .zip)"
        )
    return zip_path


def load_trained_agent(
    params: TrainParams, vec: Any, kwargs: dict[str, Any], warn: Callable[[str], None]
) -> Any:
    """``-i``: the SB3 model of ``params.trained_agent`` on ``vec``, with its replay buffer
    (``replay_buffer.pkl`` beside the zip) for SAC/TD3 when there is one (rl-zoo3's continuation)."""
    zip_path = trained_agent_path(params.trained_agent)
    fixed = ("policy_kwargs", "n_steps", "buffer_size")  # the zip's network and buffer sizes hold
    dropped = sorted(k for k in kwargs if k in fixed)
    if dropped:
        warn(f"--trained-agent: {', '.join(dropped)} are the trained agent's; the values given are ignored")
    keep = {k: v for k, v in kwargs.items() if k not in fixed}
    agent = algo_class(params.algo).load(zip_path, env=vec, device=params.device, seed=params.seed, **keep)
    buffer = zip_path.parent / REPLAY_BUFFER
    if params.algo not in ON_POLICY:
        if buffer.is_file():
            agent.load_replay_buffer(buffer)
        else:
            warn(f"--trained-agent: no {REPLAY_BUFFER} beside {zip_path} (written with "
                 "--save-replay-buffer); continuing with an empty replay buffer")  # fmt: skip
    return agent


REPLAY_BUFFER = "replay_buffer.pkl"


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
    eval_env_kwargs: dict[str, Any] | None = None,
) -> TrainResult:
    """Train ``params.algo`` on ``params.env``; write the outputs listed in the module docstring.

    rerun: an :class:`agents.rerun_log.RerunLog`; env 0's steps go to it (live per step in spawn /
    connect mode, in bulk at the end when saving). The caller closes it. warn: where the zero-reward
    warning goes (default ``warnings.warn``). eval_env_kwargs: on top of ``env_kwargs`` for the
    evaluation env (rl-zoo3's ``--eval-env-kwargs``).
    """
    from stable_baselines3.common.callbacks import CallbackList

    from agents.rl.callbacks import (
        CurveCallback,
        WorldModelLogger,
        checkpoint_callbacks,
        eval_callbacks,
        plot_curve,
    )  # fmt: skip
    from agents.rl.policy_file import save_policy

    require_sb3()
    set_threads(params.threads)
    model_params = model if model is not None else WorldModelParams()
    check_setup(params, env_kwargs, hyperparams, model_params, strategy_params)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    vec = make_vec(params, env_kwargs, model_params, strategy_params, monitor_dir=out / "monitor")
    kwargs = algo_kwargs(params, hyperparams)
    if params.trained_agent:
        agent = load_trained_agent(params, vec, kwargs, warn or (lambda m: None))
    else:
        agent = algo_class(params.algo)(
            "MlpPolicy", vec, seed=params.seed, verbose=params.verbose, device=params.device, **kwargs
        )
    agent.verbose = params.verbose
    agent.set_logger(make_logger(params, out))
    start_timesteps = int(agent.num_timesteps)  # > 0 when continuing a trained agent
    planned, chunk = planned_timesteps(params, agent)
    recorder = None
    if rerun is not None:
        from agents.rl.playback import Recorder, has_wheels

        recorder = Recorder(rerun.log_step if rerun.mode != "save" else None, wheels=has_wheels(params.env))
    curve = CurveCallback(planned, params.progress, recorder, ZERO_REWARD_HINT, warn)
    callbacks: list[Any] = [curve, WorldModelLogger()]
    eval_env = None
    if 0 < params.eval_freq <= planned:  # no empty eval/ and checkpoints/ when no evaluation is due
        limit = {"max_episode_steps": params.eval_max_steps} if params.eval_max_steps else {}
        eval_env = make_vec(  # the training env's kind (SB3 warns otherwise), one env
            dataclasses.replace(params, n_envs=1, vec=vec_kind(params)),
            {**(env_kwargs or {}), **(eval_env_kwargs or {}), **limit}, model_params, strategy_params,
        )  # fmt: skip
        eval_env.seed(params.seed + 10_000)  # its own episodes, reproducible
        callbacks += eval_callbacks(params, eval_env, out, save_policy)
    elif params.save_freq > 0:
        callbacks += checkpoint_callbacks(params, out)
    start = time.perf_counter()
    interrupted = False
    try:
        agent.learn(total_timesteps=params.steps, callback=CallbackList(callbacks),
                    reset_num_timesteps=not params.trained_agent,
                    **({"log_interval": params.log_interval} if params.log_interval > 0 else {}))  # fmt: skip
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM (the CLI turns it into one): keep what was trained
        interrupted = True
    seconds = time.perf_counter() - start
    timesteps = int(agent.num_timesteps) - start_timesteps
    agent.logger.close()  # flushes and closes logs/progress.csv (and the TensorBoard writer)
    if eval_env is not None:
        eval_env.close()
    if recorder is not None and rerun.mode == "save":
        done = recorder.rollout()
        rerun.log_columns(0, done.columns(), done.pose if np.isfinite(done.pose).all() else None)
    world_model = vec.get_attr("world_model", indices=[0])[0] if vec.has_attr("world_model") else None
    if world_model is not None:
        from agents.storage import savez

        savez(out / "world_model.npz", compress=False, **world_model.state_dict())
    vec.close()
    model_path = out / "model.zip"
    agent.save(model_path)
    if params.save_replay_buffer and params.algo not in ON_POLICY:
        agent.save_replay_buffer(out / REPLAY_BUFFER)
    policy_path, _ = save_policy(agent, out, params.algo)
    zero = curve.zero_reward()
    run = {
        "train": asdict(params),
        "env_kwargs": env_kwargs or {},
        "eval_env_kwargs": eval_env_kwargs or {},
        "hyperparams": hyperparams or {},
        "model": asdict(model_params),
        "strategy_params": asdict(strategy_params) if strategy_params is not None else None,
        "vec": vec_kind(params),
        "steps_requested": params.steps,
        "timesteps": timesteps,
        "timesteps_total": int(agent.num_timesteps),  # with -i: the trained agent's steps too
        "rollout": chunk,
        "seconds": seconds,
        "steps_per_s": timesteps / seconds,
        "zero_reward": zero,
        "interrupted": interrupted,
    }
    _write_json(out / "run.json", run)
    curve_data = {"env": params.env, "algo": params.algo, "intrinsic": params.intrinsic, **curve.data()}
    curve_path = out / "curve.json"
    _write_json(curve_path, curve_data)
    png_path = plot_curve(curve_data, out / "curve.png")
    return TrainResult(
        out, model_path, policy_path, curve_path, png_path, seconds, timesteps, timesteps / seconds, chunk,
        zero, agent, interrupted,
    )  # fmt: skip
