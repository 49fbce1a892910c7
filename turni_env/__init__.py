"""Gymnasium environments of the Turni robot (thesis chapter 6).

``import turni_env`` registers

* ``TurniLinear-v0``: eq. 6.1, ``x_{t+1} = A y_t + xi`` (numpy; ``max_episode_steps=20000``), with a native
  vector env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``);
* ``Turni-v0``: a Khepera-like differential-drive robot in a walled arena, simulated with pymunk
  (``max_episode_steps=1000`` control steps of 0.1 s, i.e. 100 s);
* ``TurniIR-v0``: the same robot with motor dynamics (lag, gains, dead band) and eight Khepera-like
  infra-red sensors (Fig. 6.1), in the ``obstacles`` arena (``max_episode_steps=1000``).
"""

from __future__ import annotations

import importlib.metadata

import gymnasium as gym

from turni_env.linear import TurniLinearEnv, TurniLinearParams
from turni_env.linear_vector import TurniLinearVectorEnv
from turni_env.noise import NoiseParams
from turni_env.turni import TurniEnv, TurniParams
from turni_env.turni_ir import TurniIREnv, TurniIRParams

TURNI_LINEAR_MAX_EPISODE_STEPS = 20000  # the length of the thesis-scale loop runs (chapter 6 figures)
TURNI_MAX_EPISODE_STEPS = 1000  # 100 s at dt = 0.1 s: a few laps of the default 1 m arena

try:
    __version__ = importlib.metadata.version("turni-loop")  # the distribution's, declared in pyproject.toml
except importlib.metadata.PackageNotFoundError:  # pragma: no cover - run from a source tree
    __version__ = "0+unknown"

__all__ = [
    "__version__",
    "NoiseParams",
    "TurniEnv",
    "TurniIREnv",
    "TurniIRParams",
    "TurniLinearEnv",
    "TurniLinearParams",
    "TurniLinearVectorEnv",
    "TurniParams",
    "TURNI_LINEAR_MAX_EPISODE_STEPS",
    "TURNI_MAX_EPISODE_STEPS",
]


def _register() -> None:
    if "TurniLinear-v0" not in gym.registry:
        gym.register(
            id="TurniLinear-v0",
            entry_point="turni_env.linear:TurniLinearEnv",
            vector_entry_point="turni_env.linear_vector:TurniLinearVectorEnv",
            max_episode_steps=TURNI_LINEAR_MAX_EPISODE_STEPS,
        )
    if "Turni-v0" not in gym.registry:
        gym.register(
            id="Turni-v0",
            entry_point="turni_env.turni:TurniEnv",
            max_episode_steps=TURNI_MAX_EPISODE_STEPS,
        )
    if "TurniIR-v0" not in gym.registry:
        gym.register(
            id="TurniIR-v0",
            entry_point="turni_env.turni_ir:TurniIREnv",
            max_episode_steps=TURNI_MAX_EPISODE_STEPS,
        )


_register()
