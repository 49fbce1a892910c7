"""The robot chapter (turni_lab.experiments.robot) on the benchmark instrument: the research-target
check on hand-made numbers, bad input before any work, a --quick smoke run through the CLI that writes
benchmark.json in the issue's schema and resumes without redoing anything."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from turni_lab.experiments import robot

ENV = {**os.environ, "MPLBACKEND": "Agg", "RAY_AUTH_MODE": "disabled"}


def _stats(**methods: tuple[float, float, float]) -> dict[str, dict[str, float]]:
    """method -> (own steps, off-policy MSE, Jacobian error) as summarise gives them."""
    return {m: {"own_steps": own, "online_off_policy": off, "online_jacobian": jac}
            for m, (own, off, jac) in methods.items()}  # fmt: skip


def test_research_target_needs_all_three_parts() -> None:
    stats = _stats(passive=(1.0, 0.010, 0.6), far=(0.9, 0.004, 0.55), **{"eps_random@0.1": (0.9, 0.008, 0.5)})
    (row,) = robot.research_check(stats)
    assert row["eps"] == 0.1 and row["off_policy_vs_passive"] == pytest.approx(0.4)
    assert row["off_policy_eps_over_strategy"] == pytest.approx(2.0) and row["met"]
    stats["eps_random@0.1"]["online_off_policy"] = 0.005  # eps-random nearly as good: 1.25 x only
    assert not robot.research_check(stats)[0]["met"]
    stats = _stats(passive=(1.0, 0.010, 0.6), far=(0.7, 0.001, 0.1), **{"eps_random@0.3": (0.7, 0.1, 0.9)})
    assert not robot.research_check(stats)[0]["met"]  # keeps only 70 % of the controller's steps


def _figures(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "turni_lab", "figures", "--chapter", "robot", *args],
                          capture_output=True, text=True, env=ENV, timeout=900)  # fmt: skip


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--methods", "passive,fra"], "--methods: unknown method 'fra' (did you mean 'far'?)"),
        (["--test-sets", "on_polcy"], "--test-sets: unknown test set 'on_polcy' (did you mean 'on_policy'?)"),
        (["--probes", "0"], "--probes must be an integer >= 1, got 0"),
        (["--eps", "0.1,1.5"], "--eps must be in [0, 1], got 1.5"),
        (["--methods", "eps_random@-0.1"], "eps of 'eps_random@-0.1' must be in [0, 1], got -0.1"),
        (["--first-seed", "99"], "--first-seed 99: reporting seeds [100, 101, 102] are tuning seeds"),
    ],
)
def test_bad_input_is_one_line_and_exit_2_before_work(tmp_path: Path, flags: list[str], message: str) -> None:
    res = _figures("--out", str(tmp_path / "o"), *flags)
    assert res.returncode == 2, res.stderr
    assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not (tmp_path / "o" / "runs").exists()


def test_quick_run_writes_the_benchmark_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "robot"
    res = _figures("--quick", "--backend", "inline", "--out", str(out))
    assert res.returncode == 0, res.stderr
    bench = json.loads((out / "benchmark.json").read_text())
    assert set(bench) == {"TurniIR-v0", "TurniLinear-v0"}
    keys = {"on_policy_mse", "off_policy_mse", "jacobian_error", "own_steps", "contacts_per_1000",
            "offline_fit_mse"}  # fmt: skip
    for env, methods in bench.items():
        assert {"zero", "no_change", "passive", "far", "eps_random@0.1"} <= set(methods), env
        for m, entry in methods.items():
            assert keys <= set(entry), (env, m)
        assert methods["passive"]["own_steps"] == 1.0
        assert methods["eps_random@0.1"]["own_steps"] < 1.0
    assert bench["TurniLinear-v0"]["passive"]["contacts_per_1000"] is None  # no body
    report = (out / "report.md").read_text()
    assert "| *no change* |" in report and "## Targets" in report and "tuning seeds 100" in report
    for png in ("pareto-TurniIR-v0.png", "pareto-TurniLinear-v0.png"):
        assert (out / "figures" / png).stat().st_size > 10_000
    again = _figures("--quick", "--backend", "inline", "--out", str(out))
    assert again.returncode == 0 and "reusing" in again.stderr
    assert json.loads((out / "benchmark.json").read_text()) == bench


def test_pareto_figure_texts_do_not_overlap() -> None:
    from turni_lab.experiments import wmbench as wm
    from turni_lab.experiments.plotting import pyplot, text_overlaps

    def entry(own: float, err: float, dist: float) -> dict[str, float]:
        e = {k: err for k in wm.MEASURES if k.endswith(wm.TEST_SETS)}
        return {**e, "own_steps": own, "distance_free_per_1000": dist, "contacts_per_1000": 0.0}

    stats = {"passive": entry(1.0, 2e-3, 4.8), "far@rho=0.05": entry(0.85, 1.3e-3, 4.6),
             "far": entry(0.94, 1.2e-3, 4.7), "eps_random@0.1": entry(0.9, 5e-4, 4.5),
             "random": entry(0.0, 3e-4, 1.6), "middle": entry(0.0, 4e-3, 4.3)}  # fmt: skip
    fig = robot.draw_pareto("TurniIR-v0", stats)
    assert not text_overlaps(fig)
    assert all(ax.get_xlabel() and ax.get_ylabel() and ax.get_title() for ax in fig.axes)
    pyplot().close(fig)


def test_quick_sb3_puts_ppo_on_the_instrument(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "robot"
    res = _figures(
        "--quick", "--sb3", "--methods", "passive,ppo@error", "--backend", "inline", "--out", str(out)
    )
    assert res.returncode == 0, res.stderr
    bench = json.loads((out / "benchmark.json").read_text())
    for env in ("TurniIR-v0", "TurniLinear-v0"):
        ppo = bench[env]["ppo@error"]
        assert ppo["own_steps"] == 0.0 and ppo["on_policy_mse"] > 0 and ppo["offline_fit_mse"] > 0, env
    assert bench["TurniIR-v0"]["ppo@error"]["contacts_per_1000"] is not None
    assert "ppo@error" in (out / "report.md").read_text()
