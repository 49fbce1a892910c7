"""Checkpoint and resume (agents.checkpoint): an .npz without pickle; a resumed run continues exactly."""

from __future__ import annotations

import numpy as np
import pytest

from agents import checkpoint
from agents.controllers import make_controller, turni
from agents.loop import build_loop
from agents.params import ModelParams, WorldParams
from agents.strategies import STRATEGIES, StrategyParams


def _loop(world=None):
    strategies = list(STRATEGIES) + ["farlimit"]
    learners = ["backprop", "backmodel", "backmodel", "backmodel-fullbp", "backmodelgiant", "backmodel"]
    return build_loop("TurniLinear-v0", turni(0.07), strategies, learners, [0, 1, 2, 3, 4, 5],
                      StrategyParams(limit=4, beta=0.05), ModelParams(init="0.2", damping=0.002),
                      world or WorldParams(tau=3.0))  # fmt: skip


@pytest.mark.parametrize("fast", [True, False])
def test_resume_continues_bit_identically(tmp_path, fast):
    a = _loop()
    a.run(300, fast=fast)
    path = checkpoint.save(a, tmp_path / "agent.npz")
    expected = a.run(1500, fast=fast)  # crosses the env's 1024-step noise block
    b = checkpoint.load(path)  # rebuilt from the recorded configuration
    assert b.t == 300
    got = b.run(1500, fast=fast)
    for key, value in expected.arrays().items():
        np.testing.assert_array_equal(got.arrays()[key], value, err_msg=key)
    np.testing.assert_array_equal(a.model.weights(), b.model.weights())


def test_file_loads_without_pickle_and_holds_the_state(tmp_path):
    a = _loop(WorldParams())
    a.run(50)
    path = checkpoint.save(a, tmp_path / "agent.npz")
    with np.load(path, allow_pickle=False) as data:
        assert "model/g0/W" in data.files and "strategy/rho_adapt" in data.files
    state, config = checkpoint.read(path)
    assert state["t"] == 50 and config["strategies"][4] == "faradapt"
    np.testing.assert_array_equal(state["strategy"]["counter"], a.strategy.counter)
    assert len(state["world"]["rng_states"]) == 6


def test_restore_into_an_existing_loop_and_policy_needs_controller(tmp_path):
    a = _loop()
    a.run(20)
    path = checkpoint.save(a, tmp_path / "a.npz")
    b = checkpoint.load(path, loop=_loop())
    assert b.t == 20
    policy = build_loop("TurniLinear-v0", make_controller(lambda o: -o), ["far"], ["backmodel"], [0])
    p_path = checkpoint.save(policy, tmp_path / "p.npz")
    with pytest.raises(ValueError, match="pass controller="):
        checkpoint.load(p_path)
    assert checkpoint.load(p_path, controller=make_controller(lambda o: -o)).t == 0


def test_unreadable_and_mismatched_checkpoints(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="is not a readable loop checkpoint"):
        checkpoint.read(bad)
    a = _loop()
    path = checkpoint.save(a, tmp_path / "a.npz")
    other = build_loop("TurniLinear-v0", turni(), ["far"], ["backmodel"], [9])
    with pytest.raises(ValueError, match="seeds"):
        checkpoint.load(path, loop=other)


def test_resume_with_state_inputs_keeps_the_previous_sensor_values(tmp_path):
    """model_inputs = action+obs: the pattern needs x_{t-1}, which the checkpoint holds."""
    mp = ModelParams(hidden=3, model_inputs="action+obs")
    a = build_loop("TurniLinear-v0", turni(), ["farlimit", "passive"], ["backmodel", "backprop"], [0, 1],
                   model_params=mp)  # fmt: skip
    a.run(120)
    path = checkpoint.save(a, tmp_path / "agent.npz")
    expected = a.run(200)
    b = checkpoint.load(path)
    got = b.run(200)
    for key, value in expected.arrays().items():
        np.testing.assert_array_equal(got.arrays()[key], value, err_msg=key)


def test_the_recorded_sine_controller_takes_n_values_per_field():
    """agents.checkpoint._sine: one value per motor for any n, the same n in the three fields."""
    three = {"amplitude": [1.0, -0.5, 0.2], "omega": [0.1, 0.2, 0.3], "phase": [0.0, 1.0, 2.0]}
    assert checkpoint._sine(three) == (three["amplitude"], three["omega"], three["phase"])
    assert checkpoint._sine({"amplitude": [1.0], "omega": [0.1], "phase": [0.0]}) == ([1.0], [0.1], [0.0])
    with pytest.raises(
        ValueError, match=r"controller/phase: expected 3 \(one per motor, as the amplitudes\)"
    ):
        checkpoint._sine({**three, "phase": [0.0, 1.0]})
    with pytest.raises(ValueError, match="controller/amplitude: expected one or more finite numbers"):
        checkpoint._sine({**three, "amplitude": []})
    with pytest.raises(ValueError, match="controller/omega: expected 3"):
        checkpoint._sine({**three, "omega": [0.1, 0.0, 0.3]})
