"""``turni bench --only envs``: steps per second of the Turni envs against CartPole-v1 in the same run.

Figures (flat names):

* ``envs/turni_linear/single/steps_per_s`` and ``envs/cartpole/single/steps_per_s``: one env through
  ``gym.make`` (both wrapped alike: PassiveEnvChecker, OrderEnforcing, TimeLimit), random actions,
  reset when an episode ends; ``.../single/ratio_vs_cartpole`` (target >= 1).
* ``envs/turni_linear/vector/N1000/env_steps_per_s`` and ``envs/cartpole/vector/N1000/env_steps_per_s``:
  ``gym.make_vec(..., vectorization_mode="vector_entry_point")`` at 1000 envs; ratio (target >= 1).
* ``envs/turni_linear/vector/N125/us_per_step``: the agents' batch size (R = 125).
* ``envs/turni/single/steps_per_s`` (Turni-v0, default 5 substeps; target >= 30000) and its ratio to
  CartPole-v1.
* ``envs/turni_ir/single/steps_per_s`` (TurniIR-v0: motor lag + 8 IR ray queries, obstacles arena;
  target >= 20000), its ratio to CartPole-v1 and to Turni-v0.

Every rate is the best of a few interleaved repeats (the machine is shared and noisy).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import turni_env  # noqa: F401  (registers the envs)

SECTION = "envs"


def _single_rate(env_id: str, n: int, actions: list) -> Callable[[], float]:
    env = gym.make(env_id)
    env.reset(seed=0)
    k = len(actions)

    def measure() -> float:
        env.reset(seed=0)
        step, reset = env.step, env.reset
        start = time.perf_counter()
        for i in range(n):
            _, _, terminated, truncated, _ = step(actions[i % k])
            if terminated or truncated:
                reset()
        return n / (time.perf_counter() - start)

    return measure


def _vector_rate(env_id: str, num_envs: int, n: int, actions: list) -> Callable[[], float]:
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    k = len(actions)

    def measure() -> float:
        env.reset(seed=0)
        step = env.step
        start = time.perf_counter()
        for i in range(n):
            step(actions[i % k])
        return n * num_envs / (time.perf_counter() - start)

    return measure


def run(quick: bool = False) -> dict[str, float]:
    """The figures above; ``quick``: fewer steps and repeats (a few seconds)."""
    rng = np.random.default_rng(0)
    n_single, n_vector, repeats = (10000, 2048, 2) if quick else (40000, 8192, 5)
    box = [rng.uniform(-1, 1, 2).astype(np.float32) for _ in range(256)]
    discrete = [int(a) for a in rng.integers(0, 2, 256)]
    box_1000 = [rng.uniform(-1, 1, (1000, 2)).astype(np.float32) for _ in range(16)]
    box_125 = [rng.uniform(-1, 1, (125, 2)) for _ in range(16)]
    discrete_1000 = [rng.integers(0, 2, 1000) for _ in range(16)]
    measures = {
        "envs/turni_linear/single/steps_per_s": _single_rate("TurniLinear-v0", n_single, box),
        "envs/cartpole/single/steps_per_s": _single_rate("CartPole-v1", n_single, discrete),
        "envs/turni/single/steps_per_s": _single_rate("Turni-v0", n_single // 2, box),
        "envs/turni_ir/single/steps_per_s": _single_rate("TurniIR-v0", n_single // 2, box),
        "envs/turni_linear/vector/N1000/env_steps_per_s": _vector_rate(
            "TurniLinear-v0", 1000, n_vector, box_1000
        ),
        "envs/cartpole/vector/N1000/env_steps_per_s": _vector_rate(
            "CartPole-v1", 1000, n_vector, discrete_1000
        ),
        "envs/turni_linear/vector/N125/env_steps_per_s": _vector_rate(
            "TurniLinear-v0", 125, 4 * n_vector, box_125
        ),
    }
    best = dict.fromkeys(measures, 0.0)
    for _ in range(repeats):  # interleaved: a slow moment of the machine hits every figure alike
        for name, measure in measures.items():
            best[name] = max(best[name], measure())
    out = {name: round(value, 1) for name, value in best.items()}
    out["envs/turni_linear/single/ratio_vs_cartpole"] = round(
        best["envs/turni_linear/single/steps_per_s"] / best["envs/cartpole/single/steps_per_s"], 3
    )
    out["envs/turni_linear/vector/N1000/ratio_vs_cartpole"] = round(
        best["envs/turni_linear/vector/N1000/env_steps_per_s"]
        / best["envs/cartpole/vector/N1000/env_steps_per_s"],
        3,
    )
    out["envs/turni_linear/vector/N125/us_per_step"] = round(
        125e6 / best["envs/turni_linear/vector/N125/env_steps_per_s"], 2
    )
    out["envs/turni/single/ratio_vs_cartpole"] = round(
        best["envs/turni/single/steps_per_s"] / best["envs/cartpole/single/steps_per_s"], 3
    )
    ir = best["envs/turni_ir/single/steps_per_s"]
    out["envs/turni_ir/single/ratio_vs_cartpole"] = round(ir / best["envs/cartpole/single/steps_per_s"], 3)
    out["envs/turni_ir/single/ratio_vs_turni"] = round(ir / best["envs/turni/single/steps_per_s"], 3)
    out["envs/turni_ir/single/ratio_vs_20k_target"] = round(ir / 20000.0, 3)
    out["envs/turni/single/ratio_vs_30k_target"] = round(best["envs/turni/single/steps_per_s"] / 30000.0, 3)
    return out


if __name__ == "__main__":  # pragma: no cover
    for key, value in run(quick=True).items():
        print(f"{key:60s} {value}")
