"""Stable-Baselines3 on Turni: curiosity from backward modelling, any policy as the restricted controller.

* :mod:`agents.rl.world_model` — the online world model (any ``worldmodels`` learner, R = 1);
* :mod:`agents.rl.wrappers` — ``BackwardModellingCuriosity`` and ``StrategyActionWrapper``;
* :mod:`agents.rl.training` — ``train(params, out_dir)`` behind ``turni train`` (SB3, torch lazily);
* :mod:`agents.rl.playback` — ``rollout`` / ``drive``: a trained policy or any callable on the env stack
  (``turni enjoy``).

Only numpy and gymnasium are imported here; torch and SB3 load when training starts
(:data:`INSTALL` if they are missing).
"""

import importlib.util

INSTALL = "pip install -e '.[rl]' torch==2.13.0"  # torch pinned: unpinned it pulls a CUDA build


def missing_extra() -> str | None:
    """None if stable-baselines3 can be imported, else the message naming the install that fixes it
    (a cheap check: nothing is imported)."""
    if importlib.util.find_spec("stable_baselines3") is None:
        return f"stable-baselines3 and torch are needed (the rl extra): {INSTALL}"
    return None
