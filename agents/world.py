"""The loop's world: R replicas of a Turni env behind one small batched interface.

``TurniLinear-v0`` uses the env's native numpy vector env (``TurniLinearVectorEnv``: one ``step`` for all
replicas, each with its own noise Generator). ``Turni-v0`` (pymunk) runs R single envs side by side and
also reports the robot poses; ``TurniIR-v0`` likewise, with 10 sensor values (2 wheel speeds, 8 IR).
Neither has an episode limit here: the loop's runs are as long as asked (the registrations'
``max_episode_steps`` belong to ``gym.make`` users).

Seeds: replica r's env is reset with ``seeds[r]`` (its noise stream and, for Turni-v0, its start pose).
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from typing import Any

import numpy as np

from agents.params import WorldParams

ENVS: tuple[str, ...] = ("TurniLinear-v0", "Turni-v0", "TurniIR-v0")


def check_env_id(env_id: str) -> str:
    """``env_id`` if known, else a ValueError with a did-you-mean."""
    if env_id not in ENVS:
        close = difflib.get_close_matches(str(env_id), ENVS, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown env {env_id!r}, expected one of {', '.join(ENVS)}{hint}")
    return env_id


class LinearWorld:
    """R TurniLinear-v0 envs (eq. 6.1) in the native vector env."""

    has_pose = False
    n_obs = 2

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

    def __init__(
        self, replicas: int, world: WorldParams, env_id: str = "Turni-v0", **env_kwargs: Any
    ) -> None:
        from turni_env import TurniEnv, TurniIREnv

        cls = TurniIREnv if env_id == "TurniIR-v0" else TurniEnv
        noise_kwargs: dict[str, Any] = world.env_kwargs()  # noise, sigma, tau (the env's **kwargs)
        self.envs = [cls(**noise_kwargs, **env_kwargs) for _ in range(replicas)]
        self.R = replicas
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
        raise NotImplementedError("checkpoints of Turni-v0 runs are not supported (pymunk space state)")

    def load_state_dict(self, state: dict[str, Any]) -> None:
        raise NotImplementedError("checkpoints of Turni-v0 runs are not supported (pymunk space state)")


def make_world(env_id: str, replicas: int, world: WorldParams | None = None, **env_kwargs: Any) -> Any:
    """The batched world of ``env_id`` for ``replicas`` replicas."""
    world = WorldParams() if world is None else world
    if check_env_id(env_id) == "TurniLinear-v0":
        return LinearWorld(replicas, world, **env_kwargs)
    return PhysicalWorld(replicas, world, env_id, **env_kwargs)
