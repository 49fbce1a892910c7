"""Networks: initialisation (§4.6.2), determinism, layouts, forward pass against plain numpy."""

from __future__ import annotations

import numpy as np
import wm_reference as ref

from worldmodels import Network, NetworkSpec

SPEC = NetworkSpec(sizes=(4, 6, 1), activations=("tanh", "sigmoid"), bias=(True, False), bias_value=0.05)


def test_init_is_uniform_with_a_minimal_absolute_weight():
    net = Network.init(SPEC, [np.random.default_rng(s) for s in range(200)], init=0.01)
    a = np.abs(net.W)
    assert net.W.shape == (200, SPEC.n_weights) == (200, 5 * 6 + 6 * 1)
    assert a.min() >= 1e-4 and a.max() <= 0.01
    assert 0.45 < (net.W > 0).mean() < 0.55  # symmetric
    lifted = np.isclose(a, 1e-4)
    assert 0.001 < lifted.mean() < 0.03  # about P(|u| < 1e-4) = 1e-4 / 0.01 of the weights


def test_same_seed_same_weights_and_replicas_do_not_depend_on_r():
    a = Network.init(SPEC, [np.random.default_rng(s) for s in (7, 8, 9)], init=0.5)
    b = Network.init(SPEC, [np.random.default_rng(s) for s in (7, 8, 9)], init=0.5)
    c = Network.init(SPEC, [np.random.default_rng(8)], init=0.5)
    assert np.array_equal(a.W, b.W) and np.array_equal(a.W[1], c.W[0])


def test_weights_views_round_trip():
    net = Network.init(SPEC, [np.random.default_rng(s) for s in range(3)], init=0.5)
    views = net.weights()
    assert [v.shape for v in views] == [(3, 5, 6), (3, 6, 1)]
    again = Network.from_weights(SPEC, views)
    assert np.array_equal(again.W, net.W)
    views[1][0, 2, 0] = 42.0  # views write through
    assert 42.0 in net.W[0]


def test_forward_matches_numpy():
    net = Network.init(SPEC, [np.random.default_rng(s) for s in range(3)], init=0.9)
    x = np.random.default_rng(1).uniform(-1, 1, (3, 4))
    y = net.forward(x)
    want = np.stack([ref.forward_from(SPEC, net.W[r], x[r]) for r in range(3)])
    np.testing.assert_allclose(y, want, rtol=1e-13)
    assert net.jacobian(x).shape == (3, 1, 4)


def test_linear_2x2_jacobian_is_the_weight_matrix():
    spec = NetworkSpec(sizes=(2, 2), activations=("linear",), bias=(False,))
    W = np.array([[[1.0, 2.0], [3.0, 4.0]]])
    net = Network.from_weights(spec, [W])
    J = net.jacobian(np.zeros((1, 2)))
    assert np.array_equal(J[0], W[0].T)  # J[j, i] = w_ij: det(J) = det(W)
