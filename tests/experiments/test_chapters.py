"""chapters.rows_of: the pool's order of work (query runs first) and the rows in plan order."""

from __future__ import annotations

from turni_lab.experiments.chapters import pool_order, rows_of
from turni_lab.experiments.runner import task_key
from turni_lab.experiments.sweeps import resolve


def _plan() -> list[dict]:
    base = {"n": 2, "learner": "backmodel-fullbp", "cap": 200, "seeds": 2}
    return [
        resolve("parity", {**base, "eta": 0.1}),
        resolve("parity", {**base, "eta": 0.2, "strategy": "unequal", "rule": "nearest"}),
        resolve("parity", {**base, "eta": 0.3}),
        resolve("parity", {**base, "eta": 0.4, "strategy": "far", "rho": 2.5}),
    ]


def test_pool_order_puts_query_runs_first_and_keeps_the_plan_order_otherwise():
    plan = _plan()
    assert [t["eta"] for t in pool_order(plan)] == [0.2, 0.4, 0.1, 0.3]


def test_rows_of_returns_the_rows_in_plan_order(tmp_path):
    plan = _plan()
    rows = rows_of(plan, tmp_path, "inline", None, False, "test")
    assert [r["task_key"] for r in rows] == [task_key(t) for t in plan for _ in range(2)]
    assert [r["seed"] for r in rows] == [0, 1] * 4
    lines = (tmp_path / "runs" / "results.jsonl").read_text().splitlines()
    assert len(lines) == 8 and '"eta": 0.2' in lines[0]  # the pool (here inline) ran a query run first
    again = rows_of(plan, tmp_path, "inline", None, True, "test")  # finished_only reads the same rows
    assert sorted(r["task_key"] for r in again) == sorted(r["task_key"] for r in rows)
