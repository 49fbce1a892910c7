"""Controllers of the loop (thesis §6.2): Turni, Straight, the sine family, policies."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from agents.controllers import ControllerParams, PolicyController, make_controller, straight, turni


def test_turni_rotates_in_place_straight_goes_straight():
    obs = np.zeros((3, 2))
    for t in range(200):
        yt, ys = turni(0.2)(t, obs), straight(0.2)(t, obs)
        assert yt.shape == ys.shape == (3, 2)
        np.testing.assert_allclose(yt[:, 0], math.sin(0.2 * t))
        np.testing.assert_array_equal(yt[:, 0], -yt[:, 1])  # y1 = -y2 (§6.2)
        np.testing.assert_array_equal(ys[:, 0], ys[:, 1])  # y1 = y2 (before eq. 6.14)


def test_sequence_equals_step_by_step_calls():
    c = make_controller("sine", ControllerParams(amplitude="0.5,-0.8", period="10,25", phase="0.3,1"))
    seq = c.sequence(7, 50)
    steps = np.array([c(t, np.zeros((1, 2)))[0] for t in range(7, 57)])
    np.testing.assert_array_equal(seq, steps)
    np.testing.assert_allclose(seq[:, 0], 0.5 * np.sin(2 * np.pi * np.arange(7, 57) / 10 + 0.3))


def test_sine_family_period_and_amplitude():
    c = make_controller("sine", ControllerParams(amplitude="1,0.5", period="20,20", phase="0,0"))
    seq = c.sequence(0, 41)
    np.testing.assert_allclose(seq[0], seq[20], atol=1e-12)  # one period later
    assert np.max(np.abs(seq[:, 1])) <= 0.5 + 1e-12


def test_policy_objects_and_callables():
    class Model:
        def predict(self, obs, deterministic=True):
            return -obs, None

    obs = np.array([[0.1, 0.2], [0.3, -0.4]])
    np.testing.assert_array_equal(PolicyController(Model())(0, obs), -obs)
    np.testing.assert_array_equal(make_controller(lambda o: o[:, ::-1])(5, obs), obs[:, ::-1])
    with pytest.raises(ValueError, match=r"policy must return actions of shape \(2, 2\)"):
        make_controller(lambda o: np.zeros(3))(0, obs)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"omega": 0.0}, "omega must be a finite number > 0, got 0.0"),
        ({"amplitude": "2,1"}, "amplitude must be values in [-1, 1], got '2,1'"),
        ({"period": "0,5"}, "period must be values > 0 (control steps), got '0,5'"),
        ({"phase": "a,b"}, "phase must be comma-separated numbers, got 'a,b'"),
    ],
)
def test_invalid_parameters(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        ControllerParams(**kwargs)


def test_unknown_controller_did_you_mean():
    with pytest.raises(ValueError, match=re.escape("did you mean 'turni'?")):
        make_controller("turny")
