"""The bootstrap chapter (turni figures --chapter bootstrap): its task function, resumability, report."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from turni_lab.experiments import bootstrap


def test_run_config_rows_traces_and_resume(tmp_path) -> None:  # noqa: ANN001
    from turni_lab.experiments.runner import run_tasks

    runs = tmp_path / "runs"
    tasks = [
        bootstrap.task("lin", "TurniLinear-v0", "homeokinesis", "passive", "backprop", 2, 400, runs),
        bootstrap.task("phy", "Turni-v0", "turni", "passive", "backprop", 2, 100, runs),
        bootstrap.task("ir", "TurniIR-v0", "homeokinesis", "passive", "backprop", 2, 240, runs),
    ]
    rows = run_tasks(bootstrap.run_config, tasks, runs, backend="inline", progress=False)
    assert [r["seed"] for r in rows] == [100, 101] * 3
    assert "W" in rows[0] and "W" not in rows[4], "W of eq. 6.3 is recorded for the 2x2 model only"
    for r in rows:
        assert set(bootstrap.MEASURES) <= set(r), sorted(set(bootstrap.MEASURES) - set(r))
        assert r["regime"] in ("active", "saturated", "dead", "quiet")
    assert all(np.isfinite(r["c_gain"]) for r in rows[:2] + rows[4:]), "a learnt controller records its gain"
    assert all(np.isnan(r["c_gain"]) for r in rows[2:4]), "a fixed controller has no C"
    assert all(0 < r["coverage"] <= 1 for r in rows[2:]) and all(np.isnan(r["coverage"]) for r in rows[:2])
    with np.load(bootstrap.trace_path(tasks[0])) as data:
        assert data["record_C"].shape[1:] == (2, 2, 2) and data["det"].shape == (400 // bootstrap.BLOCK, 2)
    stamp = bootstrap.trace_path(tasks[1]).stat().st_mtime_ns
    again = run_tasks(bootstrap.run_config, tasks, runs, backend="inline", progress=False)
    assert [r["seed"] for r in again] == [r["seed"] for r in rows]
    assert bootstrap.trace_path(tasks[1]).stat().st_mtime_ns == stamp, (
        "finished configurations are not redone"
    )


def test_plan_covers_learnt_and_fixed_controllers_and_both_envs(tmp_path) -> None:  # noqa: ANN001
    t = bootstrap.plan(tmp_path, 25, 20000, 20000)
    controllers = {"homeokinesis", "prediction", "turni", "straight", "braitenberg"}
    assert {k["controller"] for k in t.values()} == controllers
    assert {k["env"] for k in t.values()} == {"TurniLinear-v0", "Turni-v0", "TurniIR-v0"}
    strategies = {"passive", "middle", "farlimit", "faradapt", "middle+gate", "farlimit+gate"}
    assert {k["strategy"] for k in t.values()} == strategies
    assert all(k["seeds"] == 25 and k["steps"] == 20000 for k in t.values())


def test_figures_cli_knows_the_chapter() -> None:
    cmd = [sys.executable, "-m", "turni_lab", "figures", "--chapter", "bootstrapp", "--out", "x"]
    bad = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "robot, bootstrap, bodies, got bootstrapp" in bad.stderr, bad.stderr


def test_plan_has_both_timings_inits_and_models_on_every_robot(tmp_path) -> None:  # noqa: ANN001
    """Issue 21: both timings, both C_0 and the model with/without b and S on all three robots,
    each configuration titled in words (not its key)."""
    t = bootstrap.plan(tmp_path, 25, 20000, 20000)
    for env in (bootstrap.LIN, bootstrap.PHY, bootstrap.IR):
        lp = [
            k["learning_params"] for k in t.values() if k["env"] == env and k["controller"] == "homeokinesis"
        ]
        assert {p["ctrl_delay"] for p in lp} == {0, 1}, env
        assert {p["ctrl_init"].split(":")[0] for p in lp} == {"uniform", "identity"}, env
        assert {"own", "own-a"} <= {p["ctrl_model"] for p in lp}, env
    assert all(k["title"] != k["name"] and "_" not in k["title"] for k in t.values())
    assert bootstrap.default_names()[bootstrap.LIN] in t and all(
        n in t for n in bootstrap.issue11_names().values()
    )


def test_figures_and_report_from_a_small_run(tmp_path, monkeypatch) -> None:  # noqa: ANN001
    """Every figure of the chapter from a tiny run: drawn, no two texts overlapping, panels titled."""
    from turni_lab.experiments import plotting
    from turni_lab.experiments.runner import run_tasks, task_key

    overlaps: dict[str, list] = {}
    save = plotting.save

    def checked_save(fig, path, title=None):  # noqa: ANN001, ANN202
        plotting.finish(fig, title)
        overlaps[str(path)] = plotting.text_overlaps(fig)
        assert all(ax.get_title() for ax in fig.axes if ax.get_visible() and ax.has_data()), path
        return save(fig, path, title)

    monkeypatch.setattr(plotting, "save", checked_save)

    runs = tmp_path / "runs"
    full = bootstrap.plan(runs, 2, 200, 200)
    dn, old = bootstrap.default_names(), bootstrap.issue11_names()
    keep = [*dn.values(), old[bootstrap.PHY], old[bootstrap.LIN], "ir_braitenberg_passive_backprop"]
    t = {n: full[n] for n in keep}
    flat = run_tasks(bootstrap.run_config, list(t.values()), runs, backend="inline", progress=False)
    rows = {n: [r for r in flat if r["task_key"] == task_key(k)] for n, k in t.items()}
    figs = tmp_path / "figures"
    pngs = [
        bootstrap.fig_behaviour(t, figs, [dn[bootstrap.PHY], dn[bootstrap.IR], old[bootstrap.PHY]]),
        bootstrap.fig_commands(t, figs, [dn[bootstrap.LIN], old[bootstrap.LIN]]),
        bootstrap.fig_distributions(t, rows, figs),
        bootstrap.fig_arena(t, figs, [dn[bootstrap.PHY], "ir_braitenberg_passive_backprop"]),
    ]
    assert all(p.stat().st_size > 10_000 for p in pngs)
    assert len(overlaps) == 4 and all(v == [] for v in overlaps.values()), overlaps
    report = bootstrap.write_report(tmp_path, t, rows, {"f": pngs[0]}, 2, 100, True, 1.0).read_text()
    assert "reporting seeds 100..101" in report and "chosen on seeds 0..9" in report
    assert "Braitenberg median" in report and report.count("| met |") + report.count("| missed |") == 4
