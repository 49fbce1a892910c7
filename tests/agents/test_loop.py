"""The batched sensorimotor loop (thesis Fig. 6.2): timing, replica independence, fast = reference,
the thesis's qualitative behaviour, long-run finiteness, divergence accounting."""

from __future__ import annotations

import numpy as np
import pytest

from agents.controllers import make_controller, turni
from agents.loop import build_loop
from agents.params import ModelParams, WorldParams
from agents.strategies import STRATEGIES, StrategyParams
from agents.summary import aggregate, rows, summarize
from agents.types import Trace

CONFIGS = [
    ("passive", "backprop"), ("middle", "backmodel"), ("far", "backmodel-fullbp"),
    ("farlimit", "backmodel"), ("faradapt", "backmodelgiant"), ("farlimit", "backmodel-nobp"),
]  # fmt: skip
PARAMS = StrategyParams(rho=0.1, limit=3, beta=0.05)


def _batch(seeds, configs=CONFIGS, **kw):
    strategies = [s for s, _ in configs for _ in seeds]
    learners = [lr for _, lr in configs for _ in seeds]
    return build_loop(
        "TurniLinear-v0", turni(), strategies, learners, list(seeds) * len(configs), PARAMS, **kw
    )


def _equal(a: Trace, b: Trace) -> None:
    for key, value in a.arrays().items():
        np.testing.assert_array_equal(value, b.arrays()[key], err_msg=key)


@pytest.mark.parametrize("fast", [True, False])
def test_a_replica_equals_its_seed_run_alone(fast):
    seeds = [3, 4]
    trace = _batch(seeds).run(300, fast=fast)
    for c, (strategy, learner) in enumerate(CONFIGS):
        for j, seed in enumerate(seeds):
            alone = build_loop("TurniLinear-v0", turni(), [strategy], [learner], [seed], PARAMS).run(
                300, fast=fast
            )
            _equal(trace.select([c * len(seeds) + j]), alone)


@pytest.mark.parametrize("world", [WorldParams(), WorldParams(tau=5.0, sigma=0.1)])
def test_fast_path_is_bit_identical_to_the_reference_loop(world):
    a, b = _batch([0, 1], world_params=world), _batch([0, 1], world_params=world)
    _equal(a.run(500, fast=True), b.run(500, fast=False))
    np.testing.assert_array_equal(a.model.weights(), b.model.weights())
    np.testing.assert_array_equal(a.strategy.threshold, b.strategy.threshold)
    # and continuing in the other path stays identical
    _equal(a.run(200, fast=False), b.run(200, fast=True))


def test_same_seed_same_trace_other_seed_other_trace():
    a, b, c = _batch([0]).run(200), _batch([0]).run(200), _batch([1]).run(200)
    _equal(a, b)
    assert not np.array_equal(a.det, c.det)


def test_timing_the_shift_of_the_last_pattern_goes_into_the_next_command():
    """Step t learns on (y_{t-1}, x_t) and mixes y_virtual = y_{t-1} + v_t into y_t (§6.1)."""
    alpha = 0.3
    loop = build_loop("TurniLinear-v0", turni(), ["middle"], ["backmodel"], [0], StrategyParams(alpha=alpha),
                      world_params=WorldParams(sigma=0.0))  # fmt: skip
    calls = []
    learn = loop.model.learn

    def spy(y, x):
        v, e = learn(y, x)
        calls.append((y.copy(), x.copy(), v.copy()))
        return v, e

    loop.model.learn = spy
    trace = loop.run(60, fast=False)
    assert len(calls) == 59  # nothing to learn at t = 0
    yk = turni().sequence(0, 60)
    np.testing.assert_array_equal(trace.y[0, 0], yk[0].astype(np.float32))
    for t in range(1, 60):
        y_prev, x, v = calls[t - 1]
        np.testing.assert_allclose(y_prev[0], trace.y[t - 1, 0], atol=1e-7)  # the command sent at t-1
        np.testing.assert_array_equal(x[0], np.float32(y_prev[0]))  # x_t = A y_{t-1} (no noise)
        expected = np.clip(alpha * yk[t] + (1 - alpha) * np.clip(y_prev[0] + v[0], -1, 1), -1, 1)
        np.testing.assert_allclose(trace.y[t, 0], expected, atol=1e-7)
        assert trace.shift_norm[t, 0] == pytest.approx(np.linalg.norm(v[0]), rel=1e-6)


def test_thesis_behaviour_passive_degenerates_active_keeps_the_model():
    """§6.2: passive BACKPROP on the Turni controller converges to W_deg = 1/2 (1 -1; -1 1) (eq. 6.10),
    det -> 0, no forward motion; MIDDLE drives forward/backward and keeps det high, from the correct
    start on every seed, from tabula rasa on most (it is bimodal: docs/interpretation/loop.md)."""
    seeds = list(range(8))
    loop = _batch(seeds, configs=[("passive", "backprop"), ("middle", "backmodel")])
    summary = summarize(loop.run(10000), loop.model.finite())
    passive, middle = slice(0, 8), slice(8, 16)
    w_deg = 0.5 * np.array([[1.0, -1.0], [-1.0, 1.0]])
    np.testing.assert_allclose(loop.model.matrix()[passive], np.broadcast_to(w_deg, (8, 2, 2)), atol=0.03)
    assert np.all(np.abs(summary.det_mean[passive]) < 0.02)
    noise = 0.05 / np.sqrt(np.pi)  # E|(xi1 + xi2) / 2| for white noise, sigma 0.05
    assert np.all(summary.abs_forward_mean[passive] < 1.25 * noise)
    assert np.all(summary.abs_forward_mean[middle] > 2 * noise)
    assert np.sum(summary.det_mean[middle] > 0.5) >= 4
    assert summary.active_fraction[middle].min() == 1.0 and summary.active_fraction[passive].max() == 0.0
    correct = _batch(seeds[:4], configs=[("middle", "backmodel")], model_params=ModelParams(init="identity"))
    summary = summarize(correct.run(10000))
    assert np.all(summary.det_mean > 0.5) and np.all(summary.abs_forward_mean > 2 * noise)


def test_million_steps_of_every_strategy_stay_finite():
    loop = build_loop("TurniLinear-v0", turni(), list(STRATEGIES), ["backmodel"] * 5, [0] * 5)
    trace = Trace.empty(100_000, 5)
    for _ in range(10):
        loop.run(100_000, trace=trace, offset=0)
        assert not summarize(trace, loop.model.finite()).diverged.any()
    assert loop.t == 1_000_000


def test_divergence_is_counted_never_dropped():
    trace = _batch([0, 1], configs=[("middle", "backmodel")]).run(100)
    trace.det[80, 1] = np.nan
    summary = summarize(trace)
    assert summary.diverged.tolist() == [False, True] and np.isnan(summary.det_mean[1])
    agg = aggregate(rows(summary, [0, 1]))
    assert agg["diverged"] == 1 and agg["det_mean"] == pytest.approx(float(summary.det_mean[0]))


def test_mlp_model_and_policy_controller_on_turni_v0():
    policy = make_controller(lambda obs: np.tile([0.5, 0.3], (len(obs), 1)))
    loop = build_loop("Turni-v0", policy, ["far", "middle"], ["backmodel-fullbp"] * 2, [0, 1],
                      model_params=ModelParams(hidden=4))  # fmt: skip
    trace = loop.run(40)
    assert trace.pose is not None and trace.pose.shape == (40, 2, 3)
    assert np.isfinite(trace.det).all() and np.isfinite(trace.forward).all()
    alone = build_loop(
        "Turni-v0", policy, ["middle"], ["backmodel-fullbp"], [1], model_params=ModelParams(hidden=4)
    )
    _equal(trace.select([1]), alone.run(40))


def test_fast_path_equals_reference_with_per_replica_parameters():
    values = ((0.05, 2, 0, 0.1, 3), (0.2, 5, 3, 0.01, None), (0.01, 1, 1, 1.0, 2))
    params = [StrategyParams(rho=r, limit=k, limit_pause=p, beta=b, faradapt_limit=fl)
              for r, k, p, b, fl in values]  # fmt: skip
    names = ["farlimit", "faradapt", "faradapt"]

    def make():
        return build_loop("TurniLinear-v0", turni(), names, ["backmodel"] * 3, [5, 6, 7], params)

    a, b = make(), make()
    _equal(a.run(800, fast=True), b.run(800, fast=False))


@pytest.mark.parametrize("interleaved", [False, True])
def test_threads_give_the_same_trace_and_state(interleaved):
    """Parts of every rule group run in threads; contiguous groups (views) and interleaved ones (copies)
    give the single-threaded trace and leave the same weights and strategy state, across chunks."""
    from agents import fast

    names = ["middle", "farlimit", "faradapt", "passive", "far", "middle+gate", "farlimit"]
    learners = (["backprop", "backmodel"] * 4)[:7] if interleaved else ["backprop"] * 3 + ["backmodel"] * 4
    strategies = [n.split("+")[0] for n in names]
    params = [StrategyParams(gate="+gate" in n) for n in names]

    def make():
        return build_loop("TurniLinear-v0", turni(), strategies, learners, list(range(7)), params)

    steps = fast.CHUNK + 300  # two chunks
    one, three = make(), make()
    _equal(one.run(steps, fast=True), three.run(steps, fast=True, threads=3))
    for (_, _, net1, _), (_, _, net3, _) in zip(one.model.groups, three.model.groups, strict=True):
        np.testing.assert_array_equal(net1.W, net3.W)
    for name in ("counter", "off", "_rho_adapt"):
        np.testing.assert_array_equal(getattr(one.strategy, name), getattr(three.strategy, name))
    with pytest.raises(ValueError, match="threads must be an integer >= 1, got 0"):
        make().run(10, threads=0)


def test_a_broken_fast_path_falls_back_to_the_reference_loop(monkeypatch):
    from agents import fast, fast_step

    def broken():
        raise TypeError("learn_kernel() takes 12 arguments")  # e.g. a changed worldmodels kernel

    monkeypatch.setattr(fast, "_status", {})
    monkeypatch.setattr(fast, "_matches", broken)
    with pytest.warns(UserWarning, match=r"agents.fast is disabled \(chunk kernel\)"):
        got = _batch([0]).run(100)
    _equal(got, _batch([0]).run(100, fast=False))
    with pytest.raises(RuntimeError, match="fast path is disabled"):
        _batch([0]).run(10, fast=True)
    # the per-step kernel is checked apart; broken too, its bodies run the reference loop
    body = fast_step.CheckWorld(1, 3, 3)
    with pytest.warns(UserWarning, match=r"agents.fast is disabled \(step kernel\)"):
        got = build_loop(body, "turni", "middle", "backmodel", [0]).run(50)
    _equal(
        got,
        build_loop(fast_step.CheckWorld(1, 3, 3), "turni", "middle", "backmodel", [0]).run(50, fast=False),
    )


def test_a_diverging_model_on_the_reference_loop_keeps_inf_without_a_warning_per_step():
    """A world model that blows up (Reacher-v5, eta 5) overflows the trace's float32 stores: the values are
    kept as inf (the replica's trace says it), and no RuntimeWarning floods the output (seen in the robot
    chapter's tuning, one per step and replica)."""
    import warnings

    loop = build_loop(
        "Reacher-v5", "sine", "middle", "backmodel", seeds=[0], model_params=ModelParams(eta=5.0)
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        trace = loop.run(300, fast=False)
    assert np.isinf(trace.error[1:]).any()
