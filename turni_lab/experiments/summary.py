"""Aggregate the rows of a sweep per configuration and write ``OUT/summary.json``.

One configuration is one task of :func:`turni_lab.experiments.runner.run_tasks` (all its seeds). For each the
summary holds every parameter of the task, ``seeds`` (rows), ``success_rate``, and the median, mean and
std of the measure (``presentations`` by default). **Unsolved runs are counted at the cap**: their
measure is replaced by the task's cap before the statistics (the file says so under ``"counting"``),
which is also how the thesis's plots are "warped" by the abort limit (§4.6.3). The mean over solved runs
only is given beside it, and the mean of every other numeric row field under ``"means"``. The file is
strict JSON: a statistic without a value (NaN, e.g. the solved-only mean when no run solved) is null.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from agents.storage import finite_or_none, task_key, write_json

__all__ = ["finite_or_none", "summarize", "write_summary"]

_BOOKKEEPING = ("task_key", "row_index", "task_rows", "seed")


def _stats(values: list[float]) -> tuple[float, float, float]:
    """median, mean, std (population) of a non-empty list; NaN for an empty one."""
    if not values:
        return math.nan, math.nan, math.nan
    ordered = sorted(values)
    n = len(ordered)
    median = ordered[n // 2] if n % 2 else 0.5 * (ordered[n // 2 - 1] + ordered[n // 2])
    mean = sum(ordered) / n
    std = math.sqrt(sum((v - mean) ** 2 for v in ordered) / n)
    return median, mean, std


def summarize(
    tasks: Iterable[dict[str, Any]],
    rows: Iterable[dict[str, Any]],
    value: str = "presentations",
    success: str = "solved",
    cap: str = "cap",
) -> list[dict[str, Any]]:
    """One dict per task (in task order): its parameters, ``task_key``, ``seeds`` and the statistics.

    value: the row field to aggregate; success: the boolean row field; cap: the task (or row) field
    holding the cap that unsolved runs are counted at (if absent, unsolved runs count as they are).
    """
    by_key: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        by_key.setdefault(row["task_key"], []).append(row)
    configs = []
    for task in tasks:
        key = task_key(task)
        group = by_key.get(key, [])
        counted, solved_values = [], []
        for row in group:
            v = row.get(value)
            if v is None:
                continue
            ok = bool(row.get(success, True))
            limit = row.get(cap, task.get(cap))
            counted.append(float(v) if ok or limit is None else float(limit))
            if ok:
                solved_values.append(float(v))
        median, mean, std = _stats(counted)
        means: dict[str, float] = {}
        for name in {k for row in group for k in row}:
            if name in task or name in _BOOKKEEPING or name in (value, success):
                continue
            nums = [
                float(r[name])
                for r in group
                if isinstance(r.get(name), (int, float)) and not isinstance(r.get(name), bool)
            ]
            if nums:
                means[name] = sum(nums) / len(nums)
        n_solved = sum(bool(r.get(success, True)) for r in group)
        configs.append(
            {
                **task,
                "task_key": key,
                "seeds": len(group),
                "success_rate": n_solved / len(group) if group else math.nan,
                f"median_{value}": median,
                f"mean_{value}": mean,
                f"std_{value}": std,
                f"mean_{value}_solved_only": _stats(solved_values)[1],
                "means": dict(sorted(means.items())),
            }
        )
    return configs


def write_summary(
    out_dir: str | Path,
    tasks: Iterable[dict[str, Any]],
    rows: Iterable[dict[str, Any]],
    value: str = "presentations",
    success: str = "solved",
    cap: str = "cap",
) -> Path:
    """Write ``out_dir/summary.json`` (``{"counting": ..., "configs": [...]}``) and return its path."""
    configs = summarize(tasks, rows, value=value, success=success, cap=cap)
    doc = {
        "value": value,
        "counting": f"unsolved runs ({success} false) are counted at the cap ('{cap}') in median/mean/std "
        f"of {value}; mean_{value}_solved_only excludes them",
        "configs": configs,
    }
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    return write_json(Path(out_dir) / "summary.json", doc)
