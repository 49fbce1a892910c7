"""`turni bench` section "sweeps": wall time of the 4-Parity comparison grid of §4.6.2.

The grid: BACKPROP, BACKMODELGIANT, BACKMODEL, BACKMODELFULLBP x eta {0.05, 0.1, 0.2, 0.4} x init
{0.01, 0.1} x order {ordered, sampled} x 25 seeds, cap 32 000 presentations (64 configurations,
1 600 runs). Measured three ways in the same run, so the ratios are meaningful on a noisy machine:

- ``pool``: one task per configuration (25 replicas batched) on the local process pool (2 workers);
- ``pool_eta_batched``: one task per (rule, init, order) with the 4 learning rates as per-replica eta
  (R = 100 replicas in one learner, 16 tasks) on the same pool;
- ``inline``: the per-configuration tasks of a sub-grid (BACKPROP and BACKMODELFULLBP only: the full
  grid inline would take minutes) in this process, one after the other, and the same sub-grid on the
  pool -> ``pool2_speedup`` on that sub-grid, and on a local Ray instance (2 CPUs, bound to 127.0.0.1,
  no dashboard, started and stopped here; its start-up is timed apart) -> ``ray2_speedup``, so a user
  sees when Ray pays (a cluster with more cores than this machine) and when the pool is enough.

Where the time goes: presentations that still run after their replicas are solved do not exist
(inactive replicas are skipped), so the cost is the unsolved replicas running to the cap —
BACKMODELGIANT with init 0.01 and ordered presentation spends ~60 shift iterations per presentation
for 32 000 presentations — plus per-epoch Python overhead (evaluation and index drawing).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

SECTION = "sweeps"
RULES4 = ("backprop", "backmodelgiant", "backmodel", "backmodel-fullbp")
ETAS = (0.05, 0.1, 0.2, 0.4)


def comparison_grid(
    seeds: int = 25,
    cap: int = 32000,
    rules=RULES4,
    etas=ETAS,
    inits=(0.01, 0.1),  # noqa: ANN001
    orders=("ordered", "sampled"),
    eta_batched: bool = False,
) -> list[dict]:
    """The 4-Parity comparison grid as runner tasks (eta as a list per task if ``eta_batched``)."""
    from turni_lab.experiments.sweeps import grid

    lists = {
        "n": [4],
        "learner": list(rules),
        "init": list(inits),
        "order": list(orders),
        "seeds": [seeds],
        "cap": [cap],
    }
    if eta_batched:
        lists["eta"] = [list(etas)]
    else:
        lists["eta"] = list(etas)
    # the slowest first, so the pool's last tasks are short (BACKMODELGIANT, ordered, low init is slowest)
    cost = {"backmodelgiant": 0, "backmodel": 1, "backmodel-fullbp": 2, "backprop": 3}
    return sorted(grid("parity", lists), key=lambda t: (cost.get(t["learner"], 4), t["order"], t["init"]))


def _time_grid(tasks: list[dict], backend: str, workers: int | None) -> tuple[float, list[dict]]:
    from turni_lab.experiments.runner import run_tasks
    from turni_lab.experiments.sweeps import run_config

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        rows = run_tasks(run_config, tasks, Path(tmp), backend=backend, workers=workers, progress=False)
        return time.perf_counter() - start, rows


def _time_grid_ray(tasks: list[dict], workers: int = 2) -> tuple[float, float]:
    """(seconds to start a local Ray instance, seconds for the tasks on it through the runner)."""
    import os

    os.environ.setdefault("RAY_AUTH_MODE", "disabled")
    import ray

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        ray.init(
            num_cpus=workers,
            include_dashboard=False,
            _node_ip_address="127.0.0.1",  # loopback only: nothing listens on other interfaces
            _temp_dir=str(Path(tmp) / "ray"),
            log_to_driver=False,
        )
        started = time.perf_counter() - start
        try:
            wall, _ = _time_grid(tasks, "ray", workers)
        finally:
            ray.shutdown()
    return started, wall


def _chapter_seconds(chapter: int, quick: bool) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of ``turni figures --chapter N [--quick]`` into a fresh folder, in a
    subprocess (its imports and numba cache loads included, as a user pays them; the cache is warm from
    the sections above). CPU seconds are user + system time of the subprocess and its pool workers:
    CPU / wall is how well the run used the cores (2 at the most here)."""
    import resource
    import subprocess
    import sys

    def children_cpu() -> float:
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        return usage.ru_utime + usage.ru_stime

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "turni_lab", "figures", "--chapter", str(chapter), "--out", tmp]
        cpu0, start = children_cpu(), time.perf_counter()
        done = subprocess.run(cmd + (["--quick"] if quick else []), capture_output=True, text=True)
        wall, cpu = time.perf_counter() - start, children_cpu() - cpu0
        if done.returncode != 0:
            tail = done.stderr.strip().splitlines()[-1:] or ["(no message)"]
            raise RuntimeError(f"turni figures --chapter {chapter} failed: {tail[0]}")
        return wall, cpu


def chapters(quick: bool = False) -> dict[str, float]:
    """The thesis's chapters as a user runs them: chapters 5 and 6 at full size (targets 30 s and 20 s),
    chapter 4 as its --quick proxy (the full run, ~9 min before issue 14, is too long for the bench;
    target 3 min; the ratio full / quick measured once is in docs/interpretation/experiments.md).
    ``quick``: every chapter --quick. Per chapter the wall seconds, the CPU seconds of the run and its
    pool workers, and CPU / wall (the cores used on average)."""
    out: dict[str, float] = {}
    for chapter in (6, 5, 4):
        size = "quick" if quick or chapter == 4 else "full"
        wall, cpu = _chapter_seconds(chapter, size == "quick")
        out[f"chapters/{chapter}/{size}/seconds"] = round(wall, 2)
        out[f"chapters/{chapter}/{size}/cpu_seconds"] = round(cpu, 2)
        out[f"chapters/{chapter}/{size}/cores_used"] = round(cpu / wall, 3)
    return out


def run(quick: bool = False) -> dict[str, float]:
    """Wall times in seconds; quick: 2 seeds, cap 2 000 (seconds instead of minutes)."""
    from turni_lab.experiments.sweeps import run_config

    seeds, cap = (2, 2000) if quick else (25, 32000)
    prefix = f"sweeps/parity4-grid/seeds{seeds}-cap{cap}"
    run_config(comparison_grid(1, 100, rules=RULES4[:1], etas=(0.1,), inits=(0.1,), orders=("ordered",))[0])
    out: dict[str, float] = {}
    tasks = comparison_grid(seeds, cap)
    wall, rows = _time_grid(tasks, "process", 2)
    out[f"{prefix}/pool2/seconds"] = round(wall, 2)
    presentations = sum(r["presentations"] for r in rows)
    out[f"{prefix}/presentations"] = float(presentations)
    out[f"{prefix}/pool2/us_per_presentation"] = round(1e6 * wall / presentations, 3)
    wall_b, _ = _time_grid(comparison_grid(seeds, cap, eta_batched=True), "process", 2)
    out[f"{prefix}/pool2_eta_batched/seconds"] = round(wall_b, 2)
    out[f"{prefix}/eta_batched_speedup"] = round(wall / wall_b, 3)
    # in-process vs pool on a sub-grid (BACKPROP and BACKMODEL-FULLBP only, so inline stays short)
    sub = comparison_grid(seeds, cap, rules=("backprop", "backmodel-fullbp"))
    wall_in, _ = _time_grid(sub, "inline", None)
    wall_pool, _ = _time_grid(sub, "process", 2)
    out[f"{prefix}/subgrid-bp-fullbp/inline/seconds"] = round(wall_in, 2)
    out[f"{prefix}/subgrid-bp-fullbp/pool2/seconds"] = round(wall_pool, 2)
    out[f"{prefix}/subgrid-bp-fullbp/pool2_speedup"] = round(wall_in / wall_pool, 3)
    try:
        ray_start, wall_ray = _time_grid_ray(sub)
    except ImportError:  # the ray extra is not installed: no Ray figures
        out.update(chapters(quick))
        return out
    out[f"{prefix}/subgrid-bp-fullbp/ray2/start_seconds"] = round(ray_start, 2)
    out[f"{prefix}/subgrid-bp-fullbp/ray2/seconds"] = round(wall_ray, 2)
    out[f"{prefix}/subgrid-bp-fullbp/ray2_speedup"] = round(wall_in / wall_ray, 3)
    out[f"{prefix}/subgrid-bp-fullbp/ray2_speedup_with_start"] = round(wall_in / (wall_ray + ray_start), 3)
    out.update(chapters(quick))  # last: a failing chapter raises after the grid figures are measured
    return out
