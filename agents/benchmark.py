"""``turni bench`` section "loop": agent-steps per second of the full sensorimotor loop.

The thesis-scale comparison: TurniLinear-v0, the Turni controller, 125 replicas (5 strategy/learner
pairs x 25 seeds: passive/backprop, passive/backmodel, middle/backmodel, farlimit/backmodel,
faradapt/backmodel) in one batch, 20,000 steps each = 2.5 M agent-steps (env step + shift + learning +
strategy + traces). Measured: the compiled fast path (agents/fast.py) and, as the peer in the same run,
the reference loop (one batched numpy step per time step, the same numba learner), whose traces are
bit-identical. ``quick`` runs 1,000 steps.
"""

from __future__ import annotations

import time

SECTION = "loop"
PAIRS = (
    ("passive", "backprop"), ("passive", "backmodel"), ("middle", "backmodel"), ("farlimit", "backmodel"),
    ("faradapt", "backmodel"),
)  # fmt: skip


def _loop(seeds: int):  # noqa: ANN202
    from agents.controllers import turni
    from agents.loop import build_loop

    strategies = [s for s, _ in PAIRS for _ in range(seeds)]
    learners = [lr for _, lr in PAIRS for _ in range(seeds)]
    return build_loop("TurniLinear-v0", turni(), strategies, learners, list(range(seeds)) * len(PAIRS))


def _timed(seeds: int, steps: int, fast: bool) -> float:
    loop = _loop(seeds)
    start = time.perf_counter()
    loop.run(steps, fast=fast)
    return time.perf_counter() - start


def run(quick: bool = False) -> dict[str, float]:
    seeds = 25
    R = seeds * len(PAIRS)
    steps = 1000 if quick else 20000
    ref_steps = steps  # the same run: the cost per step changes along a run (shift iterations)
    _timed(2, 50, True)  # compile / load the numba caches and run the self-check outside the timing
    _timed(2, 50, False)
    fast = _timed(seeds, steps, True)
    ref = _timed(seeds, ref_steps, False)
    fast_rate = R * steps / fast
    ref_rate = R * ref_steps / ref
    prefix = f"loop/TurniLinear/R{R}"
    return {
        f"{prefix}/fast/agent_steps_per_s": round(fast_rate, 1),
        f"{prefix}/reference/agent_steps_per_s": round(ref_rate, 1),
        f"{prefix}/fast_over_reference": round(fast_rate / ref_rate, 2),
        f"{prefix}/fast/seconds_for_2.5M_agent_steps": round(2.5e6 / fast_rate, 2),
        f"{prefix}/reference/seconds_for_2.5M_agent_steps": round(2.5e6 / ref_rate, 2),
    }


if __name__ == "__main__":  # pragma: no cover
    for key, value in run(quick=False).items():
        print(f"{key:60s} {value}")
