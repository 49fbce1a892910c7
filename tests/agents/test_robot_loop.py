"""The loop on TurniIR-v0 with the §6.1 model inputs (y_t, x_t): a hand-computed first step, the shift's
controller part driving the strategy, the motor-Jacobian det, the Braitenberg controller, determinism."""

from __future__ import annotations

import re

import numpy as np
import pytest

from agents.controllers import BraitenbergController, make_controller
from agents.loop import build_loop, replica_rngs
from agents.model import WorldModel
from agents.params import ModelParams
from agents.strategies import StrategyParams

LINEAR_STATE = ModelParams(hidden=0, model_inputs="action+obs", damping=0.0, eta=0.05)


def test_first_learning_step_equals_a_hand_computed_lms_step() -> None:
    """Passive BACKPROP, linear model on u = (y, x): at t = 1 the loop learns the pattern (u_0 = (y_0,
    x_0), x_1) by W += eta (x_1 - W^T u_0) u_0^T (eq. 3.5, the factor 2 in eta; no damping)."""
    c = make_controller("braitenberg")
    loop = build_loop("TurniIR-v0", c, ["passive"], ["backprop"], [7], model_params=LINEAR_STATE)
    x0 = loop.obs.copy()
    W0 = loop.model.weights().reshape(12, 10).copy()  # (n_in, n_out) row-major
    trace = loop.run(1)  # t = 0: no learning, y_0 = y_K(x_0)
    y0 = loop.y_prev.copy()  # float64 (the trace keeps float32)
    np.testing.assert_allclose(y0, c(0, x0), atol=1e-7)
    x1 = loop.obs.copy()
    np.testing.assert_array_equal(loop.model.weights().reshape(12, 10), W0)
    trace = loop.run(1)  # t = 1: learns on (u_0, x_1)
    u0 = np.concatenate((y0, x0), axis=1)[0]
    err = x1[0] - u0 @ W0
    W1 = W0 + 0.05 * np.outer(u0, err)
    np.testing.assert_allclose(loop.model.weights().reshape(12, 10), W1, rtol=1e-12, atol=1e-12)
    assert trace.error[0, 0] == pytest.approx(float(err @ err), rel=1e-5)
    # det: the motor block d x_hat_wheels / d y of W1 (rows y1, y2; columns wheel 1, wheel 2)
    assert trace.det[0, 0] == pytest.approx(np.linalg.det(W1[:2, :2]), rel=1e-5)
    np.testing.assert_allclose(trace.y[0], c(1, x1), atol=1e-7)  # passive: the controller's own command


@pytest.mark.parametrize("hidden", [0, 4])
def test_far_with_zero_threshold_sends_the_virtual_controller_value(hidden: int) -> None:
    """FAR with rho = 0: y_1 = clip(y_0 + v_y), v = the shift of a twin model fed the same pattern."""
    mp = ModelParams(hidden=hidden, model_inputs="action+obs")
    c = make_controller("braitenberg")
    loop = build_loop("TurniIR-v0", c, ["far"], ["backmodel"], [2], StrategyParams(rho=0.0), mp)
    twin = WorldModel(["backmodel"], mp, replica_rngs([2]), n_obs=10)
    x0 = loop.obs.copy()
    first = loop.run(1)
    x1, loop_y0 = loop.obs.copy(), loop.y_prev.copy()
    second = loop.run(1)
    u0 = np.concatenate((loop_y0, x0), axis=1)
    v, _ = twin.learn(u0, x1)
    assert v.shape == (1, 12)  # the shift of the controller and of the sensor inputs (Fig. 6.2)
    assert second.active[0, 0]
    np.testing.assert_allclose(second.shift_norm[0, 0], np.linalg.norm(v[0, :2]), rtol=1e-5)
    np.testing.assert_allclose(second.y[0, 0], np.clip(first.y[0, 0] + v[0, :2], -1, 1), atol=1e-6)
    np.testing.assert_array_equal(twin.weights(), loop.model.weights())


def test_same_seed_same_trace_and_replicas_are_independent() -> None:
    mp = ModelParams(hidden=4, model_inputs="action+obs")
    c = make_controller("braitenberg")
    a = build_loop("TurniIR-v0", c, ["farlimit"] * 2, ["backmodel"] * 2, [0, 1], model_params=mp).run(150)
    b = build_loop("TurniIR-v0", c, ["farlimit"], ["backmodel"], [1], model_params=mp).run(150)
    for key, value in b.arrays().items():
        np.testing.assert_array_equal(a.arrays()[key][:, 1:], value, err_msg=key)
    assert not np.array_equal(a.y[:, 0], a.y[:, 1])


def test_braitenberg_turns_away_from_the_side_that_sees_something() -> None:
    c = BraitenbergController(cruise=0.6, avoid=1.5)
    obs = np.zeros((4, 10))
    obs[1, 2 + 1] = 0.8  # front-left sees something
    obs[2, 2 + 4] = 0.8  # front-right
    obs[3, 2 + 2] = obs[3, 2 + 3] = 0.9  # head-on
    y = c(0, obs)
    np.testing.assert_allclose(y[0], [0.6, 0.6])  # nothing in sight: straight at cruise
    assert y[1, 0] > y[1, 1] and y[2, 0] < y[2, 1]  # away from the obstacle
    assert y[3, 0] > y[3, 1] and y[3].mean() < 0.6  # head-on: brakes and turns right
    with pytest.raises(ValueError, match=re.escape("needs TurniIR-v0's 10 sensor values")):
        c(0, np.zeros((1, 2)))


def test_braitenberg_wanders_with_few_contacts_where_straight_ahead_crashes() -> None:
    mp = ModelParams(hidden=0, model_inputs="action+obs")
    run = {name: build_loop("TurniIR-v0", ctl, ["passive"] * 3, ["backprop"] * 3, [0, 1, 2], model_params=mp)
           .run(600) for name, ctl in (("braitenberg", make_controller("braitenberg")),
                                       ("ahead", lambda t, obs: np.full((len(obs), 2), 0.6)))}  # fmt: skip
    contact = {k: tr.contact.mean() for k, tr in run.items()}
    assert contact["braitenberg"] < 0.02 < contact["ahead"]
    step = np.linalg.norm(np.diff(run["braitenberg"].pose[:, :, :2], axis=0), axis=-1).sum(axis=0)
    assert np.all(step > 1.0)  # > 1 m in 60 s: it wanders, it does not freeze


def test_model_inputs_is_validated() -> None:
    with pytest.raises(
        ValueError, match=re.escape("model_inputs must be one of action, action+obs, got 'obs'")
    ):
        ModelParams(model_inputs="obs")
