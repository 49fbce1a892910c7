"""The learners: determinism, replica independence, learn_sequence == repeated learn, the active mask,
gamma = 1, momentum / decay / damping, state_dict, and that backward modelling learns 4-parity."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from worldmodels import RULES, LearnParams, Network, NetworkSpec, make_learner

SPEC = NetworkSpec(sizes=(3, 4, 2), activations=("tanh", "tanh"), bias=(True, True))
LINEAR = NetworkSpec(sizes=(2, 2), activations=("linear",), bias=(False,))


def _net(spec=SPEC, seeds=range(5), init=0.3):
    return Network.init(spec, [np.random.default_rng(s) for s in seeds], init=init)


def _stream(spec, S, R, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (S, R, spec.n_in)), rng.uniform(-0.9, 0.9, (S, R, spec.n_out))


def _assert_same(a, b):
    for name, x, y in zip(a._fields, a, b, strict=True):
        assert np.array_equal(x, y, equal_nan=True), name


@pytest.mark.parametrize("rule", RULES)
def test_replica_in_batch_is_bit_identical_to_it_alone(rule):
    """Replica 2 of a batch of 5 with per-replica learning rates vs the same replica with R = 1."""
    etas = np.array([0.05, 0.1, 0.2, 0.3, 0.4])
    net = _net()
    alone = net.replica(2)
    X, T = _stream(SPEC, 30, 5)
    batch = make_learner(rule, net, LearnParams(eta=etas, flat_spot=0.05)).learn_sequence(X, T)
    single = make_learner(rule, alone, LearnParams(eta=0.2, flat_spot=0.05)).learn_sequence(
        X[:, 2:3], T[:, 2:3]
    )
    assert np.array_equal(net.W[2], alone.W[0])
    for got, want in zip(single, batch, strict=True):
        assert np.array_equal(got[:, 0], want[:, 2])


@pytest.mark.parametrize("rule", RULES)
def test_learn_sequence_equals_repeated_learn(rule):
    X, T = _stream(SPEC, 12, 5)
    a, b = _net(), _net()
    la, lb = make_learner(rule, a, LearnParams(momentum=0.0)), make_learner(rule, b, LearnParams())
    seq = la.learn_sequence(X, T)
    steps = [lb.learn(X[s], T[s]) for s in range(12)]
    assert np.array_equal(a.W, b.W)
    for k, name in enumerate(seq._fields):
        assert np.array_equal(seq[k], np.stack([st[k] for st in steps]), equal_nan=True), name


def test_same_seed_same_trace():
    X, T = _stream(SPEC, 20, 5)
    runs = []
    for _ in range(2):
        net = _net()
        info = make_learner("backmodel-fullbp", net, LearnParams()).learn_sequence(X, T)
        runs.append((net.W, info))
    assert np.array_equal(runs[0][0], runs[1][0])
    _assert_same(runs[0][1], runs[1][1])


@pytest.mark.parametrize("rule", RULES)
def test_inactive_replicas_are_untouched(rule):
    net = _net()
    W, active = net.W.copy(), np.array([True, False, True, False, True])
    X, T = _stream(SPEC, 5, 5)
    info = make_learner(rule, net, LearnParams()).learn_sequence(X, T, active)
    assert np.array_equal(net.W[~active], W[~active]) and not np.array_equal(net.W[active], W[active])
    assert np.isnan(info.error[:, ~active]).all() and np.isfinite(info.error[:, active]).all()
    assert (info.iterations[:, ~active] == 0).all() and (info.v[:, ~active] == 0).all()


def test_backmodelgiant_with_gamma_one_is_two_backprop_steps():
    """v = 0 for gamma = 1 (chosen reading), so Alg. 3 is BACKPROP twice on the same pattern."""
    X, T = _stream(SPEC, 10, 5)
    giant, bp = _net(), _net()
    info = make_learner("backmodelgiant", giant, LearnParams(gamma=1.0)).learn_sequence(X, T)
    twice = np.repeat(X, 2, axis=0), np.repeat(T, 2, axis=0)
    make_learner("backprop", bp, LearnParams()).learn_sequence(*twice)
    assert np.array_equal(giant.W, bp.W)
    assert (info.iterations == 0).all() and (info.v == 0).all()


def test_backmodel_family_with_gamma_one_does_not_shift():
    X, T = _stream(SPEC, 10, 5)
    for rule in ("backmodel", "backmodel-nobp", "backmodel-fullbp"):
        info = make_learner(rule, _net(), LearnParams(gamma=1.0)).learn_sequence(X, T)
        assert (info.iterations == 0).all() and (info.v == 0).all(), rule


def test_fullbp_equals_giant_without_hidden_layers():
    """With one layer of connections Alg. 4 has one sub-network: BACKMODELFULLBP is BACKMODELGIANT
    (which is why the learner then runs the BACKMODELGIANT path; here the layer-wise path is forced)."""
    X, T = _stream(LINEAR, 50, 5)
    a, b = _net(LINEAR), _net(LINEAR)
    loop = LearnParams(shift_method="loop")  # the same scheme for both (their defaults differ)
    layerwise = make_learner("backmodel-fullbp", a, loop)
    layerwise._code = RULES.index("backmodel-fullbp")
    info_a = layerwise.learn_sequence(X, T)
    info_b = make_learner("backmodelgiant", b, loop).learn_sequence(X, T)
    assert np.array_equal(a.W, b.W)
    _assert_same(info_a, info_b)


def test_momentum_follows_eq_3_7():
    """dw(t+1) = eta (1 - alpha) a delta + alpha dw(t) on a 1-1 linear model without bias."""
    spec = NetworkSpec(sizes=(1, 1), activations=("linear",), bias=(False,))
    net = Network.from_weights(spec, [np.array([[[0.5]]])])
    eta, alpha = 0.1, 0.8
    learner = make_learner("backprop", net, LearnParams(eta=eta, momentum=alpha))
    w, dw = 0.5, 0.0
    for x, y in [(1.0, 2.0), (0.5, -1.0), (-1.0, 0.3)]:
        learner.learn(np.array([[x]]), np.array([[y]]))
        dw = eta * (1 - alpha) * x * (y - w * x) + alpha * dw
        w += dw
        assert net.W[0, 0] == pytest.approx(w, rel=1e-12)


def test_weight_decay_and_damping():
    """eq. 3.9 (dw = eta a delta - d w per update) and §6.2.1 (w *= 1 - damping once per step)."""
    spec = NetworkSpec(sizes=(1, 1), activations=("linear",), bias=(False,))
    for kind in ("weight_decay", "damping"):
        net = Network.from_weights(spec, [np.array([[[0.5]]])])
        make_learner("backprop", net, LearnParams(eta=0.1, **{kind: 0.01})).learn(
            np.array([[1.0]]), np.array([[1.5]])
        )
        step = 0.1 * 1.0 * (1.5 - 0.5)
        want = 0.5 + step - 0.01 * 0.5 if kind == "weight_decay" else (0.5 + step) * 0.99
        assert net.W[0, 0] == pytest.approx(want, rel=1e-12), kind


@pytest.mark.parametrize("rule", RULES)
def test_state_dict_round_trip_resumes_exactly(rule):
    X, T = _stream(SPEC, 20, 5)
    net = _net()
    learner = make_learner(rule, net, LearnParams(momentum=0.0 if rule == "backmodelsim" else 0.5))
    learner.learn_sequence(X[:10], T[:10])
    state = learner.state_dict()
    assert all(isinstance(v, (np.ndarray, str, float)) for v in state.values())
    rest = learner.learn_sequence(X[10:], T[10:])
    other = make_learner(rule, _net(seeds=range(10, 15)), learner.params)
    other.load_state_dict(state)
    again = other.learn_sequence(X[10:], T[10:])
    assert np.array_equal(other.net.W, net.W)
    _assert_same(rest, again)


def test_shift_info_is_reported():
    X, T = _stream(SPEC, 20, 5)
    info = make_learner("backmodelgiant", _net(init=0.05), LearnParams(max_iter=5)).learn_sequence(X, T)
    assert info.v.shape == (20, 5, 3) and info.iterations.shape == (20, 5) and info.hit_max.dtype == bool
    assert (info.iterations <= 5).all() and info.hit_max.any()
    assert np.array_equal(info.shift_norm, np.linalg.norm(info.v, axis=-1))


def _parity_epochs(rule, eta, init, epochs, seeds):
    X = np.array(list(itertools.product([-1.0, 1.0], repeat=4)))
    Y = np.where((X > 0).sum(1) % 2 == 1, 0.9, -0.9)[:, None]
    spec = NetworkSpec(sizes=(4, 6, 1), activations=("tanh", "tanh"), bias=(True, True))
    net = Network.init(spec, [np.random.default_rng(s) for s in seeds], init=init)
    R = len(seeds)
    learner = make_learner(rule, net, LearnParams(eta=eta, flat_spot=0.05))
    Xs = np.broadcast_to(X[:, None], (16, R, 4))
    Ys = np.broadcast_to(Y[:, None], (16, R, 1))
    for _ in range(epochs):  # ordered pattern presentation (§4.6.2)
        learner.learn_sequence(Xs, Ys)
    out = np.stack([net.forward(np.broadcast_to(x, (R, 4)))[:, 0] for x in X], axis=1)
    return np.all(np.abs(out - Y[:, 0]) < 0.4, axis=1)  # classified within the tolerated error 0.4


def test_backward_modelling_solves_4_parity_from_small_weights_where_backprop_does_not():
    """§4.6.2 / Fig. 4.15: init 0.01, eta 0.2, ordered presentation, 300 epochs, 8 seeds: BACKPROP solves
    none (the symmetric patterns cancel), BACKMODELFULLBP most (measured 7 of 8)."""
    seeds = range(8)
    solved = {
        rule: _parity_epochs(rule, 0.2, 0.01, 300, seeds).mean() for rule in ("backprop", "backmodel-fullbp")
    }
    assert solved["backprop"] == 0.0
    assert solved["backmodel-fullbp"] >= 0.75


@pytest.mark.parametrize("spec", [SPEC, LINEAR])
def test_backmodel_query_learns_as_backprop_and_shifts_as_backmodel(spec):
    """backmodel-query (issue 20): its weights follow BACKPROP on the same stream bit for bit, and the
    shift it reports at every step is BACKMODEL's shift for the weights before that step."""
    X, T = _stream(spec, 15, 5)
    query, bp = _net(spec), _net(spec)
    lq = make_learner("backmodel-query", query, LearnParams())
    lb = make_learner("backprop", bp, LearnParams())
    for s in range(15):
        probe = Network(spec, query.W.copy())
        want = make_learner("backmodel", probe, LearnParams()).learn(X[s], T[s])
        got = lq.learn(X[s], T[s])
        lb.learn(X[s], T[s])
        assert np.array_equal(query.W, bp.W)
        _assert_same(got, want)
    assert np.abs(got.v).max() > 0  # it did shift
