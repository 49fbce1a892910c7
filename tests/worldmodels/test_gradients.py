"""Every rule's weight change and shift against finite differences of the thesis's objectives.

Each rule is rebuilt from its definition with central finite differences (wm_reference.py) and one
shift iteration (max_iter = 1, a small eps0 so the step is accepted), then compared with the numba
kernels. Tolerance: rtol 1e-6, atol 1e-9 (the finite-difference error is ~1e-11 here).
"""

from __future__ import annotations

import numpy as np
import pytest
import wm_reference as ref

from worldmodels import LearnParams, Network, NetworkSpec, make_learner, shift

RTOL, ATOL = 1e-6, 1e-9
SPECS = {
    "3-4-2 tanh/sigmoid": NetworkSpec(
        sizes=(3, 4, 2), activations=("tanh", "sigmoid"), bias=(True, False), bias_value=0.5
    ),
    "2-3-3-1 tanh": NetworkSpec(
        sizes=(2, 3, 3, 1), activations=("tanh", "tanh", "linear"), bias=(True, True, True), bias_value=1.0
    ),
    "2x2 linear": NetworkSpec(sizes=(2, 2), activations=("linear",), bias=(False,)),
}
ETA, EPS0 = 0.3, 0.05
ONE_STEP = LearnParams(eta=ETA, gamma=0.01, max_iter=1, eps0=EPS0, flat_spot=0.0, shift_method="loop")


def _case(name: str, seed: int = 3):
    spec = SPECS[name]
    rng = np.random.default_rng(seed)
    net = Network.init(spec, [rng], init=0.8)
    x = rng.uniform(-1, 1, spec.n_in)
    y = rng.uniform(-0.8, 0.8, spec.n_out)
    return spec, net.W[0].copy(), x, y


def _sq_error(spec, w, x, y) -> float:
    return ref.sq(y - ref.forward_from(spec, w, x))


def _bp(spec, w, x, y, eta=ETA, mask=None):
    """One BACKPROP step: w - eta/2 grad_w E (the factor 2 moves into eta, eq. 3.5)."""
    return w - eta / 2 * ref.fd_grad(lambda q: _sq_error(spec, q, x, y), w, mask)


def _input_shift(spec, w, x, y):
    """One shift step at v = 0: v = -eps0/2 grad_v F(v) (eq. 4.4, 4.5)."""
    return -EPS0 / 2 * ref.fd_grad(lambda v: _sq_error(spec, w, x + v, y), np.zeros_like(x))


def _learn(rule: str, spec, w, x, y, params=ONE_STEP):
    net = ref.single(spec, w)
    info = make_learner(rule, net, params).learn(x[None], y[None])
    return net.W[0], info


@pytest.mark.parametrize("name", list(SPECS))
def test_network_gradient_is_the_finite_difference_gradient(name):
    """Network.gradient: dE/dW with the shape and layout of W; per-layer views have the weights' shapes."""
    spec, w, x, y = _case(name)
    net = ref.single(spec, w)
    G = net.gradient(x[None], y[None])
    assert G.shape == net.W.shape
    np.testing.assert_allclose(G[0], ref.fd_grad(lambda q: _sq_error(spec, q, x, y), w), rtol=RTOL, atol=ATOL)
    assert [g.shape for g in net.layer_views(G)] == [v.shape for v in net.weights()]
    lifted = net.gradient(x[None], y[None], flat_spot=0.05)  # the learners' g' + 0.05 (§3.3.4)
    got, _ = _learn("backprop", spec, w, x, y, LearnParams(eta=ETA, flat_spot=0.05))
    np.testing.assert_allclose(got, w - ETA / 2 * lifted[0], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name", list(SPECS))
def test_backprop_is_gradient_descent_on_sq_error(name):
    spec, w, x, y = _case(name)
    got, info = _learn("backprop", spec, w, x, y)
    np.testing.assert_allclose(got, _bp(spec, w, x, y), rtol=RTOL, atol=ATOL)
    assert info.error[0] == pytest.approx(_sq_error(spec, w, x, y), rel=1e-12)
    assert info.iterations[0] == 0 and np.all(info.v == 0)


@pytest.mark.parametrize("name", list(SPECS))
def test_shift_step_is_gradient_descent_on_the_shift_error(name):
    spec, w, x, y = _case(name)
    res = shift(ref.single(spec, w), x[None], y[None], ONE_STEP)
    v = _input_shift(spec, w, x, y)
    np.testing.assert_allclose(res.v[0], v, rtol=RTOL, atol=ATOL)
    assert res.iterations[0] == 1
    assert res.ratio[0] == pytest.approx(_sq_error(spec, w, x + v, y) / _sq_error(spec, w, x, y), rel=1e-6)


@pytest.mark.parametrize("name", list(SPECS))
def test_backmodelgiant_learns_at_virtual_then_real_input(name):
    """Alg. 3: shift, BACKPROP step at (x + v, y) (eq. 4.26), BACKPROP step at (x, y)."""
    spec, w, x, y = _case(name)
    got, info = _learn("backmodelgiant", spec, w, x, y)
    v = _input_shift(spec, w, x, y)
    want = _bp(spec, _bp(spec, w, x + v, y), x, y)
    np.testing.assert_allclose(info.v[0], v, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=ATOL)


def _layerwise_reference(variant: str, spec, w, x, y):
    """Alg. 4 from its definition: sub-network l-1 -> l, output first. A hidden layer's shift lives in
    activation space, a_virtual = a + v, with the step of eq. 4.25, v = eps0 g'(a) (-1/2 dF/da); the
    virtual activation is the target of the sub-network below."""
    L = len(spec.sizes) - 1
    w0, w = w.copy(), w.copy()
    target = y
    v_in = None
    for l in range(L, 0, -1):
        mask = ref.layer_mask(spec, l)
        a = ref.forward_from(spec, w0, x, 0, l - 1)
        if l > 1:
            g = spec.activations[l - 2]
            slope = {"tanh": 1 - a * a, "sigmoid": a * (1 - a)}.get(g, np.ones_like(a))
        else:
            slope = np.ones_like(a)

        def sub_error(wq, u, l=l, target=target, a=a):
            return ref.sq(target - ref.forward_from(spec, wq, a + u, l - 1, l))

        u = -EPS0 / 2 * slope * ref.fd_grad(lambda u, w=w, f=sub_error: f(w, u), np.zeros_like(a))
        w_before = w.copy()
        if variant != "backmodel-query":  # the query-only learner takes no step at the virtual input
            w = w - ETA / 2 * ref.fd_grad(lambda q, u=u, f=sub_error: f(q, u), w, mask)  # eq. 4.26 here
        if variant == "backmodel":  # local BP step with the error before shifting
            w = w - ETA / 2 * ref.fd_grad(lambda q, u=u, f=sub_error: f(q, 0 * u), w_before, mask)
        if l > 1:
            target = a + u
        else:
            v_in = u
    if variant in ("backmodel-fullbp", "backmodel-query"):
        w = _bp(spec, w, x, y)
    return w, v_in


@pytest.mark.parametrize("variant", ["backmodel", "backmodel-nobp", "backmodel-fullbp", "backmodel-query"])
@pytest.mark.parametrize("name", list(SPECS))
def test_layerwise_rules(variant, name):
    spec, w, x, y = _case(name)
    got, info = _learn(variant, spec, w, x, y)
    want, v = _layerwise_reference(variant, spec, w, x, y)
    np.testing.assert_allclose(info.v[0], v, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=ATOL)
    assert info.iterations[0] == len(spec.sizes) - 1  # one iteration per sub-network


@pytest.mark.parametrize("name", list(SPECS))
def test_backmodelsim_changes_weights_and_shift_together_then_takes_back(name):
    spec, w, x, y = _case(name)
    params = LearnParams(eta=ETA, gamma=0.01, max_iter=1, eps0=EPS0, take_back=0.75)
    got, info = _learn("backmodelsim", spec, w, x, y, params)
    v = _input_shift(spec, w, x, y)
    w_step = _bp(spec, w, x, y)
    assert _sq_error(spec, w_step, x + v, y) <= _sq_error(spec, w, x, y)  # so the step was accepted
    np.testing.assert_allclose(info.v[0], v, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(got, w + 0.25 * (w_step - w), rtol=RTOL, atol=ATOL)


def test_flat_spot_lifts_the_derivative_of_tanh():
    """§3.3.4: g' + 0.05 for tanh/sigmoid units; a one-layer tanh net makes delta explicit."""
    spec = NetworkSpec(sizes=(2, 1), activations=("tanh",), bias=(True,))
    w = np.array([0.7, -0.4, 0.9])
    x, y = np.array([0.5, 1.0]), np.array([-0.9])
    got, _ = _learn("backprop", spec, w, x, y, LearnParams(eta=ETA, flat_spot=0.05))
    a = np.tanh(np.append(x, 1.0) @ w)
    delta = (1 - a * a + 0.05) * (y[0] - a)
    np.testing.assert_allclose(got, w + ETA * np.append(x, 1.0) * delta, rtol=1e-12)


def test_jacobian_is_the_finite_difference_derivative():
    spec, w, x, _ = _case("2-3-3-1 tanh")
    J = ref.single(spec, w).jacobian(x[None])[0]
    fd = np.stack([ref.fd_grad(lambda q, j=j: ref.forward_from(spec, w, q)[j], x) for j in range(spec.n_out)])
    np.testing.assert_allclose(J, fd, rtol=RTOL, atol=ATOL)
