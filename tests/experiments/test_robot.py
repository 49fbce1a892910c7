"""The robot experiment (turni_lab.experiments.robot): the probe set's determinism and strata, the
held-out and behaviour measures on hand-made traces, a tiny resumable run with its report."""

from __future__ import annotations

import numpy as np
import pytest

from agents.types import Trace
from turni_env.arenas import arena_geometry, clearance
from turni_env.turni import BODY_RADIUS
from turni_lab.experiments import robot


def test_probe_set_is_deterministic_per_seed_and_stratified() -> None:
    a, b, c = robot.probe_set(5, 40), robot.probe_set(5, 40), robot.probe_set(6, 40)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a.u, c.u)
    assert a.u.shape == (40, 12) and a.x_next.shape == (40, 10) and a.near.sum() == 20
    assert np.all(np.abs(a.u[:, :2]) <= 1.0)  # uniform commands
    # u = (y_t, wheels_t, IR_t): near probes see something far more often than open ones
    sees_near = (a.u[a.near, 4:] > 0).any(axis=1).mean()
    sees_open = (a.u[~a.near, 4:] > 0).any(axis=1).mean()
    assert sees_near > 0.5 and sees_open < 0.3
    assert np.all((a.x_next[:, 2:] >= 0) & (a.x_next[:, 2:] <= 1))


def test_probe_targets_are_the_noise_free_env_transition() -> None:
    from turni_env import TurniIREnv

    p = robot.probe_set(1, 4)
    rng = np.random.default_rng([1, 3])  # the probe set's Generator, replayed by hand
    env = TurniIREnv(sigma=0.0, ir_sigma=0.0)
    geometry = arena_geometry("obstacles", 1.0)
    half = 0.5 - BODY_RADIUS - robot.NEAR_MIN
    while True:
        x, y = rng.uniform(-half, half, 2)
        gap = clearance(geometry, 1.0, x, y) - BODY_RADIUS
        if gap >= robot.NEAR_MIN and gap < 0.05:
            break
    env.reset(seed=0, options={"pose": (x, y, rng.uniform(-np.pi, np.pi))})
    x_t = env.step(rng.uniform(-1, 1, 2).astype(np.float32))[0]
    y_t = rng.uniform(-1, 1, 2)
    np.testing.assert_array_equal(p.u[0], np.concatenate((y_t, x_t)))
    np.testing.assert_array_equal(p.x_next[0], env.step(y_t.astype(np.float32))[0])


def test_behaviour_measures_on_a_hand_made_trace() -> None:
    tr = Trace.empty(5, 1, pose=True, contact=True)
    tr.pose[:, 0] = [[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0.2, 0, 0], [0.5, 0.4, 0]]
    tr.contact[:, 0] = [False, False, True, True, False]
    tr.active[:, 0] = [False, True, False, False, False]
    tr.y[:, 0] = [[0, 0], [0, 0], [0.95, 0.95], [-1, -1], [0.05, 0.05]]  # cells (5,5), (9,9), (0,0)
    m = robot.behaviour(tr, random=False)
    assert m["kept"][0] == pytest.approx(0.8)
    assert m["contacts_per_1000"][0] == pytest.approx(1000 / 5)  # one onset in 5 steps
    assert m["distance_free_per_1000"][0] == pytest.approx(0.1 * 1000 / 5)  # only the first move is free
    assert robot.behaviour(tr, random=True)["kept"][0] == 0.0
    assert m["coverage"][0] == pytest.approx(3 / 100)


def test_tiny_run_rows_and_report(tmp_path) -> None:
    rows = robot.run_method({"method": "farlimit", "seeds": [0, 1], "steps": 120, "hidden": 4, "n_probe": 10})
    assert [r["seed"] for r in rows] == [0, 1]
    for r in rows:
        assert r["finite"] and r["mse"] > 0 and 0 <= r["kept"] <= 1
        assert r["mse"] == pytest.approx((r["mse_near"] + r["mse_open"]) / 2)  # equal strata
    stats = robot.summarise(
        [{**r, "method": "farlimit"} for r in rows] + [{**r, "method": "passive"} for r in rows]
    )
    path = robot.write_report(
        tmp_path, stats, 2, 120, 10, robot.pareto_figure(stats, tmp_path / "p.png"), 1.0, True
    )
    text = path.read_text()
    assert "| farlimit |" in text and "farlimit: MSE 1.00 x passive" in text and (tmp_path / "p.png").exists()


@pytest.mark.rl
def test_ppo_rows_have_the_same_measures() -> None:
    pytest.importorskip("stable_baselines3")
    rows = robot.run_ppo({"method": "ppo-error", "seeds": [0], "steps": 300, "hidden": 4, "n_probe": 10})
    (row,) = rows
    assert row["finite"] and row["mse"] > 0 and row["kept"] == 0.0
    assert set(row) >= {"mse_near", "mse_open", "distance_free_per_1000", "contacts_per_1000"}
