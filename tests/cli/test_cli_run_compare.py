"""Tiny-budget subprocess smoke tests of ``turni run`` and ``turni compare`` (real CLI, real files)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def turni(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "turni_lab.cli.cli", *args], capture_output=True, text=True,
                          cwd=cwd or ROOT, timeout=240)  # fmt: skip


def test_run_writes_trace_summary_checkpoint_and_rrd(tmp_path):
    rrd = tmp_path / "run.rrd"
    res = turni("run", "--env", "TurniLinear-v0", "--controller", "turni", "--strategy", "farlimit",
                "--learner", "backmodel", "--steps", "600", "--seed", "3", "--rerun-save", str(rrd),
                "--out", str(tmp_path / "out"), "--checkpoint", str(tmp_path / "agent.npz"),
                "--no-progress")  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "det" in res.stdout and "W = " in res.stdout
    trace = np.load(tmp_path / "out" / "trace.npz")
    assert trace["det"].shape == (600, 1)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["seeds"] == 1 and summary["diverged"] == 0
    from agents.rerun_log import read_scalars

    steps, det = read_scalars(rrd)["model/det"]
    np.testing.assert_array_equal(det.astype(np.float32), trace["det"][:, 0])
    resumed = turni("run", "--resume", str(tmp_path / "agent.npz"), "--steps", "100", "--no-progress")
    assert resumed.returncode == 0, resumed.stderr
    assert "steps 600..699" in resumed.stdout


def test_run_invalid_parameter_exits_2_in_a_subprocess():
    res = turni("run", "--steps", "10", "--alpha", "1.5")
    assert res.returncode == 2 and "alpha must be in [0, 1], got 1.5" in res.stderr
    assert "W = " not in res.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--rho", "-1"], "rho must be >= 0, got -1.0"),
        (["--limit", "0"], "limit must be an integer >= 1, got 0"),
        (["--beta", "0"], "beta must be in (0, 1], got 0.0"),
        (["--strategy", "farlimt"], "did you mean 'farlimit'?"),
        (["--learner", "backmodell"], "did you mean 'backmodel'?"),
        (["--config", "missing.toml"], "does not exist"),
        (["--env", "TurniLinear-v1"], "did you mean 'TurniLinear-v0'?"),
        (["--noise", "pink"], "noise must be one of ['gaussian', 'uniform'], got 'pink'"),
    ],
)
def test_run_invalid_input_exits_2_before_running(args, message, capsys):
    from turni_lab.cli.cli import main

    assert main(["run", "--steps", "10", *args]) == 2
    captured = capsys.readouterr()
    assert message in captured.err and "W = " not in captured.out


def test_compare_table_summary_traces_figures_and_resume(tmp_path):
    out = tmp_path / "cmp"
    config = tmp_path / "cmp.toml"
    config.write_text('runs = "passive/backprop,farlimit/backmodel"\nseeds = 3\nsteps = 400\nrho = 0.2\n')
    res = turni("compare", "--config", str(config), "--out", str(out), "--backend", "inline", "--no-progress")
    assert res.returncode == 0, res.stderr
    assert "passive/backprop" in res.stdout and "farlimit/backmodel" in res.stdout and "det" in res.stdout
    summary = json.loads((out / "summary.json").read_text())
    runs = {r["label"]: r for r in summary["runs"]}
    assert set(runs) == {"passive/backprop", "farlimit/backmodel"}
    for entry in runs.values():
        for key in ("strategy", "learner", "seeds", "steps", "det_mean", "det_std", "abs_forward_mean",
                    "abs_turn_mean", "active_fraction", "mean_active_run", "diverged"):  # fmt: skip
            assert key in entry
        assert entry["seeds"] == 3 and entry["steps"] == 400 and entry["params"]["rho"] == 0.2
    assert runs["passive/backprop"]["active_fraction"] == 0.0
    traces = np.load(out / "traces" / "farlimit_backmodel.npz")
    assert traces["det"].shape == (400, 3)
    assert (out / "figures" / "compare.png").stat().st_size > 0
    lines = (out / "results.jsonl").read_text().splitlines()
    again = turni(
        "compare", "--config", str(config), "--out", str(out), "--backend", "inline", "--no-progress"
    )
    assert again.returncode == 0 and (out / "results.jsonl").read_text().splitlines() == lines  # resumed


def test_compare_invalid_input_exits_2(tmp_path):
    res = turni("compare", "--runs", "middle/backprop,farlimit/bakmodel", "--out", str(tmp_path / "x"))
    assert res.returncode == 2 and "did you mean 'backmodel'?" in res.stderr
    assert not (tmp_path / "x").exists()
    res = turni("compare", "--runs", "middle", "--out", str(tmp_path / "x"))
    assert res.returncode == 2 and "strategy/learner" in res.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text("alfa = 0.3\n")
    res = turni("compare", "--config", str(bad))
    assert res.returncode == 2 and "did you mean 'alpha'?" in res.stderr


def test_compare_ctrl_c_keeps_finished_pairs_and_says_where(tmp_path):
    import signal
    import time

    out = tmp_path / "cc"
    proc = subprocess.Popen(
        [sys.executable, "-m", "turni_lab.cli.cli", "compare", "--runs", "passive/backprop,middle/backmodel",
         "--seeds", "60", "--steps", "40000", "--out", str(out), "--backend", "inline", "--no-progress",
         "--no-figures"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # a pytest started in the background (`pytest &`) ignores SIGINT, and children inherit that
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    results = out / "results.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and not (results.exists() and len(results.read_text().splitlines()) >= 60):
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and str(results) in err
    rows = [json.loads(line) for line in results.read_text().splitlines()]
    assert len(rows) == 60 and {r["strategy"] for r in rows} == {"passive"}
    assert (out / "traces" / "passive_backprop.npz").exists()
    assert not (out / "traces" / "middle_backmodel.npz").exists()


@pytest.mark.rl
def test_compare_sb3_writes_the_rl_comparison_and_chapter6_reports_it(tmp_path):
    pytest.importorskip("stable_baselines3")
    from turni_lab.experiments.chapter6 import sb3_section

    out = tmp_path / "cmp"
    res = turni("compare", "--runs", "passive/backmodel", "--seeds", "2", "--steps", "600", "--sb3",
                "--sb3-seeds", "1", "--out", str(out), "--no-progress", "--no-figures")  # fmt: skip
    assert res.returncode == 0, res.stderr
    report = (out / "sb3" / "rl_compare.md").read_text()
    results = json.loads((out / "sb3" / "rl_compare.json").read_text())
    assert results["steps"] == 600 and results["seeds"] == [0]
    methods = set(results["results"]["TurniLinear-v0"])
    assert {"ppo-shift", "ppo-error", "random", "passive"} <= methods, methods
    assert report in res.stdout
    assert sb3_section(out) == ["", report]  # the chapter-6 report's last section


def test_run_and_compare_on_turni_ir_with_state_inputs_and_braitenberg(tmp_path):
    rrd = tmp_path / "ir.rrd"
    common = ("--env", "TurniIR-v0", "--model-inputs", "action+obs", "--hidden", "4", "--controller",
              "braitenberg", "--steps", "200", "--no-progress")  # fmt: skip
    res = turni("run", *common, "--strategy", "farlimit", "--learner", "backmodel", "--seed", "1",
                "--rerun-save", str(rrd), "--out", str(tmp_path / "out"))  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "TurniIR-v0, controller braitenberg" in res.stdout
    trace = np.load(tmp_path / "out" / "trace.npz")
    assert trace["sensors"].shape == (200, 1, 10) and trace["predicted"].shape == (200, 1, 10)
    from agents.rerun_log import read_scalars

    series = read_scalars(rrd)
    for name in ("wheel_left", "ir2"):
        steps, measured = series[f"sensors/measured/{name}"]
        k = 0 if name == "wheel_left" else 4
        np.testing.assert_array_equal(measured.astype(np.float32), trace["sensors"][:, 0, k])
        assert len(series[f"sensors/predicted/{name}"][1]) == 200
    cmp = turni("compare", *common, "--runs", "passive/backmodel,faradapt/backmodel", "--seeds", "2",
                "--out", str(tmp_path / "cmp"))  # fmt: skip
    assert cmp.returncode == 0, cmp.stderr
    summary = json.loads((tmp_path / "cmp" / "summary.json").read_text())
    assert summary["env"] == "TurniIR-v0" and summary["controller"] == "braitenberg"
    for entry in summary["runs"]:  # coverage and contacts of robots with a pose (issue 21)
        assert 0 < entry["coverage"] <= 1 and entry["contacts"] >= 0, entry
        assert {"coverage_median", "contacts_per_1000"} <= set(entry), sorted(entry)
    one = json.loads((tmp_path / "out" / "summary.json").read_text())
    from turni_env.turni import TurniParams

    L = TurniParams().arena_size
    cells = {tuple(np.clip(((p / L + 0.5) * 10).astype(int), 0, 9)) for p in trace["pose"][:, 0, :2]}
    onsets = np.sum(np.diff(trace["contact"][:, 0].astype(int), prepend=0) == 1)
    assert one["coverage"] == pytest.approx(len(cells) / 100) and one["contacts"] == float(onsets), one
    assert "coverage" in res.stdout
