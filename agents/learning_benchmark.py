"""``turni bench`` section "controller": agent-steps per second of the loop with a learnt controller.

The batch of the "loop" section (TurniLinear-v0, 125 replicas: passive/backprop, passive/backmodel,
middle/backmodel, farlimit/backmodel, faradapt/backmodel x 25 seeds), 20,000 steps, with the
controller y = tanh(C x_{t-1} + h) learnt by homeokinesis and by prediction (agents.learning), and as
the peer in the same run the fixed Turni controller on the same per-step numpy loop (``fast=False``:
the compiled path takes sine controllers only). ``*_over_fixed`` is the ratio to that peer; the
issue's target is >= 200 k agent-steps/s for homeokinesis. The three runs are interleaved and repeated
(best of ``REPEATS``), since the machine is shared. ``quick`` runs 1,000 steps.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

SECTION = "controller"
REPEATS = 2  # interleaved repetitions of the three runs; the best time of each counts


def _timed(controller, seeds: int, steps: int) -> float:  # noqa: ANN001
    from agents.benchmark import PAIRS
    from agents.loop import build_loop

    strategies = [s for s, _ in PAIRS for _ in range(seeds)]
    learners = [lr for _, lr in PAIRS for _ in range(seeds)]
    loop = build_loop("TurniLinear-v0", controller, strategies, learners, list(range(seeds)) * len(PAIRS))
    start = time.perf_counter()
    loop.run(steps, fast=False)
    return time.perf_counter() - start


def run(quick: bool = False) -> dict[str, float]:
    from agents.benchmark import PAIRS
    from agents.controllers import turni
    from agents.learning import LearningController

    seeds = 25
    R = seeds * len(PAIRS)
    steps = 1000 if quick else 20000
    _timed(LearningController("homeokinesis"), 2, 50)  # numba caches and imports outside the timing
    makers: dict[str, Callable[[], Any]] = {
        "fixed_turni": turni, "homeokinesis": lambda: LearningController("homeokinesis"),
        "prediction": lambda: LearningController("prediction"),
    }  # fmt: skip
    best = dict.fromkeys(makers, float("inf"))
    for _ in range(REPEATS):  # interleaved, best of REPEATS: the peers see the same machine load
        for name, make in makers.items():
            best[name] = min(best[name], _timed(make(), seeds, steps))
    rates = {name: R * steps / seconds for name, seconds in best.items()}
    prefix = f"controller/TurniLinear/R{R}"
    out = {f"{prefix}/{k}/agent_steps_per_s": round(v, 1) for k, v in rates.items()}
    for k in ("homeokinesis", "prediction"):
        out[f"{prefix}/{k}_over_fixed"] = round(rates[k] / rates["fixed_turni"], 3)
    return out


if __name__ == "__main__":  # pragma: no cover
    for key, value in run(quick=False).items():
        print(f"{key:60s} {value}")
