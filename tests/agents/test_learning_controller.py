"""The learnt controller y = tanh(C x + h): both gradients against finite differences, determinism,
checkpoints, the behaviour measures and a regime test of homeokinesis on TurniLinear-v0."""

from __future__ import annotations

import re

import numpy as np
import pytest

from agents.learning import (
    LearningController,
    LearningParams,
    homeokinesis_gradient,
    model_terms,
    prediction_gradient,
)
from agents.loop import build_loop, replica_rngs
from agents.model import WorldModel
from agents.params import ModelParams

R = 3


def _model(hidden: int, n: int = 2, seed: int = 0) -> WorldModel:
    """A world model y (2) -> x (n) with weights far from tabula rasa (curvature matters)."""
    model = WorldModel(["backprop"] * R, ModelParams(hidden=hidden, init="0.8"), replica_rngs(range(R)))
    if n != 2:  # a generic sensor dimension: replace the network by a 2 -> n one
        from agents.model import initial_network, network_spec

        model.spec = network_spec(model.params, 2, n)
        net = initial_network(model.params, model.spec, replica_rngs(range(R)))
        rule, idx, _, learner = model.groups[0]
        model.groups[0] = (rule, idx, net, learner)
    return model


def _problem(n: int, seed: int = 1) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    C = rng.normal(0, 0.7, (R, 2, n))
    h = rng.normal(0, 0.3, (R, 2))
    u = rng.normal(0, 0.8, (R, n))
    x = rng.normal(0, 0.8, (R, n))
    return C, h, u, x


def _fd(f, P: np.ndarray, eps: float = 1e-6) -> np.ndarray:  # noqa: ANN001
    """Central differences of f (R,) in every entry of P (each replica's E depends on its own P[r])."""
    G = np.zeros_like(P)
    for idx in np.ndindex(P.shape[1:]):
        Pp, Pm = P.copy(), P.copy()
        Pp[(slice(None), *idx)] += eps
        Pm[(slice(None), *idx)] -= eps
        G[(slice(None), *idx)] = (f(Pp) - f(Pm)) / (2 * eps)
    return G


@pytest.mark.parametrize("hidden", [0, 5])
@pytest.mark.parametrize("n", [2, 4])
def test_model_jacobian_matches_finite_differences(hidden: int, n: int) -> None:
    model = _model(hidden, n)
    y = np.random.default_rng(3).uniform(-0.9, 0.9, (R, 2))
    m = model_terms(model, y)
    J = np.empty((R, n, 2))
    for i in range(2):
        yp, ym = y.copy(), y.copy()
        yp[:, i] += 1e-6
        ym[:, i] -= 1e-6
        J[:, :, i] = (model_terms(model, yp).psi - model_terms(model, ym).psi) / 2e-6
    np.testing.assert_allclose(m.M, J, rtol=1e-6, atol=1e-8)
    if hidden == 0 and n == 2:  # the linear model: psi is x = W y of eq. 6.3
        np.testing.assert_allclose(m.psi, np.einsum("rij,rj->ri", model.matrix(), y), rtol=1e-12)


@pytest.mark.parametrize("hidden", [0, 5])
@pytest.mark.parametrize("n", [2, 4])
def test_prediction_gradient_matches_finite_differences(hidden: int, n: int) -> None:
    model = _model(hidden, n)
    C, h, u, x = _problem(n)
    _, gC, gh = prediction_gradient(C, h, u, x, model)
    np.testing.assert_allclose(
        gC, _fd(lambda P: prediction_gradient(P, h, u, x, model)[0], C), rtol=1e-5, atol=1e-8
    )
    np.testing.assert_allclose(
        gh, _fd(lambda P: prediction_gradient(C, P, u, x, model)[0], h), rtol=1e-5, atol=1e-8
    )


@pytest.mark.parametrize("hidden", [0, 5])
@pytest.mark.parametrize("n", [2, 4])
@pytest.mark.parametrize("reg", [1e-3, 0.1])
def test_homeokinesis_gradient_matches_finite_differences(hidden: int, n: int, reg: float) -> None:
    """The exact gradient of E = xi^T (L L^T + reg I)^-1 xi, including the g'' and the MLP curvature
    terms; n = 4 > 2 motors makes L L^T singular, where only reg keeps E finite."""
    model = _model(hidden, n)
    C, h, u, x = _problem(n)
    E, gC, gh, L = homeokinesis_gradient(C, h, u, x, model, reg)
    assert np.all(np.isfinite(E)) and np.all(E >= 0), f"E must be finite and >= 0, got {E}"
    if n > 2:
        assert np.all(np.linalg.matrix_rank(L) <= 2), "L = M G' C has rank <= 2 (two motors)"
    f_C = lambda P: homeokinesis_gradient(P, h, u, x, model, reg)[0]  # noqa: E731
    f_h = lambda P: homeokinesis_gradient(C, P, u, x, model, reg)[0]  # noqa: E731
    np.testing.assert_allclose(gC, _fd(f_C, C), rtol=2e-5, atol=1e-6 * np.abs(gC).max())
    np.testing.assert_allclose(gh, _fd(f_h, h), rtol=2e-5, atol=1e-6 * np.abs(gh).max())


def test_time_loop_error_is_the_reconstruction_error() -> None:
    """For square invertible L and reg -> 0, E = |L^-1 xi|^2: the error of x_t reconstructed backwards."""
    model = _model(0, 2)
    C, h, u, x = _problem(2)
    E, _, _, L = homeokinesis_gradient(C, h, u, x, model, 1e-12)
    y = np.tanh(np.einsum("rij,rj->ri", C, u) + h)
    xi = x - model_terms(model, y).psi
    v = np.linalg.solve(L, xi[:, :, None])[:, :, 0]
    np.testing.assert_allclose(E, (v * v).sum(axis=1), rtol=1e-6)


def test_params_errors_name_the_parameter() -> None:
    with pytest.raises(ValueError, match=re.escape("ctrl_reg must be a finite number > 0, got 0")):
        LearningParams(ctrl_reg=0)
    with pytest.raises(ValueError, match=re.escape("ctrl_delay must be 0 or 1, got 2")):
        LearningParams(ctrl_delay=2)
    with pytest.raises(ValueError, match=re.escape("ctrl_eps must be a number in [0, 10], got -1")):
        LearningParams(ctrl_eps=-1)
    with pytest.raises(ValueError, match="did you mean 'homeokinesis'"):
        LearningController("homeokinetic")


def _run(rule: str, seeds: list[int], steps: int, strategy: str = "passive", env: str = "TurniLinear-v0"):  # noqa: ANN202
    c = LearningController(rule)
    loop = build_loop(env, c, [strategy] * len(seeds), ["backprop"] * len(seeds), seeds)
    return loop, loop.run(steps, fast=False)


@pytest.mark.parametrize("rule", ["prediction", "homeokinesis"])
def test_same_seed_same_trace_and_batch_independence(rule: str) -> None:
    """A replica's run depends only on its seed: alone or in a batch, twice, bit for bit."""
    _, a = _run(rule, [0, 1, 2], 300, "farlimit")
    _, b = _run(rule, [2], 300, "farlimit")
    _, c = _run(rule, [0, 1, 2], 300, "farlimit")
    np.testing.assert_array_equal(a.y, c.y)
    np.testing.assert_array_equal(a.y[:, 2], b.y[:, 0])
    np.testing.assert_array_equal(a.det[:, 2], b.det[:, 0])


def test_checkpoint_carries_the_controller(tmp_path) -> None:  # noqa: ANN001
    from agents import checkpoint

    loop, _ = _run("homeokinesis", [4, 5], 200)
    path = checkpoint.save(loop, tmp_path / "c.npz")
    with np.load(path, allow_pickle=False) as data:
        assert "controller/C" in data.files and data["controller/C"].shape == (2, 2, 2)
    rest = loop.run(150, fast=False)
    again = checkpoint.load(path)
    assert isinstance(again.controller, LearningController) and again.controller.rule == "homeokinesis"
    np.testing.assert_array_equal(again.run(150, fast=False).y, rest.y)
    np.testing.assert_array_equal(again.controller.C, loop.controller.C)


@pytest.mark.parametrize("rule", ["prediction", "homeokinesis"])
@pytest.mark.parametrize("gradient", ["der", "exact"])
def test_compiled_step_equals_the_numpy_step(rule: str, gradient: str) -> None:
    """agents/learning_kernel.py (two sensors, linear model) agrees with the numpy gradients."""
    model = _model(0, 2)
    C, h, u, x = _problem(2)
    p = LearningParams(ctrl_gradient=gradient, ctrl_eps=0.5, ctrl_eps_h=0.3, ctrl_clip=1.0)
    a, b = LearningController(rule, p), LearningController(rule, p)
    for c in (a, b):
        c.reset(range(R), x)
        c.C, c.h, c.u = C.copy(), h.copy(), u.copy()
    a.learn(model, x)
    b.learn_numpy(model, x)
    assert not np.allclose(a.C, C), "the step must change C"
    np.testing.assert_allclose(a.C, b.C, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(a.h, b.h, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(a.last_error, b.last_error, rtol=1e-10)
