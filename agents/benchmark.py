"""``turni bench`` section "loop": agent-steps per second of the full sensorimotor loop.

The thesis-scale comparison: TurniLinear-v0, the Turni controller, 125 replicas (5 strategy/learner
pairs x 25 seeds: passive/backprop, passive/backmodel, middle/backmodel, farlimit/backmodel,
faradapt/backmodel) in one batch, 20,000 steps each = 2.5 M agent-steps (env step + shift + learning +
strategy + traces). Measured: the compiled fast path (agents/fast.py) and, as the peer in the same run,
the reference loop (one batched numpy step per time step, the same numba learner), whose traces are
bit-identical; the fast path with its replicas cut into 2 parts run in 2 threads (``threads=2``,
the same trace: a user's single-process run on 2 cores; pooled sweeps use the cores with processes);
the fast path with the shift option ``shift_method="linesearch"`` (not bit-identical:
docs/interpretation/worldmodels.md), with the mean shift iterations of both. ``quick`` runs 1,000 steps.

Also: agent-steps/s of the fast path against R = 1 .. 10,000 replicas (farlimit/backmodel, ~2 M
agent-steps per point, fewer for small R), and the cost of Rerun logging (agents/rerun_log.py: open a
recording, bulk-log one replica's trace, close it) of a 200,000-step single-replica run against that
run's compiled loop time.

Physical limit of one agent-step (2x2 linear model, the BACKMODEL rule with ~1-2 shift iterations,
eq. 6.1 world, strategy mix): ~150 flops of scalar code (forward, backward, update and each shift
iteration are 8-16 flops; the strategy and world ~30) -> ~50 ns at ~3 Gflop/s of scalar numba code;
memory ~100 bytes per agent-step (trace rows written, noise read) -> ~20 ns at ~5 GB/s. So ~0.1-0.2 s
for 2.5 M agent-steps is the floor; everything above it is per-call and per-iteration overhead. The
bench reports the memory term with the bandwidth measured in the same run and the compute term at an
assumed 3 Gflop/s (``AGENT_STEP_FLOPS``, ``AGENT_STEP_BYTES``, ``SCALAR_FLOPS_PER_S``).
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

SECTION = "loop"
PAIRS = (
    ("passive", "backprop"), ("passive", "backmodel"), ("middle", "backmodel"), ("farlimit", "backmodel"),
    ("faradapt", "backmodel"),
)  # fmt: skip
SCALING_R = (1, 10, 100, 1000, 10000)
# The physical limit of one agent-step (module docstring): its arithmetic and memory traffic, estimated
# by counting the operations of agents/fast.py's kernel and worldmodels' BACKMODEL step on the 2x2 model.
AGENT_STEP_FLOPS = 150.0
AGENT_STEP_BYTES = 100.0
SCALAR_FLOPS_PER_S = 3e9  # an assumption for scalar (not vectorised) compiled code on one core


def _bandwidth() -> float:
    """Bytes/s of a large numpy copy on this machine, now (read + write counted)."""
    a = np.ones(2**24)
    b = np.empty_like(a)
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - start)
    return 2 * a.nbytes / best


def _loop(seeds: int, pairs=PAIRS):  # noqa: ANN001, ANN202
    from agents.controllers import turni
    from agents.loop import build_loop

    strategies = [s for s, _ in pairs for _ in range(seeds)]
    learners = [lr for _, lr in pairs for _ in range(seeds)]
    return build_loop("TurniLinear-v0", turni(), strategies, learners, list(range(seeds)) * len(pairs))


def _with_shift_method(loop, method: str):  # noqa: ANN001, ANN202
    """The same loop with every learner's shift_method replaced (fresh learners on the same networks)."""
    from worldmodels import make_learner

    model = loop.model
    for k, (rule, idx, net, learner) in enumerate(model.groups):
        params = dataclasses.replace(learner.params, shift_method=method)
        model.groups[k] = (rule, idx, net, make_learner(rule, net, params))
    return loop


def _timed(seeds: int, steps: int, fast: bool, method: str = "loop", threads: int = 1) -> float:
    loop = _with_shift_method(_loop(seeds), method)
    start = time.perf_counter()
    loop.run(steps, fast=fast, threads=threads)
    return time.perf_counter() - start


def _iterations(seeds: int, steps: int, method: str, last: int = 50) -> float:
    """Mean shift iterations of the passive/backmodel replicas' final models on the loop's own last
    ``last`` patterns (y_{t-1}, x_t): the iteration count the loop pays at the end of the run."""
    from worldmodels import shift

    loop = _with_shift_method(_loop(seeds, PAIRS[1:2]), method)
    trace = loop.run(steps, fast=True)
    learner = loop.model.groups[0][3]
    x = np.stack([trace.forward + trace.turn, trace.forward - trace.turn], axis=-1)  # the sensors
    iters = [
        shift(learner.net, trace.y[t - 1], x[t], learner.params).iterations.mean()
        for t in range(steps - last, steps)
    ]
    return float(np.mean(iters))


def _scaling(quick: bool) -> dict[str, float]:
    out: dict[str, float] = {}
    budget = 2e5 if quick else 2e6
    for R in SCALING_R:
        steps = int(min(20000, max(100, budget // R)))
        loop = _loop(R, PAIRS[3:4])
        start = time.perf_counter()
        loop.run(steps, fast=True)
        rate = R * steps / (time.perf_counter() - start)
        out[f"loop/scaling/TurniLinear/farlimit-backmodel/R{R}/agent_steps_per_s"] = round(rate, 1)
    return out


def _rerun_cost(steps: int) -> dict[str, float]:
    """One replica, ``steps`` steps: the compiled loop alone, then open + bulk-log + close its trace."""
    t_import = time.perf_counter()
    import rerun  # noqa: F401  (a fixed cost of the first recording in a process, reported apart)

    from agents.rerun_log import RerunLog

    import_s = time.perf_counter() - t_import
    loop = _loop(1, PAIRS[3:4])
    start = time.perf_counter()
    trace = loop.run(steps, fast=True)
    run_s = time.perf_counter() - start
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        log = RerunLog("save", Path(tmp) / "run.rrd")
        t1 = time.perf_counter()
        log.log_trace(trace)
        t2 = time.perf_counter()
        log.close()
        t3 = time.perf_counter()
    prefix = f"loop/rerun/TurniLinear/R1/{steps}steps"
    return {
        f"{prefix}/loop_seconds": round(run_s, 4),
        f"{prefix}/import_rerun_seconds": round(import_s, 4),
        f"{prefix}/open_seconds": round(t1 - t0, 4),
        f"{prefix}/send_columns_seconds": round(t2 - t1, 4),
        f"{prefix}/close_seconds": round(t3 - t2, 4),
        f"{prefix}/logging_over_loop": round((t3 - t0) / run_s, 3),
        f"{prefix}/send_columns_over_loop": round((t2 - t1) / run_s, 3),
    }


def run(quick: bool = False) -> dict[str, float]:
    seeds = 25
    R = seeds * len(PAIRS)
    steps = 1000 if quick else 20000
    ref_steps = steps  # the same run: the cost per step changes along a run (shift iterations)
    _timed(2, 50, True)  # compile / load the numba caches and run the self-check outside the timing
    _timed(2, 50, False)
    _timed(2, 50, True, "linesearch")
    fast, ref, fast_ls, fast_2 = np.inf, np.inf, np.inf, np.inf
    for _ in range(1 if quick else 3):  # alternated: a slow moment of the machine hits all four
        fast = min(fast, _timed(seeds, steps, True))
        fast_2 = min(fast_2, _timed(seeds, steps, True, threads=2))
        fast_ls = min(fast_ls, _timed(seeds, steps, True, "linesearch"))
        ref = min(ref, _timed(seeds, ref_steps, False))
    fast_rate = R * steps / fast
    ref_rate = R * ref_steps / ref
    ls_rate = R * steps / fast_ls
    prefix = f"loop/TurniLinear/R{R}"
    out = {
        f"{prefix}/fast/agent_steps_per_s": round(fast_rate, 1),
        f"{prefix}/reference/agent_steps_per_s": round(ref_rate, 1),
        f"{prefix}/fast_over_reference": round(fast_rate / ref_rate, 2),
        f"{prefix}/fast/seconds_for_2.5M_agent_steps": round(2.5e6 / fast_rate, 2),
        f"{prefix}/reference/seconds_for_2.5M_agent_steps": round(2.5e6 / ref_rate, 2),
        f"{prefix}/fast+2threads/seconds_for_2.5M_agent_steps": round(2.5e6 / (R * steps / fast_2), 2),
        f"{prefix}/fast+2threads_speedup": round(fast / fast_2, 3),
        f"{prefix}/fast+linesearch/agent_steps_per_s": round(ls_rate, 1),
        f"{prefix}/fast+linesearch/seconds_for_2.5M_agent_steps": round(2.5e6 / ls_rate, 2),
        f"{prefix}/fast+linesearch_over_fast": round(ls_rate / fast_rate, 3),
        f"{prefix}/physical_limit/memory_seconds_for_2.5M_agent_steps": round(
            2.5e6 * AGENT_STEP_BYTES / _bandwidth(), 4
        ),
        f"{prefix}/physical_limit/compute_seconds_for_2.5M_agent_steps_at_3Gflops": round(
            2.5e6 * AGENT_STEP_FLOPS / SCALAR_FLOPS_PER_S, 4
        ),
    }
    for method in ("loop", "linesearch"):
        out[f"{prefix}/backmodel/{method}/mean_shift_iterations_at_end"] = round(
            _iterations(seeds, steps, method), 3
        )
    out.update(_scaling(quick))
    out.update(_rerun_cost(20000 if quick else 200000))
    return out


if __name__ == "__main__":  # pragma: no cover
    for key, value in run(quick=False).items():
        print(f"{key:60s} {value}")
