"""The training protocol (§4.6.1): stopping criteria on hand-made curves, presentation, batching."""

from __future__ import annotations

import re

import numpy as np
import pytest

from worldmodels.network import Network
from worldmodels.params import LearnParams
from worldmodels.rules import make_learner
from worldmodels.selection import QueryParams
from worldmodels.tasks import ParityParams, SquareParams, parity, parity_spec, square, square_spec
from worldmodels.training import (
    GeneralisationLoss,
    TrainParams,
    _Presenter,
    gl_stop_epoch,
    threshold_stop_epoch,
    train,
    within_tolerance,
)


def test_gl_stops_after_k_epochs_above_alpha():
    # minimum 1.0 at epoch 2; GL(3) = 0.02 (<= alpha), then 0.1, 0.2, 0.3 > alpha = 0.05
    curve = [2.0, 1.5, 1.0, 1.02, 1.1, 1.2, 1.3, 1.4]
    assert gl_stop_epoch(curve, alpha=0.05, k=1) == 4
    assert gl_stop_epoch(curve, alpha=0.05, k=3) == 6
    assert gl_stop_epoch(curve, alpha=0.5, k=1) is None


def test_gl_memory_jumps_over_small_bumps():
    # a bump of 2 epochs above alpha, then a new minimum resets the count (eq. 4.30 with memory k)
    curve = [1.0, 1.2, 1.2, 0.8, 0.9, 0.9, 0.9]
    assert gl_stop_epoch(curve, alpha=0.1, k=3) == 6
    assert gl_stop_epoch(curve, alpha=0.1, k=2) == 2
    gl = GeneralisationLoss(2, 0.1, 2)
    gl.update(np.array([1.0, 1.0]))
    assert list(gl.update(np.array([1.2, 1.05]))) == [False, False]
    assert list(gl.update(np.array([1.2, 1.2]))) == [True, False]


def test_threshold_and_tolerance():
    assert threshold_stop_epoch([0.5, 0.2, 0.14, 0.1], 0.15) == 2
    assert threshold_stop_epoch([0.5, 0.2], 0.15) is None
    target = np.array([[0.9], [-0.9]])
    out = np.array([[[0.51], [-0.6]], [[0.49], [-0.9]], [[0.95], [-1.0]]])
    assert list(within_tolerance(out, target, 0.4)) == [True, False, True]


def test_presentation_orders():
    rngs = [np.random.default_rng(s) for s in range(3)]
    ordered = _Presenter("ordered", 5, 5, rngs, 1.0).next()
    assert ordered.shape == (5, 3) and np.all(ordered == np.arange(5)[:, None])
    shuffled = _Presenter("shuffled", 5, 5, rngs, 1.0)
    for _ in range(3):
        assert np.all(np.sort(shuffled.next(), axis=0) == np.arange(5)[:, None])  # each pattern once
    sampled = np.concatenate([_Presenter("sampled", 5, 5, rngs, 1.0).next() for _ in range(200)])
    assert set(np.unique(sampled)) == set(range(5))
    prop = _Presenter("propselection", 4, 4000, rngs[:1], 0.1)
    prop.shift[0] = [4.0, 1.0, 0.0, 0.0]
    counts = np.bincount(prop.next()[:, 0], minlength=4) / 4000
    np.testing.assert_allclose(counts, np.array([4.0, 1.0, 0.4, 0.4]) / 5.8, atol=0.03)


def _parity_learner(rule, seeds, eta=0.3, init=0.1):
    spec = parity_spec(ParityParams(n=2))
    net = Network.init(spec, [np.random.default_rng([s, 0]) for s in seeds], init=init)
    return make_learner(rule, net, LearnParams(eta=eta, flat_spot=0.05))


@pytest.mark.parametrize("rule", ["backprop", "backmodel-fullbp"])
def test_batched_replica_equals_alone(rule):
    seeds = [3, 4, 5]
    params = TrainParams(order="sampled", cap=4000)
    batch = train(
        _parity_learner(rule, seeds), parity(2), params, [np.random.default_rng([s, 1]) for s in seeds]
    )
    alone = train(_parity_learner(rule, [4]), parity(2), params, [np.random.default_rng([4, 1])])
    assert batch.presentations[1] == alone.presentations[0]
    assert batch.train_error[1] == alone.train_error[0]


def test_xor_solved_within_cap_and_counts_presentations():
    seeds = list(range(6))
    res = train(
        _parity_learner("backmodel-fullbp", seeds),
        parity(2),
        TrainParams(order="ordered", cap=8000),
        [np.random.default_rng([s, 1]) for s in seeds],
    )
    assert res.solved.all()
    assert np.all(res.presentations == 4 * res.epochs)  # ordered: epoch = the 4 patterns
    assert (
        np.all(res.class_error == 0) and np.all(res.mean_shift > 0) and np.all(res.mean_shift_iterations > 0)
    )


def test_cap_is_exact_for_unsolved():
    res = train(
        _parity_learner("backprop", [0, 1], eta=0.0),
        parity(2),
        TrainParams(order="ordered", cap=1002),
        [np.random.default_rng(s) for s in (0, 1)],
    )
    assert list(res.presentations) == [1002, 1002] and not res.solved.any()


def test_gl_and_threshold_on_square_and_queries():
    data = square(SquareParams(setting="active"), np.random.default_rng(0))
    spec = square_spec(SquareParams())
    rngs = [np.random.default_rng(s) for s in range(4)]
    for stop in ("gl", "threshold"):
        net = Network.init(spec, rngs, init=0.5)
        learner = make_learner("backmodel-fullbp", net, LearnParams(eta=0.1))
        res = train(
            learner,
            data,
            TrainParams(stop=stop, gl_k=5, threshold=0.3, cap=20000, order="propselection", m=0.2),
            [np.random.default_rng(s) for s in range(4)],
        )
        assert np.all(np.isfinite(res.test_error)) and res.curve.shape[1] == res.epochs.max() + 1
        if stop == "threshold":
            solved = res.solved
            last = res.curve[np.arange(4), res.epochs]
            assert np.all(last[solved] < 0.3)
    net = Network.init(spec, rngs, init=0.5)
    learner = make_learner("backmodel-fullbp", net, LearnParams(eta=0.1))
    res = train(
        learner,
        data,
        TrainParams(stop="cap", cap=200),
        [np.random.default_rng(s) for s in range(4)],
        query=QueryParams("far", rho=0.05, continuous=True),
    )
    assert np.all(res.presentations == 200) and np.all(res.queried > 0)


def test_bad_train_params():
    with pytest.raises(ValueError, match="did you mean 'ordered'"):
        TrainParams(order="orderd")
    with pytest.raises(ValueError, match=re.escape("gl_k must be >= 1, got 0")):
        TrainParams(gl_k=0)
    with pytest.raises(ValueError, match="needs a validation set"):
        train(_parity_learner("backprop", [0]), parity(2), TrainParams(stop="gl"), [np.random.default_rng(0)])
