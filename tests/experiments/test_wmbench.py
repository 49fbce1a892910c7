"""The world-model benchmark's instrument (turni_lab.experiments.wmbench): test sets, the Jacobian truth
against finite differences of the real env, the predictors, eps-random, the method names."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest

from turni_lab.experiments import wmbench as wm


def test_eps_random_replaces_the_stated_fraction_deterministically() -> None:
    from agents.controllers import BraitenbergController

    obs = np.zeros((3, 10), np.float32)
    base = BraitenbergController()(0, obs)
    for eps, lo, hi in ((0.0, 0.0, 0.0), (0.3, 0.25, 0.35), (1.0, 1.0, 1.0)):
        a, b = (wm.EpsRandom(BraitenbergController(), eps, [0, 1, 2], 2000) for _ in range(2))
        ya = np.array([a(t, obs) for t in range(2000)])
        yb = np.array([b(t, obs) for t in range(2000)])
        np.testing.assert_array_equal(ya, yb)  # same seeds, same commands
        frac = a.replaced.mean()
        assert lo <= frac <= hi, (eps, frac)
        np.testing.assert_array_equal(ya[~a.replaced], np.broadcast_to(base, ya.shape)[~a.replaced])
        assert np.all(np.abs(ya) <= 1.0)


def test_test_sets_are_deterministic_and_the_noise_free_controller_transitions() -> None:
    from agents.controllers import BraitenbergController
    from turni_env import TurniIREnv

    wm.test_sets.cache_clear()
    a = wm.test_sets("TurniIR-v0", 3, 30)
    wm.test_sets.cache_clear()
    b = wm.test_sets("TurniIR-v0", 3, 30)
    for name in ("on_policy", "off_policy"):
        for x, y in zip(a[name], b[name], strict=True):
            np.testing.assert_array_equal(x, y)
        assert a[name].y.shape == (30, 2) and a[name].x_next.shape == (30, 10)
    # on-policy: replay the controller by hand on the noise-free env of seed TEST_SEED + 3
    env, ctrl = TurniIREnv(sigma=0.0, ir_sigma=0.0), BraitenbergController()
    x, _ = env.reset(seed=wm.TEST_SEED + 3)
    for t in range(wm.WARMUP + 2):
        y = ctrl(t, x[None].astype(np.float32))[0]
        x_next = env.step(y.astype(np.float32))[0]
        if t >= wm.WARMUP:
            k = t - wm.WARMUP
            np.testing.assert_allclose(a["on_policy"].y[k], y, atol=1e-7)
            np.testing.assert_allclose(a["on_policy"].x[k], x, atol=1e-7)
            np.testing.assert_allclose(a["on_policy"].x_next[k], x_next, atol=1e-7)
        x = x_next
    off = a["off_policy"]
    assert not np.allclose(off.y, a["on_policy"].y) and np.all(np.abs(off.y) <= 1.0)
    assert 0 < off.free.sum() <= 30


def test_true_wheel_jacobian_of_turni_ir_matches_finite_differences_of_the_env() -> None:
    from turni_env import TurniIREnv

    J = wm.true_jacobian("TurniIR-v0")
    assert J is not None
    h, y0 = 1e-3, np.array([0.4, -0.3])
    fd = np.empty((2, 2))
    for i in range(2):
        outs = []
        for sign in (1.0, -1.0):
            env = TurniIREnv(sigma=0.0, ir_sigma=0.0)
            env.reset(seed=0, options={"pose": (-0.3, -0.1, 0.3)})  # in the open
            env.step(np.array([0.5, 0.2], np.float32))  # the motors are moving
            y = y0.copy()
            y[i] += sign * h
            outs.append(env.step(y.astype(np.float32))[0][:2].astype(np.float64))
        fd[:, i] = (outs[0] - outs[1]) / (2 * h)
    np.testing.assert_allclose(fd, J, atol=2e-3)
    np.testing.assert_allclose(wm.true_jacobian("TurniLinear-v0"), np.eye(2))  # A's default (eq. 6.2)


def test_jacobian_error_is_zero_for_the_truth_and_one_for_zero() -> None:
    rng = np.random.default_rng(0)
    J = np.array([[0.4, 0.1], [-0.2, 0.3]])
    U = rng.uniform(-1, 1, (50, 12))
    free = np.ones(50, bool)
    assert wm.jacobian_error(lambda V: V[:, :2] @ J.T + V[:, 2:4] ** 2, U, free, J) == pytest.approx(
        0, abs=1e-8
    )
    assert wm.jacobian_error(wm.zero_predictor(10), U, free, J) == pytest.approx(1.0)
    assert np.isnan(wm.jacobian_error(wm.zero_predictor(10), U, np.zeros(50, bool), J))


def test_ridge_and_offline_fits_recover_a_linear_world() -> None:
    rng = np.random.default_rng(1)
    A = np.array([[0.9, 0.2], [-0.1, 0.7]])
    U = rng.uniform(-1, 1, (400, 2))
    T = U @ A.T
    V = rng.uniform(-1, 1, (50, 2))
    np.testing.assert_allclose(wm.ridge_fit(U, T)(V), V @ A.T, atol=1e-3)
    np.testing.assert_allclose(wm.offline_fit(U, T, 0, False, 0)(V), V @ A.T, atol=1e-4)
    # the skip path: x_hat = x + psi(u); a world that keeps its sensors is fitted with psi ~ 0
    U2 = rng.uniform(-1, 1, (300, 4))
    f = wm.offline_fit(U2, U2[:, 2:], 3, True, 0, iters=50)
    np.testing.assert_allclose(f(U2[:20]), U2[:20, 2:], atol=1e-3)


def test_method_names_round_trip_and_bad_names_are_named() -> None:
    for m in wm.methods_of(None):
        assert wm.method_name(*wm.parse_method(m)) == m
    assert wm.parse_method("far@rho=0.2") == ("far", 0.2)
    assert wm.parse_method("far") == ("far", 0.1)
    with pytest.raises(ValueError, match=re.escape("unknown method 'fra' (did you mean 'far'?)")):
        wm.parse_method("fra")
    with pytest.raises(ValueError, match=re.escape("eps of 'eps_random@1.5' must be in [0, 1], got 1.5")):
        wm.parse_method("eps_random@1.5")
    with pytest.raises(ValueError, match=re.escape("far's parameter is rho, got 'beta'")):
        wm.parse_method("far@beta=0.1")


def test_matched_eps_is_the_active_fraction_on_the_grid() -> None:
    stats = {"far": {"own_steps": 0.913}, "middle": {"own_steps": 0.0}, "farlimit": {"own_steps": 0.9}}
    assert wm.matched_eps(stats, done={0.1}) == [0.08]  # middle keeps < 50 %; farlimit's 0.1 is run
    assert wm.matched(0.913) == 0.08 and wm.matched(1.0) == 0.0
    assert wm.matched(0.99) == 0.02  # a strategy active on 1 % of the steps is not compared with passive


def test_tiny_run_rows_have_every_predictor_on_every_test_set() -> None:
    task = wm.task("TurniIR-v0", "eps_random@0.2", [0, 1], 60, 12, {"eta": 0.03, "damping": 0.0,
                   "residual": True}, "x", offline_iter=5)  # fmt: skip
    rows = wm.run_config(task)
    assert [r["seed"] for r in rows] == [0, 1]
    for r in rows:
        assert 0.6 < r["own_steps"] < 0.95 and r["finite"]
        for p in wm.PREDICTORS:
            for t in wm.TEST_SETS:
                assert np.isfinite(r[f"{p}_{t}"]) and r[f"{p}_{t}"] >= 0, (p, t)
        assert r["zero_jacobian"] == 1.0 and r["no_change_jacobian"] == 1.0
    assert rows == wm.run_config(task)  # determinism: same seeds, same rows


def test_residual_model_predicts_the_change_through_the_skip_path() -> None:
    from agents.model import WorldModel
    from agents.params import ModelParams

    mp = ModelParams(hidden=4, model_inputs="action+obs", residual=True)
    plain = ModelParams(hidden=4, model_inputs="action+obs")
    rngs = [np.random.default_rng([s, 1]) for s in (0, 1)]
    m, p = WorldModel(["backmodel"] * 2, mp, rngs, n_obs=10), WorldModel(["backmodel"] * 2, plain,
                      [np.random.default_rng([s, 1]) for s in (0, 1)], n_obs=10)  # fmt: skip
    u = np.random.default_rng(2).uniform(-1, 1, (2, 12))
    np.testing.assert_allclose(m.predict(u), p.predict(u) + u[:, 2:])  # same net, plus x_t
    np.testing.assert_allclose(m.det(u), p.det(u))  # the skip path does not depend on y
    x = u[:, 2:] + 0.01
    _, e_res = m.learn(u, x)
    _, e_plain = p.learn(u, x - u[:, 2:])  # the net's target is the change
    np.testing.assert_allclose(e_res, e_plain)
    np.testing.assert_allclose(m.predict(u), p.predict(u) + u[:, 2:])
    with pytest.raises(ValueError, match=re.escape("residual needs model_inputs 'action+obs', got 'action'")):
        ModelParams(residual=True)


def test_turni_avoid_turns_only_in_the_open_and_backs_away_from_the_front() -> None:
    from agents.controllers import TurniAvoidController

    c = TurniAvoidController()
    open_obs = np.zeros((1, 10), np.float32)
    for t in range(0, 60, 7):
        y = c(t, open_obs)[0]
        assert y[0] == pytest.approx(-y[1]) and y[0] == pytest.approx(np.sin(0.1 * t))
    front = np.zeros((1, 10), np.float32)
    front[0, 4:6] = 0.5  # the two front sensors see a wall
    y = c(0, front)[0]
    assert y[0] < 0 and y[1] < 0  # backs off
    with pytest.raises(ValueError, match="needs TurniIR-v0's 10 sensor values"):
        c(0, np.zeros((1, 2), np.float32))


def test_the_skip_path_takes_the_sensors_after_n_motors() -> None:
    rng = np.random.default_rng(3)
    U = rng.uniform(-1, 1, (300, 3 + 4))  # 3 motors, 4 sensors (no 2-motor slice)
    T = U[:, 3:] + 0.1 * U[:, :1]  # the sensors persist, the first motor nudges them
    f = wm.offline_fit(U, T, 3, True, 0, iters=80, n_motors=3)
    np.testing.assert_allclose(f(U[:20]), T[:20], atol=2e-3)
    message = "residual: inputs must be 2 commands and 4 sensors, got 7"
    with pytest.raises(ValueError, match=re.escape(message)):
        wm.offline_fit(U, T, 3, True, 0, iters=5)


def test_eps_random_draws_commands_for_n_motors() -> None:
    from agents.controllers import make_controller

    a = wm.EpsRandom(make_controller("turni", n_motors=6), 0.5, [0, 1], 100, n_motors=6)
    y = np.array([a(t, np.zeros((2, 17))) for t in range(100)])
    assert y.shape == (100, 2, 6) and np.all(np.abs(y) <= 1.0)
    assert len(np.unique(y[a.replaced])) > 100  # uniform draws on every motor, not the sine's values


def test_history_inputs_pair_each_input_with_the_step_before_inside_an_episode() -> None:
    U = np.arange(12.0).reshape(6, 2)
    valid = np.array([True, True, True, False, True, True])  # step 3 starts a new episode
    H, ok = wm.history_inputs(U, valid)
    np.testing.assert_array_equal(H[2], [4, 5, 2, 3])
    np.testing.assert_array_equal(ok, [False, True, True, False, False, True])


def test_ppo_method_names_and_bad_rewards() -> None:
    assert wm.parse_method("ppo") == ("ppo", 0.0) and wm.method_name("ppo", 0.0) == "ppo"
    assert wm.method_name(*wm.parse_method("ppo@error")) == "ppo@error"
    assert wm.methods_of(None, ppo=True)[-2:] == ["ppo", "ppo@error"]
    with pytest.raises(ValueError, match=re.escape("PPO's reward is one of shift, error, got 'gain'")):
        wm.parse_method("ppo@gain")


def test_ppo_on_the_curiosity_reward_records_its_transitions_and_trains_the_online_model() -> None:
    pytest.importorskip("stable_baselines3")
    task = wm.task("TurniIR-v0", "ppo", [0], 300, 12, {"eta": 0.03, "damping": 0.0, "residual": True},
                   "x", offline_iter=5)  # fmt: skip
    (row,) = wm.run_config(task)
    assert row["own_steps"] == 0.0 and row["finite"]
    assert row["contacts_per_1000"] is not None and row["distance_free_per_1000"] > 0
    for p in wm.PREDICTORS:
        for t in wm.TEST_SETS:
            assert np.isfinite(row[f"{p}_{t}"]), (p, t)
    # the recorder: consecutive transitions chain (x_{t+1} is the next x_t) in the loop's command units
    import gymnasium as gym

    import turni_env  # noqa: F401

    rec = wm.recorder(gym.make("TurniIR-v0"), 20)
    rec.reset(seed=0)
    for _ in range(25):
        rec.step(rec.action_space.sample())
    X, XN, Y = np.array(rec.x), np.array(rec.x_next), np.array(rec.y)
    assert X.shape == (20, 10) and np.all(np.abs(Y) <= 1.0)
    np.testing.assert_array_equal(XN[:-1], X[1:])


def test_reacher_test_sets_and_runs_handle_episodes() -> None:
    pytest.importorskip("mujoco")
    wm.test_sets.cache_clear()
    sets = wm.test_sets("Reacher-v5", 0, 60)
    on = sets["on_policy"]
    assert on.y.shape == (60, 2) and on.x.shape == (60, 10) and wm.true_jacobian("Reacher-v5") is None
    # 50-step episodes: the first transition (t = WARMUP = 50) starts episode 2, with no step before
    np.testing.assert_array_equal(on.y_prev[0], 0.0)
    np.testing.assert_array_equal(on.x_prev[0], on.x[0])
    np.testing.assert_array_equal(on.x[1:10], on.x_next[:9])  # inside the episode, transitions chain
    task = wm.task("Reacher-v5", "eps_random@0.3", [0], 120, 12, {"eta": 0.01, "damping": 0.0,
                   "residual": True}, "x", offline_iter=5)  # fmt: skip
    (row,) = wm.run_config(task)
    assert row["online_jacobian"] != row["online_jacobian"]  # NaN: the truth is unknown
    assert row["no_change_jacobian"] != row["no_change_jacobian"]
    stats = wm.summarise([{**row, "method": "passive", "setting": "Reacher-v5", "no_change_jacobian": 1.0}])
    assert stats["passive"]["no_change_jacobian"] is None  # rows of an older run: no truth, no error
    assert row["contacts_per_1000"] is None and np.isfinite(row["offline_on_policy"])
    assert 0.55 < row["own_steps"] < 0.85


def test_choose_model_ranks_a_diverged_model_last() -> None:
    a, b, c = ({"eta": e, "damping": 0.0, "residual": True} for e in (0.1, 0.01, 0.03))
    rows: list[dict[str, Any]] = [
        {"model": a, "online_on_policy": None},  # JSON's null: a NaN read back from results.jsonl
        {"model": a, "online_on_policy": 1e-4},
        {"model": b, "online_on_policy": 0.5},
        {"model": b, "online_on_policy": 0.2},
        {"model": c, "online_on_policy": float("nan")},
    ]
    chosen, table = wm.choose_model(rows)
    assert chosen == b and table[0] == (b, pytest.approx(0.35))
    assert [v for _, v in table[1:]] == [float("inf")] * 2
