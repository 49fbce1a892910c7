"""The remedy for the wrong-signed basin (StrategyParams.gate): its mechanism on a constructed wrong-signed W,
and the thesis's strategies bit for bit with it off (docs/interpretation/loop.md, "The gate")."""

from __future__ import annotations

import numpy as np
import pytest

from agents.controllers import turni
from agents.loop import build_loop
from agents.strategies import STRATEGIES, StrategyParams, make_strategy

# The wrong-signed model MIDDLE settles in from a det < 0 start (measured: W ~ diag(1, -0.14), one wheel's
# diagonal weight negative; chapter-6 report, "MIDDLE from tabula rasa is bimodal").
W_WRONG = np.array([[1.0, -0.07], [-0.06, -0.14]])
SEEDS = list(range(8))


def loop_from(W: np.ndarray, gate: bool, strategy: str = "middle"):  # noqa: ANN201
    R = len(SEEDS)
    loop = build_loop(
        "TurniLinear-v0", turni(), [strategy] * R, ["backmodel"] * R, SEEDS, StrategyParams(gate=gate)
    )
    ((_, _, net, _),) = loop.model.groups
    net.W[:] = np.broadcast_to(W.T.reshape(4), (R, 4))
    assert np.allclose(loop.model.matrix(), W), "the constructed W must be the model's"
    return loop


@pytest.mark.parametrize("strategy", ["middle", "faradapt"])
def test_gate_corrects_the_sign_of_a_constructed_wrong_signed_model(strategy):
    steps = 3000
    gated = loop_from(W_WRONG, gate=True, strategy=strategy).run(steps)
    det_end = gated.det[-500:].mean(axis=0)
    assert np.all(det_end > 0.3), f"gated {strategy}: det over the last 500 of {steps} steps {det_end}"
    first = np.argmax(gated.det > 0, axis=0)
    assert np.all(gated.det[first, range(len(SEEDS))] > 0) and first.max() < 2000, f"first det > 0 at {first}"


def test_without_the_gate_middle_stays_wrong_signed():  # the control: the test above is not trivial
    thesis = loop_from(W_WRONG, gate=False).run(3000)
    assert np.all(thesis.det[-500:].mean(axis=0) < 0)


# Basin (b), the forward direction wrong-signed: W = P diag(-0.15, 1) P^T in the (forward, turn) basis
# P = [(1, 1), (1, -1)] / sqrt(2) (measured: passive and MIDDLE a0.3 seeds end there, forward gain ~ -0.15).
_P = np.array([[1.0, 1.0], [1.0, -1.0]]) / np.sqrt(2.0)
W_FORWARD_WRONG = _P @ np.diag([-0.15, 1.0]) @ _P.T


def _from_forward_wrong(strategy: str, **kw):  # noqa: ANN202
    R = len(SEEDS)
    loop = build_loop(
        "TurniLinear-v0", turni(), [strategy] * R, ["backmodel"] * R, SEEDS, StrategyParams(**kw)
    )
    ((_, _, net, _),) = loop.model.groups
    net.W[:] = np.broadcast_to(W_FORWARD_WRONG.T.reshape(4), (R, 4))
    assert np.all(loop.model.det(loop.y_prev) < 0), "the constructed W must be wrong-signed"
    return loop.run(2000)


@pytest.mark.parametrize(
    ("strategy", "kw"), [("middle", {"gate": True}), ("far", {"gate": True}), ("faradapt", {})]
)
def test_gate_corrects_a_forward_wrong_model_within_1500_steps(strategy, kw):
    # Round 1 claimed no command could undo basin (b); measured, the undamped gated strategies do (20 seeds:
    # first det > 0 after at most 738 / 297 / 297 steps); docs/interpretation/loop.md, "basin (b)".
    tr = _from_forward_wrong(strategy, **kw)
    first = np.argmax(tr.det > 0, axis=0)
    assert np.all(tr.det[first, range(len(SEEDS))] > 0) and first.max() < 1500, f"first det > 0 at {first}"
    assert np.all(tr.det[-300:].mean(axis=0) > 0), f"{strategy}: det at the end {tr.det[-300:].mean(axis=0)}"


@pytest.mark.parametrize(
    ("strategy", "kw"),
    [("passive", {}), ("middle", {}), ("middle", {"alpha": 0.3, "gate": True}), ("farlimit", {"gate": True})],
)
def test_forward_wrong_model_stays_without_an_undamped_burst(strategy, kw):
    # The controls, and the measured limits of the gate: alpha 0.3 damps the forward period-2 overshoot,
    # FARLIMIT's k = 10 cuts it, so neither reaches the motor limit where the shift stops following.
    tr = _from_forward_wrong(strategy, **kw)
    assert np.all(tr.det[-300:].mean(axis=0) < 0), (
        f"{strategy} {kw}: det at the end {tr.det[-300:].mean(axis=0)}"
    )


def test_gate_blocks_shifts_at_or_below_the_running_threshold():
    s = make_strategy("middle", StrategyParams(gate=True, rho0=0.5, beta=0.5), 2)
    y, active = s.mix(np.zeros((2, 2)), np.full((2, 2), 0.4), np.array([0.5, 0.6]))
    assert active.tolist() == [False, True]  # |v| > rho_t strictly, as FARADAPT
    assert np.array_equal(y[0], [0.0, 0.0]) and np.allclose(y[1], 0.9 * 0.4)
    assert np.allclose(s.threshold, 0.5 * 0.5 + 0.5 * np.array([0.5, 0.6]))  # eq. 6.13


@pytest.mark.parametrize("name", STRATEGIES)
def test_gate_off_is_the_thesis_strategy_bit_for_bit(name):
    rng = np.random.default_rng(3)
    default, off = make_strategy(name, None, 4), make_strategy(name, StrategyParams(gate=False), 4)
    for _ in range(200):
        yk, yv, n = rng.uniform(-1, 1, (4, 2)), rng.uniform(-2, 2, (4, 2)), rng.exponential(0.2, 4)
        a, b = default.mix(yk, yv, n), off.mix(yk, yv, n)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
        assert np.array_equal(default.threshold, off.threshold, equal_nan=True)


def test_gated_faradapt_equals_faradapt():
    rng = np.random.default_rng(4)
    a, b = make_strategy("faradapt", None, 3), make_strategy("faradapt", StrategyParams(gate=True), 3)
    for _ in range(200):
        yk, yv, n = rng.uniform(-1, 1, (3, 2)), rng.uniform(-2, 2, (3, 2)), rng.exponential(0.2, 3)
        ya, aa = a.mix(yk, yv, n)
        yb, ab = b.mix(yk, yv, n)
        assert np.array_equal(ya, yb) and np.array_equal(aa, ab)


@pytest.mark.parametrize("gate", [False, True])
def test_fast_path_equals_reference_with_and_without_gate(gate):
    strategies = ["middle", "far", "farlimit", "faradapt"]
    sp = StrategyParams(gate=gate)
    fast = build_loop("TurniLinear-v0", turni(), strategies, ["backmodel"] * 4, range(4), sp).run(600)
    ref = build_loop("TurniLinear-v0", turni(), strategies, ["backmodel"] * 4, range(4), sp).run(
        600, fast=False
    )
    for k, v in ref.arrays().items():
        assert np.array_equal(fast.arrays()[k], v, equal_nan=True), k


def test_runs_suffix_gate_sets_the_parameter_and_keeps_the_label():
    from agents.compare import make_task, parse_pairs
    from agents.controllers import ControllerParams
    from agents.params import ModelParams, WorldParams

    pairs = parse_pairs("middle/backmodel, Middle+gate/backmodel")
    assert pairs == [("middle", "backmodel"), ("middle+gate", "backmodel")]
    parts = (StrategyParams(), ModelParams(), WorldParams(), ControllerParams())
    tasks = [make_task("TurniLinear-v0", "turni", s, lr, 2, 10, *parts, None) for s, lr in pairs]
    assert [t["strategy"] for t in tasks] == ["middle", "middle"]
    assert [t["strategy_params"]["gate"] for t in tasks] == [False, True]
    assert [t["label"] for t in tasks] == ["middle/backmodel", "middle+gate/backmodel"]
    with pytest.raises(ValueError, match="did you mean 'middle'"):
        parse_pairs("midle+gate/backmodel")


def test_basin_counts_and_line():
    from agents.summary import basin_line, basins

    rows = [{"det_mean": d, "det0": d0} for d, d0 in ((0.6, 0.01), (-0.1, -0.02), (0.2, -0.01), (0.7, -0.03))]
    b = basins(rows)
    assert b == {"det_good": 2, "det_wrong": 1, "start_negative": 3, "start_negative_good": 1}
    line = basin_line({"label": "middle/backmodel", "seeds": 4, "diverged": 0, **b})
    assert line == ("middle/backmodel: 2 of 4 seeds ended with det > 0.5, 1 wrong-signed (det < 0), 1 in "
                    "between; of the 3 seeds that started with det < 0, 1 ended with det > 0.5.")  # fmt: skip


def test_basin_map_cell_shares_initial_models_across_strategies():
    from turni_lab.experiments.chapter6 import basins

    rows = basins.run_cell({"env": "TurniLinear-v0", "seeds": 3, "steps": 50, **basins.DEFAULT})
    assert len(rows) == 3 * len(basins.STRATEGIES)
    by_seed = {}
    for r in rows:
        by_seed.setdefault(r["seed"], set()).add(r["det0"])
    assert all(len(v) == 1 for v in by_seed.values()), "the same seed must start from the same W"
    tab = basins.table(
        [{**r, "env": "TurniLinear-v0", "seeds": 3, "steps": 50, **basins.DEFAULT} for r in rows]
    )
    assert set(tab["default"]) == {lab for lab, _, _ in basins.STRATEGIES}
    assert all(0.0 <= e["wrong"] <= 1.0 for e in tab["default"].values())
