"""The shift calculation (§4.2, §4.3.1, §4.5.1): eq. 4.12, eq. 4.27 and its clipping, the divergence
guard, gamma = 1, the penalty variant eq. 4.6 and finite shifts on a near-singular model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from worldmodels import LearnParams, Network, NetworkSpec, shift

LINE = NetworkSpec(sizes=(1, 1), activations=("linear",), bias=(True,))  # psi(x) = alpha x + beta (4.8)


def _line(alpha: float, beta: float) -> Network:
    return Network.from_weights(LINE, [np.array([[[alpha], [beta]]])])


def _iterates(net, x, y, params, n):
    """v after max_iter = 1 .. n (the loop is deterministic, so these are its iterates)."""
    vs = [np.zeros(1)]
    for m in range(1, n + 1):
        p = LearnParams(**{**params.__dict__, "max_iter": m})
        vs.append(shift(net, np.array([[x]]), np.array([[y]]), p).v[0])
    return np.array(vs)[:, 0]


@settings(max_examples=60, deadline=None)
@given(
    a=st.floats(-2, 2),
    d_a=st.floats(-1, 1),
    d_b=st.floats(-1, 1),
    x=st.floats(-1.5, 1.5),
    xi=st.floats(-1, 1),
    gamma=st.floats(0.05, 0.95),
)
def test_linear_shift_matches_eq_4_12(a, d_a, d_b, x, xi, gamma):
    """For psi = (a + d_a) x + (b + d_b) and y = a x + b + xi, eq. 4.12 gives the smallest shift that
    meets eq. 4.7: v* = (1 - sqrt(gamma)) (xi - d_a x - d_b) / (a + d_a).

    While eps alpha^2 < 1 (no step overshoots the full shift) the iterates move monotonically towards the
    full shift and the loop stops at the first one with F(v)/F(0) <= gamma, so v* lies between its last two
    iterates: that is the loop's tolerance. With eps0 = 2 a first step may overshoot the full
    shift; the result still meets eq. 4.7, so v lies on v*'s side of 0, at least as far out as v*."""
    alpha, b = a + d_a, 0.3
    assume(abs(alpha) > 0.1 and abs(xi - d_a * x - d_b) > 1e-3)
    net = _line(alpha, b + d_b)
    y = a * x + b + xi
    v_star = (1 - math.sqrt(gamma)) * (xi - d_a * x - d_b) / alpha
    eps = min(2.0, 0.9 / alpha**2)
    params = LearnParams(shift_method="loop", gamma=gamma, eps0=eps, eps_max=eps, max_iter=1000)
    res = shift(net, np.array([[x]]), np.array([[y]]), params)
    assert not res.hit_max[0] and res.ratio[0] <= gamma
    n = int(res.iterations[0])
    v_prev = _iterates(net, x, y, params, n - 1)[-1] if n > 1 else 0.0
    lo, hi = sorted((v_prev, res.v[0, 0]))
    assert lo - 1e-12 <= v_star <= hi + 1e-12
    default = shift(
        net,
        np.array([[x]]),
        np.array([[y]]),
        LearnParams(shift_method="loop", gamma=gamma, eps0=2.0, max_iter=1000),
    )
    assert default.ratio[0] <= gamma
    assert default.v[0, 0] * np.sign(v_star) >= abs(v_star) * (1 - 1e-9)


def test_small_steps_converge_to_eq_4_12():
    """With the stepwidth clipped small the overshoot vanishes: |v - eq. 4.12| <= the last step."""
    alpha, beta, x, y, gamma = 0.8, 0.1, 0.5, 1.2, 0.5
    eps = 0.01
    params = LearnParams(
        shift_method="loop", gamma=gamma, eps0=eps, eps_min=eps, eps_max=eps, max_iter=10_000
    )
    res = shift(_line(alpha, beta), np.array([[x]]), np.array([[y]]), params)
    v_star = (1 - math.sqrt(gamma)) * (y - alpha * x - beta) / alpha
    last_step = eps * alpha * abs(y - alpha * (x + res.v[0, 0]) - beta) * math.sqrt(gamma) ** -1
    assert abs(res.v[0, 0] - v_star) <= last_step
    assert abs(res.v[0, 0] - v_star) < 0.01 * abs(v_star)


@pytest.mark.parametrize("alpha", [0.02, 0.3, 1.0, 2.0, 5.0])
def test_stepwidth_follows_eq_4_27_within_its_clip(alpha):
    """Recover eps_n = dv_n / delta_n from the iterates of a 1-1 linear model (delta = alpha (y - psi)):
    accepted steps follow eq. 4.27 (with k = -sqrt(F_new/F_old) after an overshoot, alpha = 2) and every
    eps stays in [eps_min, eps_max]."""
    x, y, beta = 0.05, 1.0, 0.0
    params = LearnParams(shift_method="loop", gamma=1e-6, eps0=0.3, max_iter=12)
    vs = _iterates(_line(alpha, beta), x, y, params, 12)
    F = (y - alpha * (x + vs) - beta) ** 2
    assert np.all(np.diff(F) <= 0)  # the guard keeps F non-increasing
    eps_seen = []
    for n in range(len(vs) - 1):
        dv = vs[n + 1] - vs[n]
        if dv != 0:
            eps_seen.append(dv / (alpha * (y - alpha * (x + vs[n]) - beta)))
    eps_seen = np.array(eps_seen)
    assert len(eps_seen) > 0
    assert np.all(eps_seen >= params.eps_min * (1 - 1e-9)) and np.all(eps_seen <= params.eps_max * (1 + 1e-9))
    c = params.eps0 * alpha**2  # eps gain^2 of the first step: it diverges if c > 2
    if c < 2:
        assert eps_seen[0] == pytest.approx(params.eps0, rel=1e-9)
    else:  # rejected, then eps / (1 + sqrt(k)) with k = (1 - c)^2: the step that lands on F = 0
        assert vs[1] == 0.0
        assert eps_seen[0] == pytest.approx(params.eps0 / (1 + abs(1 - c)), rel=1e-9)
    if F[1] < F[0] and F[2] < F[1]:  # two accepted steps in a row: eq. 4.27 between them
        k = F[1] / F[0]
        res0, res1 = y - alpha * (x + vs[0]) - beta, y - alpha * (x + vs[1]) - beta
        if res1 * res0 < 0:  # the step overshot the full shift: oscillation, signed k = -sqrt(k)
            k = -math.sqrt(k)
        want = min(max(0.3 * math.exp(2.0 * (k - 0.9)), 0.005), 2.0)
        assert eps_seen[1] == pytest.approx(want, rel=1e-9)


def test_flat_model_drives_eps_to_eps_max():
    """On a flat model progress is slow (k near 1), so eq. 4.27 raises eps until the clip at 2.0."""
    alpha = 0.01
    vs = _iterates(
        _line(alpha, 0.0), 0.0, 1.0, LearnParams(shift_method="loop", gamma=1e-6, eps0=0.005, max_iter=40), 40
    )
    eps = np.diff(vs) / (alpha * (1.0 - alpha * vs[:-1]))
    assert eps[-1] == pytest.approx(2.0, rel=1e-9) and eps.max() <= 2.0 * (1 + 1e-9)


def test_divergent_steps_are_rejected_and_the_shift_stays_finite():
    """alpha = 10, eps0 = 2: eps alpha^2 = 200 > 2 would diverge; the guard rejects and shrinks eps."""
    net = _line(10.0, 0.0)
    res = shift(
        net,
        np.array([[0.1]]),
        np.array([[2.0]]),
        LearnParams(shift_method="loop", gamma=0.5, eps0=2.0, max_iter=100),
    )
    assert np.isfinite(res.v).all() and res.ratio[0] <= 0.5 and not res.hit_max[0]
    vs = _iterates(
        net, 0.1, 2.0, LearnParams(shift_method="loop", gamma=0.5, eps0=2.0), int(res.iterations[0])
    )
    assert vs[1] == 0.0  # the first, divergent step was rejected: v unchanged


def test_near_singular_model_gives_finite_shifts():
    """A 2x2 linear model of rank ~1 (det 1e-12) and a target off its range: F cannot reach gamma F(0),
    the loop runs to max_iter, and v stays finite and F never grows."""
    spec = NetworkSpec(sizes=(2, 2), activations=("linear",), bias=(False,))
    W = np.array([[[1.0, 1.0], [1.0, 1.0 + 1e-12]]])
    net = Network.from_weights(spec, [W])
    x, y = np.array([[0.3, -0.2]]), np.array([[1.0, -1.0]])
    res = shift(net, x, y, LearnParams(shift_method="loop", gamma=0.1))
    assert res.hit_max[0] and res.iterations[0] == 100
    assert np.isfinite(res.v).all() and np.abs(res.v).max() < 10
    assert 0.1 < res.ratio[0] <= 1.0


def test_gamma_one_gives_no_shift():
    """Chosen reading: eq. 4.7 is tested before the first step, so gamma = 1 gives v = 0 (eq. 4.12)."""
    net = _line(0.5, 0.0)
    res = shift(net, np.array([[0.3]]), np.array([[1.0]]), LearnParams(shift_method="loop", gamma=1.0))
    assert res.v[0, 0] == 0.0 and res.iterations[0] == 0 and res.ratio[0] == 1.0


def test_zero_error_gives_no_shift():
    net = _line(0.5, 0.25)  # psi(0.5) = 0.5 exactly
    res = shift(net, np.array([[0.5]]), np.array([[0.5]]), LearnParams(shift_method="loop"))
    assert res.v[0, 0] == 0.0 and res.iterations[0] == 0 and res.ratio[0] == 0.0


@pytest.mark.parametrize("lam", [0.0, 0.25, 1.0])
def test_penalty_variant_shrinks_the_full_shift(lam):
    """eq. 4.6: for a linear model F_lambda is minimal at the full shift times alpha^2/(alpha^2+lambda)."""
    alpha, beta, x, y = 0.9, 0.1, 0.3, 1.0
    res = shift(
        _line(alpha, beta),
        np.array([[x]]),
        np.array([[y]]),
        LearnParams(shift_method="loop", penalty_lambda=lam, max_iter=1000),
    )
    full = (y - alpha * x - beta) / alpha
    assert res.v[0, 0] == pytest.approx(full * alpha**2 / (alpha**2 + lam), rel=1e-3)
    assert not res.hit_max[0]


def test_shift_does_not_change_the_weights_and_is_per_replica():
    spec = NetworkSpec(sizes=(3, 5, 2), activations=("tanh", "tanh"), bias=(True, True))
    rngs = [np.random.default_rng(s) for s in range(4)]
    net = Network.init(spec, rngs, init=0.5)
    W = net.W.copy()
    x = np.random.default_rng(9).uniform(-1, 1, (4, 3))
    y = np.random.default_rng(8).uniform(-0.9, 0.9, (4, 2))
    res = shift(net, x, y, LearnParams(shift_method="loop"))
    assert np.array_equal(net.W, W)
    alone = shift(net.replica(2), x[2:3], y[2:3], LearnParams(shift_method="loop"))
    assert np.array_equal(alone.v[0], res.v[2]) and alone.iterations[0] == res.iterations[2]
    assert np.array_equal(res.shift_norm, np.linalg.norm(res.v, axis=-1)) and (res.shift_norm > 0).all()


def test_mirror_oscillation_is_broken():
    """eps gain^2 = 2 exactly maps v to the mirror point (F unchanged up to rounding): such a step is not
    a decrease, so it is rejected and the next, smaller step meets eq. 4.7 (found by hypothesis)."""
    res = shift(
        _line(1.0, 0.3),
        np.array([[0.0]]),
        np.array([[1.3]]),
        LearnParams(shift_method="loop", eps0=2.0, max_iter=1000),
    )
    assert res.ratio[0] <= 0.5 and res.iterations[0] <= 3 and not res.hit_max[0]
