"""The training protocol (§4.6.1): stopping criteria on hand-made curves, presentation, batching."""

from __future__ import annotations

import re

import numpy as np
import pytest

from worldmodels.network import Network
from worldmodels.params import LearnParams
from worldmodels.rules import make_learner
from worldmodels.selection import QueryParams, propselection_probabilities
from worldmodels.tasks import (
    ParityParams,
    SquareParams,
    forward_all,
    parity,
    parity_spec,
    square,
    square_spec,
)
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


def test_propselection_chunked_draws_equal_one_choice_per_epoch():
    """64 epochs of uniforms at once give the indices of one Generator.choice per epoch."""
    seeds = [11, 12, 13]
    chunked = _Presenter("propselection", 6, 7, [np.random.default_rng(s) for s in seeds], 0.2, chunked=True)
    ref_rngs = [np.random.default_rng(s) for s in seeds]
    shift = np.random.default_rng(0).random((200, 3, 6))
    for epoch in range(200):  # past several chunks of 64
        chunked.shift = shift[epoch]
        p = propselection_probabilities(shift[epoch], 0.2)
        ref = np.stack([rng.choice(6, 7, p=p[r]) for r, rng in enumerate(ref_rngs)], axis=1)
        assert np.array_equal(chunked.next(), ref)


def test_forward_all_of_a_subset_of_replicas_is_their_rows():
    """Evaluation runs on the active replicas only; that must not change a bit of their outputs."""
    x = parity(4).x
    spec = parity_spec(ParityParams(n=4))
    net = Network.init(spec, [np.random.default_rng(s) for s in range(25)], init=1.0)
    full = forward_all(spec, net.weights(), x)
    for rows in ([3], [0, 24], list(range(1, 25, 2))):
        assert np.array_equal(forward_all(spec, [w[rows] for w in net.weights()], x), full[rows])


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


def _reference_train(learner, data, params, rngs):
    """The protocol written plainly (one rng.choice per replica and epoch, every replica evaluated every
    epoch, a Python loop to record shifts): a second implementation for ``train``'s faster one.
    Returns (presentations, epochs, solved, mean_shift, curve)."""
    net, R, N = learner.net, learner.net.R, data.x.shape[0]
    S, chunk, buf = N, 64, None
    shift = np.zeros((R, N))
    active, solved = np.ones(R, dtype=bool), np.zeros(R, dtype=bool)
    pres, epochs, shift_sum = np.zeros(R, dtype=np.int64), np.zeros(R, dtype=np.int64), np.zeros(R)
    gl = GeneralisationLoss(R, params.gl_alpha, params.gl_k)
    curve = []

    def evaluate(mask):
        out = forward_all(net.spec, net.weights(), data.x)
        xe, ye = (data.x, data.y) if data.x_val is None else (data.x_val, data.y_val)
        err = np.mean(np.sum((forward_all(net.spec, net.weights(), xe) - ye[None]) ** 2, axis=2), axis=1)
        curve.append(np.where(mask, err, np.nan))
        if params.stop == "tolerance":
            return within_tolerance(out, data.y, params.tolerance) & mask
        if params.stop == "threshold":
            return (err < params.threshold) & mask
        return gl.update(np.where(mask, err, gl.best)) & mask

    met = evaluate(active)
    solved |= met
    active &= ~met
    for epoch in range(10**6):
        if not active.any() or params.cap - pres[active].max() <= 0:
            break
        if params.order == "ordered":
            idx = np.broadcast_to(np.arange(S)[:, None], (S, R))
        elif params.order == "propselection":
            p = propselection_probabilities(shift, params.m)
            idx = np.stack([rng.choice(N, S, p=p[r]) for r, rng in enumerate(rngs)], axis=1)
        else:
            if epoch % chunk == 0:
                buf = np.stack([rng.integers(0, N, chunk * S) for rng in rngs], axis=1).reshape(chunk, -1, R)
            idx = buf[epoch % chunk]
        idx = idx[: min(S, params.cap - pres[active].max())]
        T = data.y[idx]
        if data.noise > 0:
            T = T + np.stack([rng.uniform(-data.noise, data.noise, T.shape[::2]) for rng in rngs], axis=1)
        size = np.linalg.norm(learner.learn_sequence(data.x[idx], T, active).v, axis=2)
        for s in range(idx.shape[0]):
            for r in np.flatnonzero(active):
                shift[r, idx[s, r]] = size[s, r]
        shift_sum += np.where(active, size.sum(axis=0), 0.0)
        pres += np.where(active, idx.shape[0], 0)
        epochs += active
        met = evaluate(active)
        solved |= met
        active &= ~met
        active &= pres < params.cap
    return pres, epochs, solved, shift_sum / np.maximum(pres, 1), np.stack(curve, axis=1)


@pytest.mark.parametrize(
    "setting, params",
    [
        ("parity", TrainParams(order="ordered", cap=3000)),
        ("parity", TrainParams(order="sampled", cap=3000)),
        ("parity", TrainParams(order="propselection", m=0.2, cap=3000)),
        ("active", TrainParams(order="propselection", m=0.3, stop="threshold", cap=4000)),
        ("active", TrainParams(order="propselection", m=0.5, stop="gl", gl_k=5, cap=4000)),
        ("noise", TrainParams(order="propselection", m=0.2, stop="threshold", threshold=0.05, cap=2000)),
    ],
)
def test_train_equals_the_plain_protocol_bit_for_bit(setting, params):
    """Chunked draws, evaluation of the active replicas only and the vectorised shift record change
    no number: the same presentations, stops, shifts and error curves as the plain loop."""
    if setting == "parity":
        data, spec = parity(2), parity_spec(ParityParams(n=2))
    else:
        data = square(SquareParams(setting=setting, noise=0.3), np.random.default_rng(0))
        spec = square_spec(SquareParams())
    seeds = list(range(6))
    results = []
    for run in (train, _reference_train):
        net = Network.init(spec, [np.random.default_rng([s, 0]) for s in seeds], init=0.3)
        learner = make_learner("backmodel-fullbp", net, LearnParams(eta=0.2, flat_spot=0.05))
        results.append((run(learner, data, params, [np.random.default_rng([s, 1]) for s in seeds]), net.W))
    (new, w_new), (ref, w_ref) = results
    assert new.epochs.max() > 5, "the replicas trained for some epochs"
    for got, want in zip((new.presentations, new.epochs, new.solved, new.mean_shift), ref[:4], strict=True):
        assert np.array_equal(got, want)
    np.testing.assert_array_equal(new.curve, ref[4])  # NaN where a replica had stopped, in both
    assert np.array_equal(w_new, w_ref)
