"""Smoke tests of `turni sweep` and `turni figures` as subprocesses (tiny budgets), and their bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

TURNI = [sys.executable, "-m", "turni_lab.cli.cli"]
ROOT = Path(__file__).resolve().parents[2]


def turni(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run([*TURNI, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_sweep_runs_grid_and_resumes(tmp_path):
    args = [
        "sweep",
        "parity",
        "--n",
        "2",
        "--learner",
        "backprop,backmodel-fullbp",
        "--eta",
        "0.3",
        "--seeds",
        "2",
        "--cap",
        "400",
        "--out",
        str(tmp_path),
        "--workers",
        "2",
    ]
    first = turni(*args)
    assert first.returncode == 0, first.stderr
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    assert len(lines) == 4
    rows = [json.loads(line) for line in lines]
    assert {r["learner"] for r in rows} == {"backprop", "backmodel-fullbp"}
    assert all(r["n"] == 2 and r["eta"] == 0.3 and r["cap"] == 400 for r in rows)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["configs"]) == 2 and all(c["seeds"] == 2 for c in summary["configs"])
    again = turni(*args, "--backend", "inline")
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "results.jsonl").read_text().splitlines() == lines  # nothing redone


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--eta", "-1"], "eta must be finite and >= 0, got -1.0"),
        (["--learner", "backprp"], "did you mean 'backprop'"),
        (["--hidden-layers", "2"], "--hidden-layers is not a parameter of parity"),
        (["--eta", "abc"], "eta must be a number, got 'abc'"),
        (["--backend", "rey"], "--backend must be one of process, ray, inline, got 'rey'"),
        (["--rho", "0.5"], "query parameters (rho) need a query strategy"),
        (["--strategy", "farr"], "did you mean 'far'"),
    ],
)
def test_sweep_bad_values_exit_2(tmp_path, flags, message):
    res = turni("sweep", "parity", "--out", str(tmp_path / "x"), *flags)
    assert res.returncode == 2
    assert message in res.stderr
    assert not (tmp_path / "x").exists()  # nothing ran


@pytest.mark.parametrize("chapter", ["4", "5"])
def test_figures_quick(tmp_path, chapter):
    res = turni("figures", "--chapter", chapter, "--out", str(tmp_path), "--quick", "--seeds", "2")
    assert res.returncode == 0, res.stderr
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    expected = (
        [f"fig4_{k}.png" for k in range(10, 22)]
        if chapter == "4"
        else ["fig5_2.png", "fig5_3.png", "fig5_4.png"]
    )
    assert pngs == expected
    report = (tmp_path / "report.md").read_text()
    assert "| § | thesis claim | measured | reproduces |" in report and "QUICK" in report
    assert (tmp_path / "runs" / "summary.json").exists()


def test_figures_bad_chapter(tmp_path):
    res = turni("figures", "--chapter", "9", "--out", str(tmp_path))
    known = "--chapter must be one of 4, 5, 6, robot, bootstrap, bodies"
    assert res.returncode == 2 and f"{known}, got 9" in res.stderr
    res = turni("figures", "--chapter", "robt", "--out", str(tmp_path))
    assert res.returncode == 2 and f"{known}, got robt" in res.stderr


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--chapter", "4", "--sb3"], "--sb3 is for chapter 6, got --chapter 4"),
        (["--chapter", "5", "--basins"], "--basins is for chapter 6, got --chapter 5"),
        (["--chapter", "6", "--finished-only"], "--finished-only is for chapters 4 and 5"),
    ],
)
def test_figures_chapter_specific_flags_exit_2(tmp_path, flags, message):
    res = turni("figures", *flags, "--out", str(tmp_path / "x"))
    assert res.returncode == 2 and message in res.stderr
    assert not (tmp_path / "x").exists()  # nothing ran


def test_figures_chapter6_runs_on_the_chosen_backend(tmp_path):
    res = turni("figures", "--chapter", "6", "--out", str(tmp_path), "--quick", "--seeds", "2",
                "--backend", "inline")  # fmt: skip
    assert res.returncode == 0, res.stderr
    report = (tmp_path / "report.md").read_text()
    assert "2 seeds x 4000 steps" in report and "turni figures --chapter 6 --sb3" in report
