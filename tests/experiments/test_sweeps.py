"""Sweep grids (turni_lab.experiments.sweeps): query parameters, refused combinations,
the code fingerprint."""

from __future__ import annotations

import re

import pytest

from turni_lab.experiments.sweeps import CODE, grid, resolve, run_config


def test_query_grid_runs_with_every_nearest_rule():
    tasks = grid(
        "parity",
        {
            "n": [2],
            "learner": ["backmodel-fullbp"],  # BACKPROP has no shift: its query is the pattern itself
            "strategy": ["unequal"],
            "rule": ["nearest", "nearest-other", "boltzmann"],
            "seeds": [2],
            "cap": [200],
        },
    )
    assert [t["rule"] for t in tasks] == ["nearest", "nearest-other", "boltzmann"]
    assert all(t["theta"] == 1.0 and t["continuous"] is False for t in tasks)  # QueryParams defaults
    for task in tasks:
        rows = run_config(task)
        assert len(rows) == 2 and all(0 < r["queried"] <= 1 and r["code"] == CODE for r in rows)


def test_passive_configs_have_no_query_fields_and_strategy_is_required():
    assert "strategy" not in resolve("parity", {"n": 2})
    with pytest.raises(ValueError, match=re.escape("query parameters (rho, limit) need a query strategy")):
        resolve("parity", {"rho": 0.5, "limit": 2})
    with pytest.raises(ValueError, match="only for a fixed dataset"):
        resolve("square", {"strategy": "unequal", "continuous": True})


def test_code_fingerprint_ignores_layout_comments_and_docstrings():
    from turni_lab.experiments.sweeps import _normalised

    plain = _normalised(b"def f(x):\n    return x\n")
    assert _normalised(b'def f(x):  # identity\n    """Doc."""\n\n    return (x)\n') == plain
    assert _normalised(b"def f(x):\n    return x + 1\n") != plain
    assert _normalised(b'"""Module doc."""\nA = 1\n') == _normalised(b"A = 1\n")


def test_code_fingerprint_reads_every_source():
    """Every file of CODE_FILES is found (a path that misses, as the worldmodels files did after the move
    of the experiments into turni_lab, silently drops that file from the fingerprint)."""
    from turni_lab.experiments.sweeps import CODE_FILES, _source

    missing = [name for name in CODE_FILES if not _source(name).is_file()]
    assert missing == []
    assert {_source(name).name for name in CODE_FILES} >= {"kernels.py", "training.py", "sweeps.py"}
