"""Stable-Baselines3 on Turni: curiosity from backward modelling, any policy as the restricted controller.

* :mod:`agents.rl.world_model` — the online world model (any ``worldmodels`` learner, R = 1);
* :mod:`agents.rl.wrappers` — ``BackwardModellingCuriosity`` and ``StrategyActionWrapper``;
* :mod:`agents.rl.vec_env` — ``to_sb3(vector_env)``: any Gymnasium ``VectorEnv`` as an SB3 ``VecEnv``;
* :mod:`agents.rl.train_params` — ``TrainParams`` (the flags of ``turni train``) and their SB3 kwargs;
* :mod:`agents.rl.env_stack` — the env stack (``make_env``, ``make_vec``) and ``check_setup``;
* :mod:`agents.rl.training` — ``train(params, out_dir)`` behind ``turni train`` (SB3, torch lazily),
  with the callbacks of :mod:`agents.rl.callbacks`;
* :mod:`agents.rl.policy_file` — the weights-only policy file (``policy.pt`` + ``policy.json``) that
  ``turni enjoy`` loads without unpickling;
* :mod:`agents.rl.playback` — ``rollout`` / ``drive``: a trained policy or any callable on the env stack
  (``turni enjoy``).

The names below are importable from ``agents.rl`` directly (``agents.rl.BackwardModellingCuriosity``);
each loads its module on first access, so ``import agents.rl`` imports neither torch nor SB3
(:data:`INSTALL` if they are missing).
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import Any

INSTALL = "pip install -e '.[rl]' torch==2.13.0"  # torch pinned: unpinned it pulls a CUDA build

_EXPORTS = {
    "BackwardModellingCuriosity": "agents.rl.wrappers",
    "StrategyActionWrapper": "agents.rl.wrappers",
    "CuriosityParams": "agents.rl.wrappers",
    "OnlineWorldModel": "agents.rl.world_model",
    "WorldModelParams": "agents.rl.world_model",
    "to_sb3": "agents.rl.vec_env",
    "TrainParams": "agents.rl.training",
    "train": "agents.rl.training",
    "make_env": "agents.rl.training",
    "load_run": "agents.rl.policy_file",
    "save_policy": "agents.rl.policy_file",
    "load_policy": "agents.rl.policy_file",
    "rollout": "agents.rl.playback",
    "drive": "agents.rl.playback",
}
__all__ = ["INSTALL", "missing_extra", *_EXPORTS]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'agents.rl' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)


def missing_extra() -> str | None:
    """None if stable-baselines3 can be imported, else the message naming the install that fixes it
    (a cheap check: nothing is imported)."""
    if importlib.util.find_spec("stable_baselines3") is None:
        return f"stable-baselines3 and torch are needed (the rl extra): {INSTALL}"
    return None
