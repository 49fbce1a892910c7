"""``turni bench`` section "controller": agent-steps per second of the loop with a learnt controller.

On each of the three robots, the learnt controller (homeokinesis, the defaults of
:class:`agents.learning.LearningParams`: Sox's timing and its own model x' = A y + S x + b, through the
compiled kernels of agents/learning_kernel.py) against a fixed controller on the same per-step loop
in the same run (``fast=False``: the compiled loop of agents/fast.py takes sine controllers only):

* TurniLinear-v0: the batch of the "loop" section (125 replicas: passive/backprop, passive/backmodel,
  middle/backmodel, farlimit/backmodel, faradapt/backmodel x 25 seeds), 20,000 steps; peer Turni;
  also the prediction rule;
* Turni-v0 (pymunk): 25 replicas passive/backprop, 2,000 steps; peer Turni;
* TurniIR-v0 (pymunk + 8 IR rays, C is 2 x 10): 25 replicas passive/backprop, 2,000 steps; peer the
  Braitenberg wanderer.

``*_over_fixed`` is the ratio to the peer (the issue's goal: >= 0.8). The runs of a robot are
interleaved and repeated (best of ``REPEATS``), since the machine is shared. ``quick`` runs a tenth.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

SECTION = "controller"
REPEATS = 2  # interleaved repetitions of the runs of a robot; the best time of each counts


def _timed(env: str, controller, pairs, seeds: int, steps: int) -> float:  # noqa: ANN001
    from agents.loop import build_loop

    strategies = [s for s, _ in pairs for _ in range(seeds)]
    learners = [lr for _, lr in pairs for _ in range(seeds)]
    loop = build_loop(env, controller, strategies, learners, list(range(seeds)) * len(pairs))
    start = time.perf_counter()
    loop.run(steps, fast=False)
    return time.perf_counter() - start


def run(quick: bool = False) -> dict[str, float]:
    from agents.benchmark import PAIRS
    from agents.controllers import BraitenbergController, turni
    from agents.learning import LearningController

    homeo: Callable[[], Any] = lambda: LearningController("homeokinesis")  # noqa: E731
    pred: Callable[[], Any] = lambda: LearningController("prediction")  # noqa: E731
    passive = (("passive", "backprop"),)
    robots: list[tuple[str, str, Any, int, int, dict[str, Callable[[], Any]]]] = [
        ("TurniLinear-v0", "TurniLinear", PAIRS, 25, 20000,
         {"fixed_turni": turni, "homeokinesis": homeo, "prediction": pred}),
        ("Turni-v0", "Turni", passive, 25, 2000, {"fixed_turni": turni, "homeokinesis": homeo}),
        ("TurniIR-v0", "TurniIR", passive, 25, 2000,
         {"fixed_braitenberg": BraitenbergController, "homeokinesis": homeo}),
    ]  # fmt: skip
    out: dict[str, float] = {}
    for env, short, pairs, seeds, steps, makers in robots:
        steps = steps // 10 if quick else steps
        R = seeds * len(pairs)
        _timed(env, homeo(), pairs[:1], 2, 20)  # numba caches and imports outside the timing
        best = dict.fromkeys(makers, float("inf"))
        for _ in range(REPEATS):  # interleaved, best of REPEATS: the peers see the same machine load
            for name, make in makers.items():
                best[name] = min(best[name], _timed(env, make(), pairs, seeds, steps))
        rates = {name: R * steps / seconds for name, seconds in best.items()}
        prefix = f"controller/{short}/R{R}"
        out.update({f"{prefix}/{k}/agent_steps_per_s": round(v, 1) for k, v in rates.items()})
        peer = next(k for k in makers if k.startswith("fixed"))
        for k in makers:
            if not k.startswith("fixed"):
                out[f"{prefix}/{k}_over_fixed"] = round(rates[k] / rates[peer], 3)
    return out


if __name__ == "__main__":  # pragma: no cover
    for key, value in run(quick=False).items():
        print(f"{key:60s} {value}")
