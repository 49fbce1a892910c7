"""``turni bench --only rl``: SB3 PPO training throughput on Turni-v0 against PPO on Pendulum-v1.

The figure is env steps per second *including learning* (``PPO.learn(total_timesteps)`` wall time), so
it answers "is the env the bottleneck of a training script?". The peer, PPO on Pendulum-v1 (a cheap
classic-control env with the same Box action/observation kind), is measured in the same run,
interleaved with the Turni runs (best of ``repeats``), because the machine is noisy. Target:
``rl/ppo/Turni-v0/ratio_vs_pendulum >= 0.8``. Also measured: Turni-v0 with the backward-modelling
curiosity wrapper (a world-model learning step per env step) and TurniLinear-v0.

Vector envs (``rl/vec64/...``): PPO on 64 TurniLinear-v0 envs, the native numpy vector env through
:func:`agents.rl.to_sb3` against SB3's ``DummyVecEnv`` of 64 ``gym.make`` envs (the peer), same
hyperparameters (``n_steps`` 64, one epoch, batch 1024), interleaved, best of ``repeats``: env steps per
second of ``learn`` (learning included), and of the rollout collection alone (``n_epochs`` cannot be 0,
so the collection figure steps the VecEnv with the policy's actions, as ``collect_rollouts`` does).
"""

from __future__ import annotations

import time
from typing import Any

SECTION = "rl"
PEER = "Pendulum-v1"


def _ppo_rate(env_id: str, steps: int, n_steps: int, intrinsic: str = "none", seed: int = 0) -> float:
    """Env steps per second of PPO("MlpPolicy").learn(steps) on one env (learning included)."""
    from stable_baselines3 import PPO

    from agents.rl.training import TrainParams, make_vec, set_threads

    set_threads(1)
    params = TrainParams(env=env_id, steps=steps, seed=seed, intrinsic=intrinsic, progress=False)
    vec = make_vec(params)
    agent = PPO("MlpPolicy", vec, n_steps=n_steps, batch_size=64, seed=seed, device="cpu", verbose=0)
    start = time.perf_counter()
    agent.learn(total_timesteps=steps)
    seconds = time.perf_counter() - start
    vec.close()
    return steps / seconds


def _vec64(kind: str, n_envs: int, steps: int, seed: int = 0) -> tuple[float, float]:
    """(PPO learn env steps/s, policy-driven rollout env steps/s) on ``n_envs`` TurniLinear-v0 envs."""
    import torch
    from stable_baselines3 import PPO

    from agents.rl.training import TrainParams, make_vec, set_threads

    set_threads(1)
    params = TrainParams(env="TurniLinear-v0", n_envs=n_envs, vec=kind, steps=steps, progress=False)
    vec = make_vec(params)
    agent = PPO("MlpPolicy", vec, n_steps=64, batch_size=1024, n_epochs=1, seed=seed, device="cpu", verbose=0)
    start = time.perf_counter()
    agent.learn(total_timesteps=steps)
    learn_rate = agent.num_timesteps / (time.perf_counter() - start)
    obs = vec.reset()
    rounds = max(steps // n_envs, 1)
    start = time.perf_counter()
    with torch.no_grad():
        for _ in range(rounds):
            actions, _, _ = agent.policy(torch.as_tensor(obs))
            obs, _, _, _ = vec.step(actions.numpy().clip(-1, 1))
    collect_rate = rounds * n_envs / (time.perf_counter() - start)
    vec.close()
    return learn_rate, collect_rate


def run_vec(quick: bool = False) -> dict[str, float]:
    """Figures ``rl/vec64/{native,dummy}/...`` and the native/dummy ratios."""
    n_envs, steps, repeats = (64, 64 * 64, 1) if quick else (64, 64 * 64 * 4, 2)
    best = {k: [0.0, 0.0] for k in ("native", "dummy")}
    _vec64("native", n_envs, n_envs * 64)  # warm-up
    for _ in range(repeats):
        for kind in best:
            learn, collect = _vec64(kind, n_envs, steps)
            best[kind] = [max(best[kind][0], learn), max(best[kind][1], collect)]
    out: dict[str, float] = {}
    for kind, (learn, collect) in best.items():
        out[f"rl/vec64/{kind}/ppo_learn_steps_per_s"] = round(learn, 1)
        out[f"rl/vec64/{kind}/rollout_steps_per_s"] = round(collect, 1)
    out["rl/vec64/native/ppo_learn_ratio_vs_dummy"] = round(best["native"][0] / best["dummy"][0], 3)
    out["rl/vec64/native/rollout_ratio_vs_dummy"] = round(best["native"][1] / best["dummy"][1], 3)
    return out


def run(quick: bool = False) -> dict[str, float]:
    """Figures ``rl/ppo/<env>/steps_per_s`` and ``rl/ppo/<env>/ratio_vs_pendulum``."""
    from agents.rl.training import require_sb3

    require_sb3()
    steps, n_steps, repeats = (512, 256, 1) if quick else (4096, 2048, 2)
    cases: dict[str, dict[str, Any]] = {
        PEER: {"env_id": PEER},
        "Turni-v0": {"env_id": "Turni-v0"},
        "Turni-v0+shift": {"env_id": "Turni-v0", "intrinsic": "shift"},
        "TurniLinear-v0": {"env_id": "TurniLinear-v0"},
    }
    best = dict.fromkeys(cases, 0.0)
    _ppo_rate(PEER, 256, 128)  # warm-up: torch kernels, numba caches
    _ppo_rate("Turni-v0", 256, 128, intrinsic="shift")
    for _ in range(repeats):  # interleaved, best of repeats
        for name, kwargs in cases.items():
            best[name] = max(best[name], _ppo_rate(steps=steps, n_steps=n_steps, **kwargs))
    out: dict[str, float] = {}
    for name, rate in best.items():
        out[f"rl/ppo/{name}/steps_per_s"] = round(rate, 1)
        if name != PEER:
            out[f"rl/ppo/{name}/ratio_vs_pendulum"] = round(rate / best[PEER], 3)
    out.update(run_vec(quick))
    return out


if __name__ == "__main__":  # pragma: no cover
    for key, value in run(quick=True).items():
        print(f"{key:60s} {value}")
