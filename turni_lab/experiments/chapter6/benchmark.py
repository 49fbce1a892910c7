"""``turni bench`` section "basins": wall time of the chapter-6 basin map (chapter6.basins).

The map: 10 cells (one factor at a time around the default) x 11 strategies x 100 seeds x 20,000 steps
= 220 M agent-steps on TurniLinear-v0, one batched loop per cell (R = 1,100 replicas) on the local
process pool (2 workers). Peer, in the same run: one cell as 11 separate loops (one per strategy, what
``turni compare`` would run), inline, against the same cell as one batched loop inline -> ``batch_speedup``.
``quick``: 10 seeds x 2,000 steps.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

SECTION = "basins"


def run(quick: bool = False) -> dict[str, float]:
    from agents.controllers import make_controller
    from agents.loop import build_loop
    from agents.params import ModelParams, WorldParams
    from agents.strategies import StrategyParams
    from turni_lab.experiments.chapter6 import basins

    seeds, steps = (10, 2000) if quick else (100, 20000)
    n_strategies = len(basins.STRATEGIES)
    cell = {"env": "TurniLinear-v0", "seeds": seeds, "steps": steps, **basins.DEFAULT}
    basins.run_cell({**cell, "steps": 10})  # compile outside the timings
    start = time.perf_counter()
    basins.run_cell(cell)
    batched = time.perf_counter() - start
    start = time.perf_counter()
    for _, strategy, kw in basins.STRATEGIES:  # the peer: one loop per strategy
        names, rules = [strategy] * seeds, ["backmodel"] * seeds
        loop = build_loop("TurniLinear-v0", make_controller("turni"), names, rules, list(range(seeds)),
                          StrategyParams(**kw), ModelParams(), WorldParams())  # fmt: skip
        loop.run(steps)
    separate = time.perf_counter() - start
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        basins.run(Path(tmp), seeds, steps, backend="process", workers=2)
        whole = time.perf_counter() - start
    n_cells = len(basins.cells())
    agent_steps = n_cells * n_strategies * seeds * steps
    key = f"basins/TurniLinear/{n_cells}cells_x{n_strategies}strategies_x{seeds}seeds_x{steps}steps"
    return {
        f"{key}/map_seconds_pool2": round(whole, 2),
        f"{key}/map_agent_steps_per_second": round(agent_steps / whole, 0),
        "basins/one_cell/batched_seconds": round(batched, 2),
        "basins/one_cell/separate_loops_seconds": round(separate, 2),
        "basins/one_cell/batch_speedup": round(separate / batched, 2),
    }
