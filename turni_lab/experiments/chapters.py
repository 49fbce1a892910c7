"""What every chapter's ``main()`` does first (chapters 4 and 5): the output folder, the seed count of a
``--quick`` smoke run, running or reading the sweep's rows, the report's opening sentence."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

QUICK_SEEDS = 3  # a --quick smoke run uses at most this many seeds
QUICK_NOTE = " (QUICK smoke run: tiny grids and caps, the numbers do not test the claims)"


def start(out_dir: str | Path, quick: bool, seeds: int) -> tuple[Path, int]:
    """(OUT, seeds): the Agg backend for matplotlib, OUT created, seeds capped for ``quick``."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return out, min(seeds, QUICK_SEEDS) if quick else seeds


def pool_order(tasks: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The order the pool gets the tasks: query runs first (they step one pattern at a time, the longest
    tasks of chapter 5, which came last in its plan and ran alone at the end: the pool's tail), the rest
    in plan order (the plans list their heaviest families first). Only the order of work depends on it,
    never a number a task computes."""
    return sorted(tasks, key=lambda t: t.get("strategy") is None)  # stable: plan order within each group


def rows_of(
    tasks: list[dict[str, Any]],
    out: Path,
    backend: str,
    workers: int | None,
    finished_only: bool,
    desc: str,
) -> list[dict[str, Any]]:
    """Run (or resume) ``tasks`` into ``OUT/runs`` and return every row; ``finished_only``: run nothing
    and return every finished row in OUT/runs, also of configurations whose defaults have changed since
    (the figures select rows by the parameters they plot). ``OUT/runs/summary.json`` is rewritten."""
    from turni_lab.experiments.runner import read_results, run_tasks, task_key
    from turni_lab.experiments.summary import write_summary
    from turni_lab.experiments.sweeps import run_config

    if finished_only:
        done = read_results(out / "runs")
        tasks = [t for t in tasks if task_key(t) in done]
        rows = [r for group in done.values() for r in group]
    else:
        ran = run_tasks(
            run_config, pool_order(tasks), out / "runs", backend=backend, workers=workers, desc=desc
        )
        by_task: dict[str, list[dict[str, Any]]] = {}
        for row in ran:
            by_task.setdefault(row["task_key"], []).append(row)
        rows = [r for key in dict.fromkeys(task_key(t) for t in tasks) for r in by_task[key]]  # plan order
    write_summary(out / "runs", tasks, rows)
    return rows


def measured_with(seeds: int, quick: bool) -> str:
    """The report's first sentence."""
    return f"Measured with {seeds} seeds per configuration{QUICK_NOTE if quick else ''}."
