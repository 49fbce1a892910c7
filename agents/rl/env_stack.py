"""The env stack of ``turni train``: ``gym.make`` wrapped in curiosity, strategy and SB3's Monitor, and
its vectorisation (SB3's DummyVecEnv / SubprocVecEnv, or the env's own Gymnasium vector env through
:func:`agents.rl.to_sb3`); :func:`check_setup` builds it once before any work, so bad input fails early.
"""

from __future__ import annotations

import difflib
import functools
import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym

from agents.rl.train_params import TrainParams, algo_class
from agents.rl.world_model import WorldModelParams
from agents.rl.wrappers import BackwardModellingCuriosity, CuriosityParams, StrategyActionWrapper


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
            how = "use --seed" if key == "seed" else "the device is cpu, the verbosity fixed"
            raise ValueError(f"--hyperparams: {key!r} is set by turni train ({how})")
    _probe_agent(cls, params, env_kwargs, hyperparams, model, strategy_params)


def _probe_agent(
    cls: Any,
    params: TrainParams,
    env_kwargs: dict[str, Any] | None,
    hyperparams: dict[str, Any] | None,
    model: WorldModelParams | None,
    strategy_params: Any,
) -> None:
    """Construct the agent once on one env (a few ms): SB3 checks its arguments there (asserts, types)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.rl.train_params import algo_kwargs

    kwargs = algo_kwargs(params, hyperparams)
    integers = ("n_steps", "batch_size", "n_epochs", "buffer_size", "learning_starts", "gradient_steps")
    numbers = ("gamma", "gae_lambda", "vf_coef", "max_grad_norm", "tau")  # SB3 takes strings here silently
    for key in (*integers, *numbers):
        value = kwargs.get(key)
        ok = isinstance(value, int if key in integers else (int, float)) and not isinstance(value, bool)
        if value is not None and not ok:
            what = "an integer" if key in integers else "a number"
            raise ValueError(f"--hyperparams: {key} must be {what}, got {value!r}")
    vec = DummyVecEnv([
        lambda: make_env(params.env, env_kwargs, params.curiosity(), params.strategy, strategy_params, model,
                         monitor=False)
    ])  # fmt: skip
    try:
        cls("MlpPolicy", vec, device="cpu", verbose=0, **kwargs)
    except (AssertionError, TypeError, ValueError, RuntimeError) as err:  # torch: e.g. net_arch [-1]
        raise ValueError(f"{params.algo.upper()} refuses the arguments {kwargs}: {err}") from err
    finally:
        vec.close()
