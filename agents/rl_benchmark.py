"""``turni bench --only rl``: SB3 PPO training throughput on Turni-v0 against PPO on Pendulum-v1.

The figure is env steps per second *including learning* (``PPO.learn(total_timesteps)`` wall time), so
it answers "is the env the bottleneck of a training script?". The peer, PPO on Pendulum-v1 (a cheap
classic-control env with the same Box action/observation kind), is measured in the same run,
interleaved with the Turni runs (best of ``repeats``), because the machine is noisy. Target:
``rl/ppo/Turni-v0/ratio_vs_pendulum >= 0.8``. Also measured: Turni-v0 with the backward-modelling
curiosity wrapper (a world-model learning step per env step) and TurniLinear-v0.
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
    return out


if __name__ == "__main__":  # pragma: no cover
    for key, value in run(quick=True).items():
        print(f"{key:60s} {value}")
