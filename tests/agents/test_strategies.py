"""Presentation strategies (thesis §5.2.2, §6.2.1): eq. 6.12, FAR, FARLIMIT reading, eq. 6.13, state."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.strategies import STRATEGIES, StrategyParams, combine, make_strategy


def _step(strategy, yk, yv, norm):
    R = strategy.replicas
    return strategy.mix(np.tile(yk, (R, 1)), np.tile(yv, (R, 1)), np.full(R, norm))


def test_passive_is_the_controller():
    s = make_strategy("passive", replicas=3)
    y, active = _step(s, [0.3, -0.3], [0.9, 0.9], 5.0)
    np.testing.assert_array_equal(y, np.tile([0.3, -0.3], (3, 1)))
    assert not active.any()


@given(
    alpha=st.floats(0.0, 0.99),
    yk=st.lists(st.floats(-1, 1), min_size=2, max_size=2),
    yv=st.lists(st.floats(-1, 1), min_size=2, max_size=2),
)
@settings(max_examples=50, deadline=None)
def test_middle_is_eq_6_12_for_values_in_range(alpha, yk, yv):
    s = make_strategy("middle", StrategyParams(alpha=alpha), replicas=1)
    y, active = s.mix(np.array([yk]), np.array([yv]), np.array([0.0]))
    np.testing.assert_allclose(y[0], alpha * np.array(yk) + (1 - alpha) * np.array(yv), atol=1e-12)
    assert active[0]


def test_virtual_value_saturates_before_mixing():
    s = make_strategy("middle", StrategyParams(alpha=0.1))
    y, _ = s.mix(np.array([[0.0, 0.0]]), np.array([[50.0, -50.0]]), np.array([70.0]))
    np.testing.assert_allclose(y, [[0.9, -0.9]])


def test_far_switches_on_the_threshold():
    s = make_strategy("far", StrategyParams(rho=0.5), replicas=2)
    y, active = s.mix(np.zeros((2, 2)), np.full((2, 2), 0.7), np.array([0.4, 0.6]))
    np.testing.assert_array_equal(active, [False, True])
    np.testing.assert_allclose(y, [[0, 0], [0.7, 0.7]])
    assert np.all(s.threshold == 0.5)


def test_farlimit_pauses_one_step_after_k_active_steps():
    k = 3
    s = make_strategy("farlimit", StrategyParams(rho=0.1, limit=k))
    flags = [bool(_step(s, [0, 0], [1, 1], 1.0)[1][0]) for _ in range(12)]
    # a shift that stays large: k active, one passive, k active, ... (like MIDDLE for a low rho, §6.2.1)
    assert flags == ([True] * k + [False]) * 3


def test_farlimit_pause_ends_early_when_the_shift_drops():
    s = make_strategy("farlimit", StrategyParams(rho=0.1, limit=2, limit_pause=5))
    norms = [1.0, 1.0, 1.0, 1.0, 0.05, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    flags = [bool(_step(s, [0, 0], [1, 1], n)[1][0]) for n in norms]
    assert flags == [True, True, False, False, False, True, True] + [False] * 5 + [True]


def test_farlimit_pause_zero_disables_until_the_shift_drops():
    k = 3
    s = make_strategy("farlimit", StrategyParams(rho=0.1, limit=k, limit_pause=0))
    norms = [1.0] * 7 + [0.05] + [1.0] * 4
    flags = [bool(_step(s, [0, 0], [1, 1], n)[1][0]) for n in norms]
    # k active steps, disabled while the shift stays large, re-armed by the drop below rho
    assert flags == [True] * k + [False] * 4 + [False] + [True] * k + [False]


def test_far_without_limit_stays_active():
    s = make_strategy("far", StrategyParams(rho=0.1, limit=2))  # limit belongs to farlimit only
    flags = [bool(_step(s, [0, 0], [1, 1], 1.0)[1][0]) for _ in range(20)]
    assert all(flags)


def test_faradapt_follows_eq_6_13():
    beta, rho0 = 0.1, 0.2
    s = make_strategy("faradapt", StrategyParams(beta=beta, rho0=rho0))
    rng = np.random.default_rng(0)
    rho = rho0
    for norm in rng.uniform(0, 1, 50):
        assert s.threshold[0] == pytest.approx(rho)
        _, active = _step(s, [0, 0], [1, 1], norm)
        assert active[0] == (norm > rho)
        rho = (1 - beta) * rho + beta * norm


def test_faradapt_threshold_rises_with_a_shift_burst_and_switches_off():
    # a burst of large shifts that decays as the model learns: active at once, then the raised
    # threshold disables active learning while the shifts are still above the old threshold (§6.2.1)
    s = make_strategy("faradapt", StrategyParams(beta=0.1, rho0=0.1))
    norms = 0.1 + 0.9 * 0.9 ** np.arange(100)
    flags = np.array([bool(_step(s, [0, 0], [1, 1], n)[1][0]) for n in norms])
    off = int(np.argmin(flags))
    assert flags[0] and 0 < off < 30 and not flags[off:].any()
    assert norms[off] > 0.1 + 1e-3 and s.threshold[0] > 0.1


def test_faradapt_optional_limit():
    s = make_strategy("faradapt", StrategyParams(beta=0.001, rho0=0.0, faradapt_limit=4, limit_pause=3))
    flags = [bool(_step(s, [0, 0], [1, 1], 1.0)[1][0]) for _ in range(10)]
    assert flags == [True] * 4 + [False] * 3 + [True] * 3


def test_non_finite_virtual_value_is_passive_and_keeps_threshold():
    s = make_strategy("faradapt", StrategyParams(rho0=0.3))
    y, active = s.mix(np.array([[0.2, -0.2]]), np.array([[np.nan, 1.0]]), np.array([np.nan]))
    np.testing.assert_array_equal(y, [[0.2, -0.2]])
    assert not active[0] and s.threshold[0] == 0.3


def test_combined_batch_equals_separate_strategies():
    p = StrategyParams(rho=0.2, limit=2, beta=0.05)
    parts = [make_strategy(n, p, replicas=2) for n in STRATEGIES]
    batch = combine([make_strategy(n, p, replicas=2) for n in STRATEGIES])
    rng = np.random.default_rng(1)
    for _ in range(30):
        yk, yv, norm = rng.uniform(-1, 1, (10, 2)), rng.uniform(-3, 3, (10, 2)), rng.uniform(0, 0.5, 10)
        y, active = batch.mix(yk, yv, norm)
        for i, part in enumerate(parts):
            yi, ai = part.mix(yk[2 * i : 2 * i + 2], yv[2 * i : 2 * i + 2], norm[2 * i : 2 * i + 2])
            np.testing.assert_array_equal(y[2 * i : 2 * i + 2], yi)
            np.testing.assert_array_equal(active[2 * i : 2 * i + 2], ai)
    assert batch.names == [n for n in STRATEGIES for _ in range(2)]


def test_state_dict_round_trip_continues_identically():
    p = StrategyParams(limit=3, beta=0.2, limit_pause=2)
    a = combine([make_strategy(n, p, replicas=3) for n in STRATEGIES])
    rng = np.random.default_rng(2)
    for _ in range(7):
        a.mix(rng.uniform(-1, 1, (15, 2)), rng.uniform(-1, 1, (15, 2)), rng.uniform(0, 0.3, 15))
    b = combine([make_strategy(n, p, replicas=3) for n in STRATEGIES])
    b.load_state_dict(a.state_dict())
    for _ in range(7):
        args = rng.uniform(-1, 1, (15, 2)), rng.uniform(-1, 1, (15, 2)), rng.uniform(0, 0.3, 15)
        for x, y in zip(a.mix(*args), b.mix(*args), strict=True):
            np.testing.assert_array_equal(x, y)


def test_state_dict_rejects_other_parameters():
    a = make_strategy("farlimit", StrategyParams(limit=3))
    with pytest.raises(ValueError, match="different limit"):
        make_strategy("farlimit", StrategyParams(limit=4)).load_state_dict(a.state_dict())


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"alpha": 1.5}, "alpha must be in [0, 1], got 1.5"),
        ({"alpha": -0.1}, "alpha must be in [0, 1], got -0.1"),
        ({"rho": -1.0}, "rho must be >= 0, got -1.0"),
        ({"limit": 0}, "limit must be an integer >= 1, got 0"),
        ({"beta": 0.0}, "beta must be in (0, 1], got 0.0"),
        ({"beta": 1.5}, "beta must be in (0, 1], got 1.5"),
        ({"faradapt_limit": 0}, "faradapt_limit must be an integer >= 1 or None, got 0"),
        ({"rho0": -0.5}, "rho0 must be >= 0 or None, got -0.5"),
        ({"limit_pause": -1}, "limit_pause must be an integer >= 0, got -1"),
    ],
)
def test_invalid_parameters_name_the_value(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        StrategyParams(**kwargs)


def test_unknown_name_did_you_mean():
    with pytest.raises(ValueError, match=re.escape("did you mean 'farlimit'?")):
        make_strategy("farlimt")
    assert make_strategy("FARADAPT").names == ["faradapt"]
