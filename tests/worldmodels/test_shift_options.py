"""The shift options (docs/interpretation/worldmodels.md, "Faster shifts"): ``shift_method="linesearch"``
is exact on linear models (eq. 4.12 in one step, F(v) = gamma F(0)), meets eq. 4.7 or reports hit_max on
non-linear ones; ``shift_early_stop`` ends unreachable shifts sooner and reports them as hit_max; bad
values are refused by name; the default is the thesis's loop."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from worldmodels import LearnParams, Network, NetworkSpec, make_learner, shift
from worldmodels.kernels import LS_MARGIN
from worldmodels.params import (
    N_PARAMS_V1,
    P_EARLY_STOP,
    P_EPS_LAST,
    P_SHIFT_METHOD,
    RULE_SHIFT_DEFAULTS,
)

LINE = NetworkSpec(sizes=(1, 1), activations=("linear",), bias=(True,))
SQUARE = NetworkSpec(sizes=(2, 2), activations=("linear",), bias=(False,))
LS = LearnParams(shift_method="linesearch")


@settings(max_examples=60, deadline=None)
@given(
    a=st.floats(0.7, 2.0),
    sign=st.sampled_from([-1.0, 1.0]),
    beta=st.floats(-1, 1),
    x=st.floats(-1.5, 1.5),
    y=st.floats(-1, 1),
    gamma=st.floats(0.05, 0.95),
)
def test_linesearch_is_eq_4_12_in_one_step(a, sign, beta, x, y, gamma):
    """1-1 linear model psi = alpha x + beta: v = (1 - sqrt(gamma)) (y - psi(x)) / alpha (eq. 4.12), up to
    the margin LS_MARGIN of the aimed ratio. With |alpha| >= 0.7 the step (1 - sqrt(gamma)) / alpha^2
    lies inside eq. 4.27's clip [0.005, 2]."""
    alpha = sign * a
    net = Network.from_weights(LINE, [np.array([[[alpha], [beta]]])])
    e = y - (alpha * x + beta)
    if abs(e) < 1e-6:
        return
    res = shift(net, np.array([[x]]), np.array([[y]]), LearnParams(gamma=gamma, shift_method="linesearch"))
    v412 = (1 - np.sqrt(gamma)) * e / alpha
    assert res.iterations[0] == 1, res.iterations
    assert res.ratio[0] == pytest.approx(gamma * (1 - LS_MARGIN), rel=1e-9)
    # F = gamma (1 - m) F0 exactly means v = (1 - sqrt(gamma (1 - m))) e / alpha
    assert res.v[0, 0] == pytest.approx(
        (1 - np.sqrt(gamma * (1 - LS_MARGIN))) * e / alpha, rel=1e-9, abs=1e-15
    )
    assert abs(res.v[0, 0] - v412) <= LS_MARGIN * abs(e / alpha)  # within 1e-6 of the full shift


def test_linesearch_on_2x2_models_reaches_gamma_in_fewer_iterations():
    """Random 2x2 linear models: every shift meets eq. 4.7 or is reported as hit_max; nearly all that
    reach gamma end at F/F(0) = gamma (1 - LS_MARGIN) (the others took a step clipped up to eps_min, which
    overshoots), unlike the loop, and the mean iteration count is below the loop's."""
    R = 400
    rng = np.random.default_rng(0)
    net = Network.init(SQUARE, [np.random.default_rng(s) for s in range(R)], init=1.0)
    x, t = rng.uniform(-1, 1, (R, 2)), rng.uniform(-1, 1, (R, 2))
    loop, ls = shift(net, x, t, LearnParams(shift_method="loop")), shift(net, x, t, LS)
    met = ~ls.hit_max
    assert met.mean() > 0.95
    assert np.all(ls.ratio[met] <= 0.5)
    assert np.mean(np.abs(ls.ratio[met] / (0.5 * (1 - LS_MARGIN)) - 1) < 1e-8) > 0.98
    assert np.all(ls.ratio[~met] > 0.5)
    assert ls.iterations.mean() < 0.8 * loop.iterations.mean(), (ls.iterations.mean(), loop.iterations.mean())
    assert (loop.ratio < 0.4).mean() > 0.1  # the loop overshoots the partial shift often; linesearch never


@pytest.mark.parametrize("rule", ["backmodelgiant", "backmodel", "backmodel-fullbp"])
def test_linesearch_learning_is_deterministic_and_batch_invariant(rule):
    spec = NetworkSpec(sizes=(3, 4, 2), activations=("tanh", "linear"), bias=(True, True))
    rng = np.random.default_rng(3)
    X, T = rng.uniform(-1, 1, (40, 6, 3)), rng.uniform(-1, 1, (40, 6, 2))
    params = LearnParams(shift_method="linesearch", flat_spot=0.05)

    def run(R):
        net = Network.init(spec, [np.random.default_rng(s) for s in range(R)], init=0.3)
        info = make_learner(rule, net, params).learn_sequence(X[:, :R], T[:, :R])
        return net.W, info

    W6, info6 = run(6)
    W6b, info6b = run(6)
    W1, info1 = run(1)
    np.testing.assert_array_equal(W6, W6b)
    np.testing.assert_array_equal(info6.v, info6b.v)
    np.testing.assert_array_equal(W6[:1], W1)
    np.testing.assert_array_equal(info6.iterations[:, :1], info1.iterations)
    assert np.all(np.isfinite(W6))


def test_linesearch_meets_eq_4_7_or_reports_hit_on_tanh_networks():
    spec = NetworkSpec(sizes=(4, 6, 1), activations=("tanh", "tanh"), bias=(True, True))
    R = 300
    rng = np.random.default_rng(1)
    net = Network.init(spec, [np.random.default_rng(s) for s in range(R)], init=0.5)
    x, t = rng.uniform(-1, 1, (R, 4)), rng.uniform(-0.9, 0.9, (R, 1))
    res = shift(net, x, t, LearnParams(shift_method="linesearch", flat_spot=0.05))
    assert np.all(res.ratio[~res.hit_max] <= 0.5)
    assert np.all(res.ratio <= 1.0)
    loop = shift(net, x, t, LearnParams(shift_method="loop", flat_spot=0.05))
    assert res.iterations.mean() < loop.iterations.mean()


@pytest.mark.parametrize("method", ["loop", "linesearch"])
def test_early_stop_ends_unreachable_shifts_sooner(method):
    """A tanh output cannot reach the target 3: F(v) >= (3 - 1)^2 > gamma F(0) for every v. The loop
    runs to max_iter; with shift_early_stop the shift ends sooner, is reported as hit_max, and its F is
    no larger than F(0)."""
    spec = NetworkSpec(sizes=(2, 1), activations=("tanh",), bias=(True,))
    R = 20
    net = Network.init(spec, [np.random.default_rng(s) for s in range(R)], init=1.0)
    x, t = np.random.default_rng(2).uniform(-1, 1, (R, 2)), np.full((R, 1), 3.0)
    full = shift(net, x, t, LearnParams(shift_method=method, gamma=0.2))
    early = shift(net, x, t, LearnParams(shift_method=method, gamma=0.2, shift_early_stop=True))
    assert np.all(full.hit_max) and np.all(early.hit_max)
    assert np.all(full.iterations == 100)
    assert early.iterations.mean() < 50, early.iterations
    assert np.all(early.ratio <= 1.0) and np.all(early.ratio >= full.ratio - 1e-12)


def test_early_stop_leaves_reachable_linear_shifts_alone():
    R = 200
    rng = np.random.default_rng(4)
    net = Network.init(SQUARE, [np.random.default_rng(s) for s in range(R)], init=1.0)
    x, t = rng.uniform(-1, 1, (R, 2)), rng.uniform(-1, 1, (R, 2))
    full, early = (
        shift(net, x, t, LS),
        shift(net, x, t, LearnParams(shift_method="linesearch", shift_early_stop=True)),
    )
    reached = ~full.hit_max & (full.iterations < 10)
    np.testing.assert_array_equal(full.v[reached], early.v[reached])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"shift_method": "linsearch"}, "unknown shift_method 'linsearch' (did you mean 'linesearch'?)"),
        (
            {"shift_method": "linesearch", "penalty_lambda": 0.1},
            "shift_method 'linesearch' stops by eq. 4.7; penalty_lambda must be None, got 0.1",
        ),
        ({"shift_early_stop": "yes"}, "shift_early_stop must be True, False or None, got 'yes'"),
        ({"shift_warm_start": "yes"}, "shift_warm_start must be True or False, got 'yes'"),
        ({"shift_method": "autp"}, "unknown shift_method 'autp' (did you mean 'auto'?)"),
    ],
)
def test_bad_shift_options(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        LearnParams(**kwargs)


def test_state_dict_from_before_the_shift_options_loads_with_the_loop():
    net = Network.init(SQUARE, [np.random.default_rng(0)], init=0.5)
    learner = make_learner("backmodelgiant", net, LearnParams(shift_method="loop"))
    state = learner.state_dict()
    state["params"] = state["params"][:, :N_PARAMS_V1]
    other = make_learner("backmodelgiant", Network.init(SQUARE, [np.random.default_rng(1)], init=0.5))
    other.load_state_dict(state)
    np.testing.assert_array_equal(other.kernel_args().params, learner.kernel_args().params)


@pytest.mark.parametrize(
    ("rule", "scheme"),
    [
        ("backprop", ("loop", False)),
        ("backmodelgiant", ("loop", True)),
        ("backmodel", ("loop", False)),
        ("backmodel-nobp", ("loop", False)),
        ("backmodel-fullbp", ("loop", False)),
        ("backmodelsim", ("loop", False)),
    ],
)
def test_auto_resolves_to_the_rule_default_and_explicit_loop_is_the_thesis(rule, scheme):
    """shift_method "auto" (the default) is the rule's scheme of RULE_SHIFT_DEFAULTS; an explicit
    shift_method with shift_early_stop unset never adds the early stop; penalty_lambda gives the loop."""
    auto = LearnParams().for_rule(rule)
    assert (auto.shift_method, auto.shift_early_stop) == scheme
    assert (auto.shift_method, auto.shift_early_stop) == RULE_SHIFT_DEFAULTS.get(rule, ("loop", False))
    loop = LearnParams(shift_method="loop").for_rule(rule)
    assert (loop.shift_method, loop.shift_early_stop) == ("loop", False)
    pen = LearnParams(penalty_lambda=0.1).for_rule(rule)
    assert (pen.shift_method, pen.shift_early_stop) == ("loop", False)
    forced = LearnParams(shift_early_stop=False).for_rule(rule)
    assert (forced.shift_method, forced.shift_early_stop) == (scheme[0], False)


def test_learner_packs_the_resolved_scheme_and_keeps_the_given_params():
    net = Network.init(SQUARE, [np.random.default_rng(0)], init=0.5)
    learner = make_learner("backmodelgiant", net, LearnParams(shift_method="auto"))
    prm = learner.kernel_args().params
    assert prm[0, P_SHIFT_METHOD] == 0.0 and prm[0, P_EARLY_STOP] == 1.0
    assert learner.params.shift_method == "auto"  # dataclasses.replace(learner.params, ...) stays meaningful
    with pytest.raises(ValueError, match=re.escape("shift_method 'auto' must be resolved for a rule first")):
        LearnParams().pack(1)


def test_forward_passes_count_the_computed_iterations_only():
    """Learner.forward_passes() sums the feed-forward passes of the shift loops: equal to the counted
    iterations while no shift gets stuck at eps_min, fewer once iterations are counted but skipped."""
    spec = NetworkSpec(sizes=(2, 1), activations=("tanh",), bias=(True,))
    R = 20
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (5, R, 2))
    reach = make_learner("backmodelgiant", _tanh_net(spec, R), LearnParams(shift_method="loop"))
    info = reach.learn_sequence(x, np.full((5, R, 1), 0.3))
    np.testing.assert_array_equal(reach.forward_passes(), info.iterations.sum(axis=0))
    # an unreachable target 3: the loop's steps get rejected down to eps_min and are then skipped
    stuck = make_learner("backmodelgiant", _tanh_net(spec, R), LearnParams(shift_method="loop", eps0=2.0))
    info = stuck.learn_sequence(x, np.full((5, R, 1), 3.0))
    passes, counted = stuck.forward_passes(), info.iterations.sum(axis=0)
    assert np.all(passes <= counted) and np.all(passes > 0)
    assert np.any(passes < counted), (passes, counted)


def _tanh_net(spec: NetworkSpec, R: int) -> Network:
    return Network.init(spec, [np.random.default_rng(s) for s in range(R)], init=1.0)


def test_warm_start_begins_where_the_last_successful_shift_ended():
    """shift_warm_start: the second shift starts at the stepwidth the first ended with (stored in the
    replica's P_EPS_LAST column of its sub-network), not at eps0; a shift that hit max_iter stores
    nothing; the state is per replica (batch-invariant) and saved with the learner."""
    R = 8
    rng = np.random.default_rng(5)
    x, t = rng.uniform(-1, 1, (2, R, 2)), rng.uniform(-1, 1, (2, R, 2))
    warm = LearnParams(shift_method="loop", shift_warm_start=True, eta=0.0)
    nets = [Network.init(SQUARE, [np.random.default_rng(s) for s in range(R)], init=1.0) for _ in range(2)]
    learner = make_learner("backmodelgiant", nets[0], warm)
    first = learner.learn(x[0], t[0])
    eps_last = learner.kernel_args().params[:, P_EPS_LAST].copy()  # 2x2: one sub-network, ending at layer 1
    stored = ~first.hit_max & (first.iterations > 0)
    assert np.all(eps_last[stored] > 0) and np.all(eps_last[~stored & (first.iterations > 0)] == 0)
    assert np.any(eps_last[stored] != 0.5)
    second = learner.learn(x[1], t[1])
    # the same second shift from eps_last by hand: eps0 set per replica, no warm start, weights unchanged
    eps0 = np.where(eps_last > 0, eps_last, 0.5)
    by_hand = make_learner("backmodelgiant", nets[1], LearnParams(shift_method="loop", eps0=eps0, eta=0.0))
    by_hand.learn(x[0], t[0])
    again = by_hand.learn(x[1], t[1])
    np.testing.assert_array_equal(second.v, again.v)
    np.testing.assert_array_equal(second.iterations, again.iterations)
    alone_net = Network.init(SQUARE, [np.random.default_rng(3)], init=1.0)  # replica 3 alone
    alone = make_learner("backmodelgiant", alone_net, warm)
    alone.learn(x[0, 3:4], t[0, 3:4])
    np.testing.assert_array_equal(alone.learn(x[1, 3:4], t[1, 3:4]).v, second.v[3:4])
