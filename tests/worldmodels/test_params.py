"""Bad parameters raise ValueError naming the parameter, the expected range and the value that came."""

from __future__ import annotations

import re

import numpy as np
import pytest

from worldmodels import LearnParams, Network, NetworkSpec, make_learner


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"gamma": 0.0}, "gamma must be in (0, 1], got 0.0"),
        ({"gamma": 1.5}, "gamma must be in (0, 1], got 1.5"),
        ({"eta": -0.1}, "eta must be finite and >= 0, got -0.1"),
        ({"eta": np.array([0.1, -0.2])}, "eta must be finite and >= 0, got -0.2 at index 1"),
        ({"max_iter": 0}, "max_iter must be an integer >= 1, got 0"),
        ({"eps_min": 0.0}, "eps_min must be finite and > 0, got 0.0"),
        ({"eps0": 3.0}, "eps0 must be in [eps_min, eps_max] = [0.005, 2.0], got 3.0"),
        ({"mu": 0.0}, "mu must be in (0, 1], got 0.0"),
        ({"momentum": 1.0}, "momentum must be in [0, 1), got 1.0"),
        ({"damping": -0.01}, "damping must be in [0, 1), got -0.01"),
        ({"flat_spot": -0.05}, "flat_spot must be finite and >= 0, got -0.05"),
        ({"take_back": 1.2}, "take_back must be in [0, 1], got 1.2"),
        ({"penalty_lambda": -1.0}, "penalty_lambda must be None or a finite number >= 0, got -1.0"),
    ],
)
def test_bad_learn_params(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        LearnParams(**kwargs)


def test_params_accept_cli_strings_and_arrays():
    p = LearnParams(eta="0.25", gamma=np.array([0.5, 0.7]))
    assert p.eta == 0.25 and p.replicas() == 2
    table = p.for_rule("backprop").pack(2)
    assert table.shape[0] == 2 and np.array_equal(table[:, 1], [0.5, 0.7])
    with pytest.raises(
        ValueError, match=re.escape("array parameters have length 2 but the network has R = 3")
    ):
        p.pack(3)
    with pytest.raises(ValueError, match=re.escape("array parameters must all have the same length R")):
        LearnParams(eta=np.ones(2), gamma=np.full(3, 0.5)).replicas()


def test_unknown_rule_gets_a_did_you_mean():
    net = Network.init(NetworkSpec(), [np.random.default_rng(0)], init=0.1)
    with pytest.raises(
        ValueError, match=re.escape("unknown rule 'backmodel-fulbp' (did you mean 'backmodel-fullbp'")
    ):
        make_learner("backmodel-fulbp", net)


def test_unknown_activation_gets_a_did_you_mean():
    with pytest.raises(ValueError, match=re.escape("unknown activation 'tahn' (did you mean 'tanh'?)")):
        NetworkSpec(sizes=(2, 2), activations=("tahn",), bias=(True,))


@pytest.mark.parametrize("init", [0.0, -0.1, float("nan")])
def test_init_must_be_positive(init):
    with pytest.raises(ValueError, match=re.escape(f"init must be finite and > 0, got {init}")):
        Network.init(NetworkSpec(), [np.random.default_rng(0)], init=init)


def test_bad_specs():
    with pytest.raises(
        ValueError, match=re.escape("activations must have len(sizes) - 1 = 2 entries, got 3")
    ):
        NetworkSpec(sizes=(2, 3, 1), activations=("tanh", "tanh", "tanh"), bias=(True, True))
    with pytest.raises(
        ValueError, match=re.escape("sizes must list >= 2 layer sizes, each >= 1, got (2, 0)")
    ):
        NetworkSpec(sizes=(2, 0), activations=("tanh",), bias=(True,))
    with pytest.raises(ValueError, match=re.escape("bias_value must be finite and non-zero, got 0.0")):
        NetworkSpec(sizes=(2, 1), activations=("tanh",), bias=(True,), bias_value=0.0)


def test_backmodelsim_refuses_momentum():
    net = Network.init(NetworkSpec(), [np.random.default_rng(0)], init=0.1)
    with pytest.raises(ValueError, match=re.escape("backmodelsim takes plain weight steps")):
        make_learner("backmodelsim", net, LearnParams(momentum=0.5))
    with pytest.raises(ValueError, match=re.escape("penalty_lambda must be None, got 0.5")):
        make_learner("backmodelsim", net, LearnParams(penalty_lambda=0.5))


def test_learn_checks_shapes():
    net = Network.init(NetworkSpec(), [np.random.default_rng(s) for s in range(3)], init=0.1)
    learner = make_learner("backprop", net)
    with pytest.raises(
        ValueError, match=re.escape("x and target must have shapes (3, 4) and (3, 1), got (3, 3)")
    ):
        learner.learn(np.zeros((3, 3)), np.zeros((3, 1)))
    with pytest.raises(ValueError, match=re.escape("active must be a (3,) bool array")):
        learner.learn(np.zeros((3, 4)), np.zeros((3, 1)), active=np.ones(3))


def test_gradient_checks_its_arguments():
    net = Network.init(NetworkSpec(), [np.random.default_rng(s) for s in range(3)], init=0.1)
    with pytest.raises(ValueError, match=re.escape("target must have shape (R, n_out) = (3, 1), got (3, 2)")):
        net.gradient(np.zeros((3, 4)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match=re.escape("flat_spot must be finite and >= 0, got -0.1")):
        net.gradient(np.zeros((3, 4)), np.zeros((3, 1)), flat_spot=-0.1)
    with pytest.raises(ValueError, match=re.escape("flat must have the shape of W, (3, 37), got (3, 36)")):
        net.layer_views(np.zeros((3, 36)))
