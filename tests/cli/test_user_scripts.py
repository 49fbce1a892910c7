"""scripts/: each user script runs as a user runs it (a subprocess, a small budget), printing what it says."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _script(name: str, *args: str, cwd: Path) -> str:
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / name), *args], cwd=cwd, env=env,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    return res.stdout


def test_every_script_is_tested() -> None:
    assert sorted(p.name for p in (ROOT / "scripts").glob("*.py")) == [
        "bootstrap_bodies.py", "bootstrap_tuning.py", "compare_strategies.py", "live_rerun.py",
        "train_sb3.py", "wmbench_learner.py",
    ]  # fmt: skip


def test_bootstrap_tuning_writes_one_row_per_configuration(tmp_path: Path) -> None:
    import json

    _script("bootstrap_tuning.py", "TurniLinear-v0", "200", "rows.jsonl", cwd=tmp_path)
    rows = [json.loads(line) for line in (tmp_path / "rows.jsonl").read_text().splitlines()]
    assert len(rows) == 2 * 3 * 3 and {r["model"] for r in rows} == {"own", "own-a", "world"}
    assert all(0 <= r["active"] <= 1 and np.isfinite(r["det"]) for r in rows)


def test_bootstrap_bodies_prints_its_table(tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    out = _script("bootstrap_bodies.py", "2", "60", "1", cwd=tmp_path)
    lines = [line for line in out.splitlines() if line.startswith(("| Reacher-v5", "| Swimmer-v5"))]
    assert len(lines) == 4 and all("| True |" in line for line in lines), out


def test_compare_strategies(tmp_path: Path) -> None:
    out = _script("compare_strategies.py", "--seeds", "2", "--steps", "1000", cwd=tmp_path).splitlines()
    rows = {line.split()[0]: [float(v) for v in line.split()[1:]] for line in out[1:]}
    assert list(rows) == ["passive/backprop", "passive/backmodel", "middle/backmodel", "farlimit/backmodel",
                          "faradapt/backmodel"]  # fmt: skip
    assert all(np.isfinite(v).all() and -1 <= v[0] <= 2 for v in rows.values())
    assert rows["passive/backprop"][1] == 0.0 and rows["middle/backmodel"][1] == 1.0  # what the strategies do


def test_live_rerun_saves_without_a_viewer(tmp_path: Path) -> None:
    from agents.rerun_log import read_scalars

    out = _script("live_rerun.py", "--steps", "250", "--chunk", "100", "--save", "live.rrd", cwd=tmp_path)
    assert out.strip() == "250 steps logged to live.rrd"
    scalars = read_scalars(tmp_path / "live.rrd")
    steps, det = scalars["model/det"]
    assert list(steps) == list(range(250)) and np.isfinite(det).all()
    assert list(scalars["robot/turn"][0]) == list(range(250))


@pytest.mark.rl
def test_train_sb3_with_the_curiosity_wrapper(tmp_path: Path) -> None:
    out = _script("train_sb3.py", "--steps", "1024", "--curiosity", cwd=tmp_path).splitlines()
    assert out[0] == "trained 1024 env steps"  # 4 envs x 256 steps: one rollout
    assert out[1].startswith("episode return ") and "final position" in out[1]


def test_wmbench_learner_prints_every_learner_beside_the_ceilings(tmp_path: Path) -> None:
    out = _script("wmbench_learner.py", "150", "1", cwd=tmp_path)
    rows = [line.split(" | ") for line in out.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == 10 and rows[0][0] == "| no change" and rows[0][2].strip(" |") == "1.00"
    assert all(float(r[1]) > 0 and float(r[2].strip(" |")) > 0 for r in rows), out
    assert "seeds 100, 150 steps" in out  # a tuning seed, never a reporting one
