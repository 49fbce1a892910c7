"""backmodel-query in the loop (issue 20): the compiled path equals the reference loop, a checkpoint
resumes it bit for bit, and passive learning with it is passive BACKPROP (the shift only queries)."""

from __future__ import annotations

import numpy as np

from agents import checkpoint
from agents.controllers import turni
from agents.loop import build_loop
from agents.params import ModelParams
from agents.strategies import StrategyParams

NAMES = ["passive", "middle", "far", "farlimit", "faradapt", "farlimit"]
PARAMS = [StrategyParams(limit=4)] * 5 + [StrategyParams(limit=4, gate=True)]


def _loop(learner="backmodel-query", names=NAMES, params=PARAMS):
    return build_loop("TurniLinear-v0", turni(), names, [learner] * len(names), list(range(len(names))),
                      params, ModelParams(init="0.3"))  # fmt: skip


def _equal(a, b):
    for key, value in a.arrays().items():
        np.testing.assert_array_equal(value, b.arrays()[key], err_msg=key)


def test_fast_path_equals_the_reference_loop():
    a, b = _loop(), _loop()
    _equal(a.run(400, fast=True), b.run(400, fast=False))
    np.testing.assert_array_equal(a.model.weights(), b.model.weights())


def test_checkpoint_resumes_bit_identically(tmp_path):
    a = _loop()
    a.run(200)
    path = checkpoint.save(a, tmp_path / "query.npz")
    expected = a.run(300)
    b = checkpoint.load(path)
    assert b.config["learners"] == ["backmodel-query"] * len(NAMES)
    _equal(b.run(300), expected)


def test_passive_query_learner_is_passive_backprop_with_a_shift():
    q = _loop(names=["passive"] * 3, params=[StrategyParams()] * 3)
    bp = _loop("backprop", names=["passive"] * 3, params=[StrategyParams()] * 3)
    tq, tb = q.run(300), bp.run(300)
    np.testing.assert_array_equal(tq.det, tb.det)  # the same weights: the shift never enters learning
    np.testing.assert_array_equal(tq.y, tb.y)
    assert (tq.shift_norm[1:] > 0).all() and (tb.shift_norm == 0).all()  # but it reports the query's shift
