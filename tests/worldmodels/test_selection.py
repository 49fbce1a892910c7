"""PROPSELECTION m (§5.1), nearest-pattern rules incl. Boltzmann (eq. 5.1), strategies (§5.2.2)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from worldmodels.selection import (
    QueryParams,
    QueryStrategy,
    boltzmann_probabilities,
    choice_rows,
    nearest_pattern,
    propselection_probabilities,
)


def test_propselection_proportional_with_minimum():
    p = propselection_probabilities(np.array([[4.0, 2.0, 0.1, 0.0]]), m=0.1)
    q = np.array([4.0, 2.0, 0.4, 0.4])
    np.testing.assert_allclose(p[0], q / q.sum())


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0, 10), min_size=2, max_size=12), st.floats(0.01, 1.0))
def test_propselection_minimum_is_m_times_largest(shifts, m):
    p = propselection_probabilities(np.array([shifts]), m)[0]
    assert np.isclose(p.sum(), 1.0)
    assert p.min() >= m * p.max() * (1 - 1e-12)
    if max(shifts) > 0:
        order = np.argsort(shifts)
        assert np.all(np.diff(p[order]) >= -1e-15)  # monotone in the shift size


def test_propselection_m_one_and_zero_shifts_are_uniform():
    np.testing.assert_allclose(propselection_probabilities(np.array([[3.0, 1.0, 0.0]]), 1.0), 1 / 3)
    np.testing.assert_allclose(propselection_probabilities(np.zeros((2, 4)), 0.1), 0.25)
    with pytest.raises(ValueError, match=re.escape("m must be in (0, 1], got 0.0")):
        propselection_probabilities(np.ones((1, 2)), 0.0)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0, 50), min_size=1, max_size=10), st.floats(0, 100))
def test_boltzmann_normalised_and_matches_eq_5_1(d, theta):
    p = boltzmann_probabilities(np.array([d]), theta)[0]
    assert np.isclose(p.sum(), 1.0) and np.all(p >= 0)
    if theta * max(d) < 500:  # where the textbook form does not underflow
        z = np.exp(-theta * np.array(d))
        np.testing.assert_allclose(p, z / z.sum(), rtol=1e-9, atol=1e-300)


def test_boltzmann_limits():
    d = np.array([[0.5, 1.0, 2.0]])
    np.testing.assert_allclose(boltzmann_probabilities(d, 0.0), 1 / 3)
    assert boltzmann_probabilities(d, 1e4)[0, 0] == pytest.approx(1.0)


def test_nearest_rules():
    patterns = np.array([[0.0], [1.0], [3.0]])
    q = np.array([[0.9], [2.4], [-5.0]])
    assert list(nearest_pattern(q, patterns, "nearest")) == [1, 2, 0]
    # the previous pattern moved away: the nearest other one
    assert list(nearest_pattern(q, patterns, "nearest-other", current=np.array([1, 2, 0]))) == [0, 1, 1]
    rngs = [np.random.default_rng(s) for s in range(3)]
    counts = np.zeros(3)
    for _ in range(3000):
        counts[nearest_pattern(q[:1], patterns, "boltzmann", rngs[:1], theta=2.0)[0]] += 1
    expected = boltzmann_probabilities(np.abs(q[:1] - patterns.T), 2.0)[0]
    np.testing.assert_allclose(counts / counts.sum(), expected, atol=0.03)
    with pytest.raises(ValueError, match="did you mean 'nearest'"):
        nearest_pattern(q, patterns, "nearst")


def test_strategies():
    patterns = np.array([[0.0], [1.0], [2.0], [3.0]])
    rngs = [np.random.default_rng(0)] * 2
    x_now, idx_now = patterns[[0, 2]], np.array([0, 2])
    x_reg, idx_reg = patterns[[3, 3]], np.array([3, 3])
    query = np.array([[0.2], [0.9]])  # answers: pattern 0 (= current) and pattern 1
    x, idx, used = QueryStrategy(QueryParams("unequal"), patterns, rngs).choose(
        query, x_now, idx_now, x_reg, idx_reg
    )
    assert list(idx) == [3, 1] and list(used) == [False, True]
    far = QueryStrategy(QueryParams("far", rho=1.5), patterns, rngs)
    assert list(far.choose(query, x_now, idx_now, x_reg, idx_reg)[1]) == [3, 3]  # |1 - 2| = 1 < 1.5
    lim = QueryStrategy(QueryParams("farlimit", rho=0.5, limit=2), patterns, rngs)
    runs = [lim.choose(query, x_now, idx_now, x_reg, idx_reg)[2][1] for _ in range(4)]
    assert runs == [True, True, False, True]  # at most 2 queried in a row
    cont = QueryStrategy(QueryParams("middle", alpha=0.25, continuous=True), patterns, rngs)
    x, idx, _ = cont.choose(query, x_now, idx_now, x_reg, idx_reg)
    np.testing.assert_allclose(x, 0.25 * query + 0.75 * x_reg)
    assert list(idx) == [-1, -1]
    with pytest.raises(ValueError, match="only for a fixed dataset"):
        QueryParams("unequal", continuous=True)


@pytest.mark.parametrize("theta", [0.0, 1.0, 60.0])  # 60: probabilities that underflow to 0
def test_choice_rows_is_generator_choice_bit_for_bit(theta):
    draw = np.random.default_rng(7)
    for _ in range(200):
        N = int(draw.integers(2, 17))
        p = boltzmann_probabilities(np.abs(draw.normal(size=(3, N))), theta)
        seeds = draw.integers(0, 2**32, 3)
        a, b = ([np.random.default_rng(s) for s in seeds] for _ in range(2))
        one = np.array([rng.choice(N, p=p[r]) for r, rng in enumerate(a)])
        assert np.array_equal(choice_rows(p, np.array([rng.random() for rng in b])), one)
        many = np.stack([rng.choice(N, 9, p=p[r]) for r, rng in enumerate(a)])
        assert np.array_equal(choice_rows(p, np.stack([rng.random(9) for rng in b])), many)
        assert all(x.random() == y.random() for x, y in zip(a, b, strict=True))  # streams in step
