"""agents: the sensorimotor loop of the thesis's chapter 6 (Fig. 6.2).

A controller K (:mod:`agents.controllers`; learnt with the model: :mod:`agents.learning`) drives the
robot, an online world model
(:mod:`agents.model`, a ``worldmodels`` learner) predicts x_{t+1} from y_t, backward modelling gives the
virtual controller value y + v, and a presentation strategy (:mod:`agents.strategies`: passive,
middle, far, farlimit, faradapt) mixes it into the motor command. :mod:`agents.loop` runs R replicas
in one batch over a vectorised world (:mod:`agents.world`: our robots, any Gymnasium Box env, or a
user's own :class:`World`; :mod:`agents.fast` is its compiled path),
:mod:`agents.summary` and :mod:`agents.behaviour` turn traces (:mod:`agents.types`) into per-run measures,
:mod:`agents.checkpoint` saves and resumes a loop, :mod:`agents.rerun_log` holds every Rerun call,
:mod:`agents.compare` is the task of ``turni compare``. ``agents.rl`` wraps it all for stable-baselines3.
Choices where the thesis is ambiguous: docs/interpretation/loop.md.

The public names below are imported on first use (``from agents import build_loop``), so ``import
agents.world`` alone stays light.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from typing import Any

try:
    __version__ = importlib.metadata.version("turni-loop")
except importlib.metadata.PackageNotFoundError:  # pragma: no cover - run from a source tree
    __version__ = "0+unknown"

# the names a user builds a loop from (public name -> its module); each module is imported on first
# access (``import agents`` stays light: no numba compile, no rerun)
_EXPORTS = {
    "build_loop": "agents.loop",
    "SensorimotorLoop": "agents.loop",
    "World": "agents.world",
    "GymWorld": "agents.world",
    "make_world": "agents.world",
    "ENVS": "agents.world",
    "Trace": "agents.types",
    "RunSummary": "agents.types",
    "summarize": "agents.summary",
    "ModelParams": "agents.params",
    "WorldParams": "agents.params",
    "StrategyParams": "agents.strategies",
    "STRATEGIES": "agents.strategies",
    "ControllerParams": "agents.controllers",
    "CONTROLLERS": "agents.controllers",
    "LearningParams": "agents.learning",
    "make_controller": "agents.controllers",
    "SineController": "agents.controllers",
    "PolicyController": "agents.controllers",
    "motor_det": "agents.model",
    "RerunLog": "agents.rerun_log",
    "read_scalars": "agents.rerun_log",
}
__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'agents' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
