"""The chapter-4/5 datasets and network specs (§4.6.2-§4.6.4, §5.3.1)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from worldmodels.network import Network
from worldmodels.tasks import (
    EncoderParams,
    ParityParams,
    SquareParams,
    encoder,
    encoder_spec,
    forward_all,
    hidden_units,
    parity,
    parity_spec,
    square,
    square_spec,
)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_parity_labels(n):
    data = parity(n)
    assert data.x.shape == (2**n, n) and data.y.shape == (2**n, 1)
    assert set(np.unique(data.x)) == {-1.0, 1.0}
    assert len({tuple(row) for row in data.x}) == 2**n  # every pattern once
    for x, y in zip(data.x, data.y, strict=True):
        odd = int(np.sum(x == 1.0)) % 2 == 1
        assert y[0] == (0.9 if odd else -0.9)


def test_xor_is_two_parity():
    data = parity(2)
    table = {tuple(x): y[0] for x, y in zip(data.x, data.y, strict=True)}
    assert table == {(-1.0, -1.0): -0.9, (-1.0, 1.0): 0.9, (1.0, -1.0): 0.9, (1.0, 1.0): -0.9}


def test_parity_spec_h_is_one_and_a_half_n():
    assert hidden_units(4) == 6 and hidden_units(2) == 3 and hidden_units(3) == 5
    spec = parity_spec(ParityParams(n=4))
    assert spec.sizes == (4, 6, 1) and spec.activations == ("tanh", "tanh") and spec.bias == (True, True)
    assert parity_spec(ParityParams(n=4, hidden=2)).sizes == (4, 2, 1)


def test_encoder_one_hot():
    data = encoder(10)
    assert data.x.shape == (10, 10)
    assert np.all(np.sum(data.x == 1.0, axis=1) == 1) and np.all(np.sum(data.x == -1.0, axis=1) == 9)
    assert np.array_equal(np.argmax(data.x, axis=1), np.arange(10))
    assert np.allclose(data.y, 0.9 * data.x)
    spec = encoder_spec(EncoderParams(n=10, hidden=5, hidden_layers=3))
    assert spec.sizes == (10, 5, 5, 5, 10) and all(b for b in spec.bias)


def test_square_noise_range_and_sets():
    rng = np.random.default_rng(3)
    data = square(SquareParams(setting="active"), rng)
    assert data.x.shape == (10, 1) and np.all(np.abs(data.x) <= 1.5)
    noise = data.y - data.x**2
    assert np.all(np.abs(noise) < 0.15) and np.std(noise) > 0.01
    assert data.x_val.shape == (20, 1) and data.x_val.min() == -2.0 and data.x_val.max() == 2.0
    assert np.allclose(data.y_val, data.x_val**2)
    ext = square(SquareParams(setting="extrapolation"), rng)
    assert ext.x_test.shape == (150, 1) and ext.x_test.min() == -3.0 and ext.x_test.max() == 3.0
    clean = square(SquareParams(setting="noise", noise=0.3), rng)
    assert clean.noise == 0.3 and np.allclose(clean.y, clean.x**2)  # noise comes fresh each epoch
    assert clean.x_val.shape == (40, 1) and np.all(np.abs(clean.x_val) <= 1.5)
    assert square_spec(SquareParams()).activations == ("tanh", "linear")


def test_bad_params_named():
    with pytest.raises(ValueError, match=re.escape("n must be in [1, 16], got 0")):
        ParityParams(n=0)
    with pytest.raises(ValueError, match=re.escape("hidden_layers must be in [1, 12], got 0")):
        EncoderParams(hidden_layers=0)
    with pytest.raises(ValueError, match="did you mean 'active'"):
        SquareParams(setting="activ")


def test_forward_all_matches_network_forward():
    spec = encoder_spec(EncoderParams(n=6, hidden=3, hidden_layers=2))
    net = Network.init(spec, [np.random.default_rng(s) for s in range(3)], init=0.5)
    data = encoder(6)
    out = forward_all(spec, net.weights(), data.x)
    for i, x in enumerate(data.x):
        np.testing.assert_allclose(out[:, i], net.forward(np.repeat(x[None], 3, axis=0)), rtol=1e-12)


def _forward_all_einsum(spec, weights, x):
    """forward_all as it was before the compiled layer product: einsum on every layer."""
    a = np.broadcast_to(np.asarray(x, dtype=np.float64), (weights[0].shape[0], *np.shape(x)))
    for act, bias, W in zip(spec.activations, spec.bias, weights, strict=True):
        if bias:
            a = np.concatenate([a, np.full((*a.shape[:2], 1), spec.bias_value)], axis=2)
        a = np.einsum("rni,rio->rno", a, W)
        if act == "tanh":
            a = np.tanh(a)
        elif act == "sigmoid":
            a = 1.0 / (1.0 + np.exp(-a))
    return a


@pytest.mark.parametrize("layers", [1, 3, 6])
def test_forward_all_is_einsum_bit_for_bit(layers):
    """The compiled layer product changes no bit of the evaluation (so no stop and no row moves)."""
    from worldmodels.tasks import forward_all

    draw = np.random.default_rng(layers)
    cases = [
        (parity_spec(ParityParams(n=4)), parity(4).x),
        (encoder_spec(EncoderParams(n=10, hidden=5, hidden_layers=layers)), encoder(10).x),
        (square_spec(SquareParams()), np.linspace(-3, 3, 150)[:, None]),
    ]
    for spec, x in cases:
        for init in (0.01, 0.3, 1.0, 5.0):
            R = int(draw.integers(1, 60))
            net = Network.init(spec, [np.random.default_rng([layers, r]) for r in range(R)], init=init)
            assert np.array_equal(
                forward_all(spec, net.weights(), x), _forward_all_einsum(spec, net.weights(), x)
            )
