"""Stable-Baselines3 on Turni: curiosity from backward modelling, any policy as the restricted controller.

* :mod:`agents.rl.world_model` — the online world model (any ``worldmodels`` learner, R = 1);
* :mod:`agents.rl.wrappers` — ``BackwardModellingCuriosity`` and ``StrategyActionWrapper``;
* :mod:`agents.rl.training` — ``train(params, out_dir)`` behind ``turni train`` (SB3, torch lazily);
* :mod:`agents.rl.playback` — ``rollout`` / ``drive``: a trained policy or any callable on the env stack
  (``turni enjoy``).

Only numpy and gymnasium are imported here; torch and SB3 load when training starts
(``pip install 'turni-loop[rl]'`` if they are missing).
"""
