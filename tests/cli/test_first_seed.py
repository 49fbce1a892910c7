"""``--first-seed K`` (issue 20): compare runs the seeds K .. K+N-1 and says so; the pairs equal the same
seeds run directly; bad values exit 2 before any work; the chapter-6 plan and the basin map carry it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def turni(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "turni_lab.cli.cli", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=240)  # fmt: skip


def test_compare_runs_the_named_seeds(tmp_path):
    out = tmp_path / "c"
    res = turni("compare", "--runs", "middle/backmodel-query", "--seeds", "2", "--first-seed", "7", "--steps",
                "40", "--no-figures", "--no-progress", "--out", str(out))  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "2 seeds (7-8)" in res.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed_range"] == [7, 8] and summary["parameters"]["first_seed"] == 7
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert [r["seed"] for r in rows] == [7, 8]
    from agents.controllers import turni as turni_controller
    from agents.loop import build_loop

    det = (
        build_loop("TurniLinear-v0", turni_controller(), ["middle"] * 2, ["backmodel-query"] * 2, [7, 8])
        .run(40)
        .det
    )
    np.testing.assert_array_equal(np.load(out / "traces" / "middle_backmodel-query.npz")["det"], det)


def test_bad_first_seed_is_a_usage_error(tmp_path):
    for cmd in (["compare", "--runs", "passive/backprop"], ["figures", "--chapter", "4"]):
        res = turni(*cmd, "--first-seed", "-1" if cmd[0] == "compare" else "3", "--out", str(tmp_path / "x"))
        assert res.returncode == 2 and "first-seed" in res.stderr, res.stderr
        assert res.stderr.count("\n") == 1


def test_chapter6_plan_and_basin_map_take_the_first_seed(tmp_path):
    from turni_lab.experiments.chapter6 import basins, plan

    t = plan(tmp_path, 3, 10, first_seed=100)
    assert all(task["first_seed"] == 100 for task in t.values())
    assert all("first_seed" not in task for task in plan(tmp_path, 3, 10).values())  # keys as before
    task = basins.tasks(2, 5, first_seed=40)[0]
    assert {r["seed"] for r in basins.run_cell(task)} == {40, 41}
