"""The pre-registered grid (issue 20, chapter6/grid.py): the Latin hypercube, the cells, one tiny cell run,
and the decision rule on a constructed table."""

from __future__ import annotations

import numpy as np
import pytest

from turni_lab.experiments.chapter6 import grid


def test_latin_hypercube_has_one_point_per_stratum():
    u = grid.latin_hypercube(40, 7, np.random.default_rng(0))
    assert u.shape == (40, 7) and (u >= 0).all() and (u < 1).all()
    for k in range(7):
        assert sorted(np.floor(u[:, k] * 40).astype(int)) == list(range(40))


def test_cells_are_fixed_and_inside_the_ranges():
    cells = grid.cells()
    assert cells == grid.cells() and len(cells) == grid.N_CELLS
    for name, (lo, hi, _) in grid.RANGES.items():
        vals = [c[name] for c in cells]
        assert lo * 0.999 <= min(vals) and max(vals) <= hi * 1.001, name
    assert {c["tau"] for c in cells} == set(grid.TAUS)
    assert {c["controller"] for c in cells} == set(grid.CONTROLLERS)
    tasks = grid.tasks()
    assert len(tasks) == 2 * grid.N_CELLS + 2 * grid.V0_CELLS
    assert {t["first_seed"] for t in tasks} == {grid.FIRST_SEED}


def test_a_tiny_cell_runs_every_candidate():
    task = {**grid.tasks(first_seed=0, seeds=1, control_seeds=1, steps=30, v0=False)[0], "steps": 30}
    rows = grid.run_cell(task)
    assert [r["candidate"] for r in rows] == [c[0] for c in grid.CANDIDATES]
    assert all(np.isfinite(r["det_final"]) and 0 <= r["active_fraction"] <= 1 for r in rows)
    by = {r["candidate"]: r for r in rows}
    assert by["passive/backmodel"]["active_fraction"] == 0 and by["MIDDLE"]["active_fraction"] == 1


def _entry(wrong, near, active=1.0):
    return {"wrong": wrong, "near": near, "active": active}


def test_decision_rule_prefers_met_cells_and_skips_strategies_it_erases():
    labels = [c[0] for c in grid.CANDIDATES]
    base = {lab: _entry(0.3, 0.5) for lab in labels}
    tab = {f"c{i}": dict(base) for i in range(3)}
    for c in tab:
        tab[c]["MIDDLE +gate"] = _entry(0.0, 1.0, active=0.4)  # meets the targets, but is no longer MIDDLE
        tab[c]["MIDDLE query"] = _entry(0.0, 0.97)
        tab[c]["FARLIMIT k30 +gate"] = _entry(0.01, 0.99)
    tab["c2"]["FARLIMIT k30 +gate"] = _entry(0.05, 0.99)  # misses one cell
    tab["c0"]["FARLIMIT query"] = _entry(0.0, 0.96)
    dec = grid.decide(tab)
    assert dec["best"]["middle"] == "MIDDLE query" and "MIDDLE +gate" in dec["erased"]["middle"]
    assert dec["best"]["farlimit"] == "FARLIMIT k30 +gate"  # 2 cells met beats 1
    assert dec["recommended"] == "MIDDLE query"


def test_the_module_command_takes_help_and_refuses_a_bad_worker_count(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as done:
        grid.cli(["--help"])
    assert done.value.code == 0 and "OUT" in capsys.readouterr().out
    with pytest.raises(SystemExit) as done:
        grid.cli([str(tmp_path / "g"), "0"])
    assert done.value.code == 2 and "WORKERS must be an integer >= 1, got 0" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == [], "nothing was run or written"
