"""The loop's world: R replicas of a body behind one small batched interface, the :class:`World` protocol.

Any object with these members is a world the loop can run (a user's own robot included):

============== =================================================================================
``R``          number of replicas (int).
``n_motors``   motors n >= 1: the loop sends commands ``y (R, n)`` in [-1, 1] (int).
``n_obs``      sensors m >= 1: observations ``x (R, m)`` (int).
``has_pose``   whether ``step`` returns poses ``(R, 3)`` (x, y, theta) (bool).
``reset``      ``reset(seeds) -> x (R, m)``: replica r starts from ``seeds[r]``.
``step``       ``step(y) -> (x (R, m), pose (R, 3) or None)``: one control step of every replica.
============== =================================================================================

Optional members, read where present (``getattr``):

* ``done (R,) bool`` and ``reset_obs (R, m)`` after each ``step``: replica r's episode ended with that
  step (``terminated`` or ``truncated``); ``x[r]`` is its last observation (the consequence of ``y[r]``,
  the model's target) and ``reset_obs[r]`` the first of its next episode (what the controller and the
  ``action+obs`` model see next). The loop records ``done`` in the trace and keeps learning.
* ``contact (R,) bool`` after each ``step``: touching a wall or an obstacle (the trace's ``contact``).
* ``motor_sensors``: the indices of the n sensors that measure the motors' response (the Turni robots'
  two wheel speeds); then ``det`` is the determinant of that square block of d x_hat / d y.
* ``wheels`` (bool): sensors 0 and 1 are the left and right wheel speeds, so the trace records the
  forward and turning speed; ``action_low``, ``action_high`` ``(n,)``: the env's action bounds the
  commands are scaled to (informative; a Gym world scales them itself); ``name`` for messages;
  ``state_dict``/``load_state_dict`` for checkpoints; ``arena_size``/``geometry`` for Rerun.

Our three robots implement it: ``TurniLinear-v0`` in the env's native numpy vector env
(:class:`LinearWorld`), ``Turni-v0``/``TurniIR-v0`` (pymunk) as R envs side by side that also report
the robot poses (:class:`PhysicalWorld`). Neither has an episode limit here: the loop's runs are as long
as asked (the registrations' ``max_episode_steps`` belong to ``gym.make`` users).

Every other Gymnasium env runs through :class:`GymWorld`: a registered id (``gym.make``, R copies), an
env factory, or a ``gymnasium.vector.VectorEnv``. Its action space must be a ``Box`` of shape (n,) with
finite bounds, its observation space a float ``Box`` of shape (m,); anything else is refused before any
step with one line naming the env and why. **The one place commands are scaled**:
:meth:`GymWorld.to_action` maps the loop's ``y`` in [-1, 1] affinely onto the action bounds,
``a = low + (y + 1) / 2 * (high - low)``; the model learns in the loop's units. Episode ends reset that
replica (Gym's own ``TimeLimit`` included), as above.

Seeds: replica r's env is reset with ``seeds[r]`` (its noise stream and, for Turni-v0, its start pose);
later episodes continue the env's own ``np_random``.
"""

from __future__ import annotations

import difflib
import importlib
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from agents.params import WorldParams

ENVS: tuple[str, ...] = ("TurniLinear-v0", "Turni-v0", "TurniIR-v0")


@runtime_checkable
class World(Protocol):
    """The batched world the loop runs (module docstring: required and optional members)."""

    R: int
    n_motors: int
    n_obs: int
    has_pose: bool

    def reset(self, seeds: Sequence[int]) -> np.ndarray: ...

    def step(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]: ...


def import_gym_packages(modules: str | Sequence[str] | None) -> list[str]:
    """Import the modules that register Gymnasium envs (rl-zoo3's ``--gym-packages``); "a,b" or a list.
    ValueError naming the module that does not import."""
    names = [
        m.strip() for m in (modules.split(",") if isinstance(modules, str) else modules or []) if m.strip()
    ]
    for name in names:
        try:
            importlib.import_module(name)
        except ImportError as err:
            top = name.split(".")[0]
            local = Path.cwd() / f"{top}.py" if (Path.cwd() / f"{top}.py").is_file() else Path.cwd() / top
            hint = (
                f"; {local.name} is in the current folder, which the turni command does not import from: "
                "PYTHONPATH=. turni ..., or python -m turni_lab ..."
                if isinstance(err, ModuleNotFoundError) and err.name == top and local.exists()
                and str(Path.cwd()) not in sys.path
                else ""
            )  # fmt: skip
            raise ValueError(f"--gym-packages: cannot import {name!r} ({err}){hint}") from None
    return names


def check_env_id(env_id: str) -> str:
    """``env_id`` if it is one of our robots or a registered Gymnasium id, else a ValueError with a
    did-you-mean over both."""
    if env_id in ENVS:
        return env_id
    import gymnasium as gym

    import turni_env  # noqa: F401 - registers our ids

    if isinstance(env_id, str) and env_id in gym.registry:
        return env_id
    known = sorted(set(ENVS) | set(gym.registry))
    close = difflib.get_close_matches(str(env_id), known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ValueError(
        f"unknown env {env_id!r}, expected one of {', '.join(ENVS)} or a registered Gymnasium id "
        f"(--gym-packages imports the module that registers it){hint}"
    )


def world_name(world: Any) -> str:
    return str(getattr(world, "name", type(world).__name__))


def check_world(world: Any) -> Any:
    """``world`` if it follows the :class:`World` protocol; ValueError naming what is missing or wrong."""
    name = world_name(world)
    missing = [m for m in ("R", "n_motors", "n_obs", "has_pose", "reset", "step") if not hasattr(world, m)]
    if missing:
        raise ValueError(f"world {name}: missing {', '.join(missing)} (the agents.world.World protocol)")
    for attr in ("R", "n_motors", "n_obs"):
        v = getattr(world, attr)
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"world {name}: {attr} must be an integer >= 1, got {v!r}")
    n = int(world.n_motors)
    for attr in ("action_low", "action_high"):
        if getattr(world, attr, None) is not None:
            b = np.asarray(getattr(world, attr), dtype=np.float64)
            if b.shape != (n,) or not np.isfinite(b).all():
                raise ValueError(f"world {name}: {attr} must be {n} finite values, got {b.tolist()}")
    if hasattr(world, "done") and not hasattr(world, "reset_obs"):  # read at the first episode end
        raise ValueError(
            f"world {name}: has done but no reset_obs (R, {world.n_obs}), the first observation of the "
            "next episode of each replica whose episode ended (the agents.world.World protocol)"
        )
    ms = getattr(world, "motor_sensors", None)
    if ms is not None and (len(ms) != n or not all(0 <= int(i) < world.n_obs for i in ms)):
        raise ValueError(f"world {name}: motor_sensors must be {n} sensor indices < {world.n_obs}, got {ms}")
    return world


class LinearWorld:
    """R TurniLinear-v0 envs (eq. 6.1) in the native vector env."""

    has_pose = False
    n_obs = 2
    n_motors = 2
    wheels = True
    motor_sensors = (0, 1)
    name = "TurniLinear-v0"

    def __init__(self, replicas: int, world: WorldParams, **env_kwargs: Any) -> None:
        from turni_env import TurniLinearVectorEnv

        noise_kwargs: dict[str, Any] = world.env_kwargs()  # noise, sigma, tau (the env's **kwargs)
        self.env = TurniLinearVectorEnv(
            num_envs=replicas, max_episode_steps=None, **noise_kwargs, **env_kwargs
        )
        self.R = replicas

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        obs, _ = self.env.reset(seed=[int(s) for s in seeds])
        return obs

    def step(self, y: np.ndarray) -> tuple[np.ndarray, None]:
        """y: (R, 2) commands -> observations (R, 2) float32, no poses."""
        return self.env.step(y)[0], None

    # -- checkpoint: the noise streams' Generator states and buffered draws --------------------------------
    def state_dict(self) -> dict[str, Any]:
        noise = self.env._noise
        return {
            "rng_states": [rng.bit_generator.state for rng in noise._rngs],
            "raw": noise._raw.copy(), "scaled": noise._scaled.copy(), "k": int(noise._k),
            "eta": np.array(noise.eta, dtype=np.float64), "t": int(self.env._t),
        }  # fmt: skip

    def load_state_dict(self, state: dict[str, Any]) -> None:
        noise = self.env._noise
        if len(state["rng_states"]) != len(noise._rngs):
            raise ValueError(f"world state holds {len(state['rng_states'])} replicas, this world {self.R}")
        for rng, s in zip(noise._rngs, state["rng_states"], strict=True):
            rng.bit_generator.state = s
        noise._raw[...] = state["raw"]
        noise._scaled[...] = state["scaled"]
        noise._k = int(state["k"])
        noise.eta = np.array(state["eta"], dtype=np.float64)
        self.env._t = int(state["t"])


class PhysicalWorld:
    """R Turni-v0 (or TurniIR-v0) envs (pymunk) stepped one after the other; poses (x, y, theta) and
    wall contacts come from ``info``."""

    has_pose = True
    n_motors = 2
    wheels = True
    motor_sensors = (0, 1)

    def __init__(
        self, replicas: int, world: WorldParams, env_id: str = "Turni-v0", **env_kwargs: Any
    ) -> None:
        from turni_env import TurniEnv, TurniIREnv

        cls = TurniIREnv if env_id == "TurniIR-v0" else TurniEnv
        noise_kwargs: dict[str, Any] = world.env_kwargs()  # noise, sigma, tau (the env's **kwargs)
        self.envs = [cls(**noise_kwargs, **env_kwargs) for _ in range(replicas)]
        self.R = replicas
        self.name = env_id
        obs_shape = self.envs[0].observation_space.shape
        assert obs_shape is not None, "the Turni envs' observation space is a Box"
        self.n_obs = int(obs_shape[0])
        self.arena_size = self.envs[0].params.arena_size
        self.geometry = self.envs[0]._geometry  # turni_env.arenas.ArenaGeometry (pillars, blocks)
        self.pose = np.zeros((replicas, 3))
        self.contact = np.zeros(replicas, bool)  # touching a wall or an obstacle after the last step
        self.contacts = np.zeros(replicas, np.int64)  # wall contacts begun since reset

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        obs = np.empty((self.R, self.n_obs), np.float32)
        for r, (env, seed) in enumerate(zip(self.envs, seeds, strict=True)):
            obs[r], info = env.reset(seed=int(seed))
            self.pose[r] = info["x"], info["y"], info["theta"]
            self.contact[r] = info["wall_contact"]
        return obs

    def step(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """y: (R, 2) -> observations (R, n_obs) float32 and poses (R, 3); ``contact`` (R,) is updated."""
        obs = np.empty((self.R, self.n_obs), np.float32)
        for r, env in enumerate(self.envs):
            obs[r], _, _, _, info = env.step(y[r])
            self.pose[r] = info["x"], info["y"], info["theta"]
            touching = bool(info["wall_contact"])
            self.contacts[r] += touching and not self.contact[r]
            self.contact[r] = touching
        return obs, self.pose

    def state_dict(self) -> dict[str, Any]:
        raise NotImplementedError(f"checkpoints of {self.name} runs are not supported (pymunk space state)")

    def load_state_dict(self, state: dict[str, Any]) -> None:
        raise NotImplementedError(f"checkpoints of {self.name} runs are not supported (pymunk space state)")


def check_spaces(name: str, action_space: Any, observation_space: Any) -> tuple[np.ndarray, np.ndarray, int]:
    """(low, high, m) of an env whose spaces the loop can run; ValueError naming the env and why not."""
    from gymnasium import spaces

    if not isinstance(action_space, spaces.Box):
        raise ValueError(
            f"env {name}: the loop needs a continuous Box action space, got {type(action_space).__name__} "
            f"({action_space})"
        )
    if len(action_space.shape) != 1 or action_space.shape[0] < 1:
        raise ValueError(
            f"env {name}: the loop needs a Box action space of shape (n,), got {action_space.shape}"
        )
    low = np.asarray(action_space.low, dtype=np.float64)
    high = np.asarray(action_space.high, dtype=np.float64)
    if not (np.isfinite(low).all() and np.isfinite(high).all() and (high > low).all()):
        raise ValueError(
            f"env {name}: the action bounds must be finite with low < high (commands in [-1, 1] are scaled "
            f"onto them), got low {low.tolist()}, high {high.tolist()}"
        )
    if not isinstance(observation_space, spaces.Box):
        raise ValueError(
            f"env {name}: the loop needs a Box observation space, got {type(observation_space).__name__} "
            "(flatten a Dict with gymnasium.wrappers.FlattenObservation)"
        )
    shape = observation_space.shape
    if len(shape) != 1 or not np.issubdtype(observation_space.dtype, np.floating):
        raise ValueError(
            f"env {name}: the loop needs a float Box observation space of shape (m,), got shape {shape} "
            f"dtype {observation_space.dtype} (image observations are not sensor vectors)"
        )
    return low, high, int(shape[0])


class GymWorld:
    """R replicas of any Gymnasium env with Box spaces (module docstring).

    envs: R single envs (stepped one after the other) or one ``VectorEnv`` of R sub-envs (its
    ``autoreset_mode`` SAME_STEP or DISABLED; NEXT_STEP would feed the model a reset as the answer to a
    command, so it is refused). name: the env's name in messages and configs.
    """

    has_pose = False
    wheels = False

    def __init__(self, envs: Sequence[Any] | Any, name: str) -> None:
        import gymnasium as gym

        self.name = name
        self.vector: Any = envs if isinstance(envs, gym.vector.VectorEnv) else None
        if self.vector is not None:
            act, obs_space = self.vector.single_action_space, self.vector.single_observation_space
            self.R = int(self.vector.num_envs)
            mode = self.vector.metadata.get("autoreset_mode", gym.vector.AutoresetMode.NEXT_STEP)
            self._mode = getattr(mode, "name", str(mode))
            if self._mode not in ("SAME_STEP", "DISABLED"):
                raise ValueError(
                    f"env {name}: a VectorEnv with autoreset_mode {self._mode} answers a command with a "
                    "reset; make it with vector_kwargs={'autoreset_mode': gymnasium.vector.AutoresetMode."
                    "SAME_STEP} (or DISABLED)"
                )
            self.envs: list[Any] = []
        else:
            self.envs = list(envs)
            if not self.envs:
                raise ValueError(f"env {name}: need at least one replica")
            act, obs_space = self.envs[0].action_space, self.envs[0].observation_space
            self.R = len(self.envs)
        self.action_low, self.action_high, self.n_obs = check_spaces(name, act, obs_space)
        self.n_motors = int(self.action_low.shape[0])
        self._half_range = 0.5 * (self.action_high - self.action_low)
        self._dtype = act.dtype
        self.done = np.zeros(self.R, bool)
        self.reset_obs = np.zeros((self.R, self.n_obs))
        self.episodes = np.zeros(self.R, np.int64)  # episode ends so far, per replica

    def to_action(self, y: np.ndarray) -> np.ndarray:
        """The one place commands are scaled: ``y (R, n)`` in [-1, 1] -> the env's action units,
        ``low + (y + 1) / 2 * (high - low)``."""
        return (self.action_low + (np.asarray(y, dtype=np.float64) + 1.0) * self._half_range).astype(
            self._dtype
        )

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        seeds = [int(s) for s in seeds]
        if len(seeds) != self.R:
            raise ValueError(f"env {self.name}: {self.R} replicas, got {len(seeds)} seeds")
        if self.vector is not None:
            obs, _ = self.vector.reset(seed=seeds)
            return np.asarray(obs, dtype=np.float64)
        out = np.empty((self.R, self.n_obs))
        for r, (env, seed) in enumerate(zip(self.envs, seeds, strict=True)):
            env.action_space.seed(seed)
            out[r] = env.reset(seed=seed)[0]
        return out

    def step(self, y: np.ndarray) -> tuple[np.ndarray, None]:
        """y: (R, n) in [-1, 1] -> observations (R, m) float64 (an ended episode's last one); ``done``
        and ``reset_obs`` are updated."""
        a = self.to_action(y)
        done = self.done
        if self.vector is not None:
            obs, _, term, trunc, info = self.vector.step(a)
            obs = np.array(obs, dtype=np.float64)
            done[:] = np.logical_or(term, trunc)
            if done.any():
                if self._mode == "SAME_STEP":  # obs holds the reset, info the last observation
                    self.reset_obs[done] = obs[done]
                    final = info["final_obs"]
                    for k in np.flatnonzero(done):
                        obs[k] = final[k]
                else:  # DISABLED: we reset the ended sub-envs ourselves
                    first, _ = self.vector.reset(options={"reset_mask": done.copy()})
                    self.reset_obs[done] = np.asarray(first, dtype=np.float64)[done]
        else:
            obs = np.empty((self.R, self.n_obs))
            for r, env in enumerate(self.envs):
                o, _, term, trunc, _ = env.step(a[r])
                obs[r] = o
                done[r] = bool(term or trunc)
                if done[r]:
                    self.reset_obs[r] = env.reset()[0]
        self.episodes += done
        return obs, None

    def close(self) -> None:
        for env in [self.vector] if self.vector is not None else self.envs:
            env.close()

    def state_dict(self) -> dict[str, Any]:
        raise NotImplementedError(f"checkpoints of {self.name} runs are not supported (the env's own state)")

    def load_state_dict(self, state: dict[str, Any]) -> None:
        raise NotImplementedError(f"checkpoints of {self.name} runs are not supported (the env's own state)")


def make_gym_envs(env_id: str, replicas: int, **env_kwargs: Any) -> list[Any]:
    """``replicas`` copies of ``gym.make(env_id, **env_kwargs)``; the first one's spaces are checked before
    the others are made. A missing optional dependency names its ``pip install``."""
    import gymnasium as gym

    def make() -> Any:
        try:
            return gym.make(env_id, **env_kwargs)
        except gym.error.DependencyNotInstalled as err:
            raise ValueError(
                f"env {env_id}: {err} (MuJoCo bodies: pip install 'turni-loop[mujoco]')"
            ) from None
        except ModuleNotFoundError as err:
            raise ValueError(
                f"env {env_id}: {err} (MuJoCo bodies: pip install 'turni-loop[mujoco]')"
            ) from None

    first = make()
    check_spaces(env_id, first.action_space, first.observation_space)
    return [first] + [make() for _ in range(replicas - 1)]


def make_world(
    env: str | Callable[[], Any] | Any, replicas: int, world: WorldParams | None = None, **env_kwargs: Any
) -> Any:
    """The batched world of ``env`` for ``replicas`` replicas: one of our ids, a registered Gymnasium
    id, an env factory (called R times), a ``gymnasium.vector.VectorEnv`` (R sub-envs), or a World."""
    import gymnasium as gym

    foreign_noise = world is not None and world != WorldParams()
    if isinstance(env, str):
        env_id = check_env_id(env)
        world = WorldParams() if world is None else world
        if env_id == "TurniLinear-v0":
            return LinearWorld(replicas, world, **env_kwargs)
        if env_id in ENVS:
            return PhysicalWorld(replicas, world, env_id, **env_kwargs)
        built: Any = GymWorld(make_gym_envs(env_id, replicas, **env_kwargs), env_id)
    elif isinstance(env, gym.vector.VectorEnv):
        built = GymWorld(env, _spec_name(env))
    elif isinstance(env, gym.Env):
        raise ValueError(
            f"env {_spec_name(env)}: pass its id, a factory (lambda: gym.make(...)) or a VectorEnv, so the "
            "loop can make one copy per replica"
        )
    elif isinstance(env, World):
        built = check_world(env)
    elif callable(env):
        envs = [env(**env_kwargs) for _ in range(replicas)]
        if not isinstance(envs[0], gym.Env):
            raise ValueError(
                f"env factory {env!r} returned {type(envs[0]).__name__}, expected a gymnasium.Env"
            )
        built = GymWorld(envs, _spec_name(envs[0]))
    elif any(hasattr(env, m) for m in ("n_motors", "n_obs", "reset", "step")):  # a World, incomplete
        built = check_world(env)  # ValueError naming the members it lacks
    else:
        raise ValueError(
            "env must be an env id, an env factory, a gymnasium VectorEnv or a World, "
            f"got {type(env).__name__}"
        )
    if foreign_noise:
        raise ValueError(
            f"env {world_name(built)}: --noise/--sigma/--tau set the Turni envs' sensor noise, "
            "this env has its own"
        )
    if int(built.R) != replicas:
        raise ValueError(
            f"env {world_name(built)} has {built.R} replicas, the loop needs {replicas} (one per seed)"
        )
    return built


def _spec_name(env: Any) -> str:
    spec = getattr(env, "spec", None)
    return str(getattr(spec, "id", None) or type(getattr(env, "unwrapped", env)).__name__)
