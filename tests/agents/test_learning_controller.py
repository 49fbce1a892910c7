"""The learnt controller y = tanh(C x + h): both gradients against finite differences, determinism,
checkpoints, the behaviour measures and a regime test of homeokinesis on TurniLinear-v0."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest

from agents.learning import (
    LearningController,
    LearningParams,
    OwnModel,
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
    with pytest.raises(
        ValueError, match=re.escape("ctrl_init must be uniform:s or identity:c with a number")
    ):
        LearningParams(ctrl_init="eye:1")
    with pytest.raises(ValueError, match="did you mean 'own-a'"):
        LearningParams(ctrl_model="own_a")
    assert LearningParams(ctrl_init=0.3).ctrl_init == "uniform:0.3"  # a float of an old checkpoint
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


# -- behaviour measures ----------------------------------------------------------------------------------
def test_behaviour_measures_on_known_traces() -> None:
    """Modes, switching, entropy, autocorrelation and coverage on traces whose answers are known."""
    from agents import behaviour
    from agents.types import Trace

    S = 400
    tr = Trace.empty(S, 3, pose=True)
    for name in ("det", "shift_norm", "threshold", "error"):
        getattr(tr, name)[:] = 0.5
    tr.active[:] = False
    alt = np.where(np.arange(S) % 2 == 0, 0.8, -0.8)
    tr.forward[:, 0], tr.turn[:, 0] = 0.6, 0.0  # replica 0: straight forward all the time
    tr.forward[:, 1], tr.turn[:, 1] = alt, 0.0  # replica 1: jitters forward-backward every step
    tr.forward[:, 2], tr.turn[:, 2] = 0.0, 0.0  # replica 2: at rest
    tr.y[:, 0] = 0.6
    tr.y[:, 1] = alt[:, None]
    tr.y[:, 2] = 0.0
    side = np.linspace(-0.45, 0.45, S)
    tr.pose[:, :, 0], tr.pose[:, :, 1], tr.pose[:, :, 2] = side[:, None], 0.0, 0.0
    m = behaviour.measure(tr, window=slice(0, S), arena_size=1.0)
    np.testing.assert_allclose(m["forward"], [1.0, 0.5, 0.0])
    np.testing.assert_allclose(m["backward"], [0.0, 0.5, 0.0])
    np.testing.assert_allclose(m["rest"], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(m["switching"], [0.0, 1.0, 0.0])
    np.testing.assert_allclose(m["entropy"], [0.0, 1.0, 0.0])  # one cell, two equal cells, one cell
    np.testing.assert_allclose(m["autocorr"], [0.0, -(S - 1) / S, 0.0])  # the lag-1 sum has S - 1 terms
    np.testing.assert_allclose(m["var_y"], [0.0, 0.64, 0.0])
    np.testing.assert_allclose(m["coverage"], [0.1, 0.1, 0.1])  # one row of 10 cells of the 10 x 10 grid
    assert list(m["regime"]) == ["quiet", "active", "dead"]


def test_saturated_regime() -> None:
    from agents.behaviour import regime

    assert list(regime(np.array([0.99, 0.5, 0.05]), np.array([0.0, 0.2, 0.0]))) == [
        "saturated",
        "active",
        "dead",
    ]


# -- what emerges (seeds 200.., not the seeds the defaults were chosen on) ----------------------------------
def test_regimes_homeokinesis_active_prediction_dies_out() -> None:
    """From tabula rasa on TurniLinear-v0 (passive/BACKPROP, 5,000 steps, 8 fresh seeds): homeokinesis
    drives most loops into the active regime with |C| above 1 (the loop's edge); the prediction rule
    lets C die out in every seed. (The full-length rates over 25 seeds: the bootstrap chapter.)"""
    from agents import behaviour

    seeds = list(range(200, 208))
    loop, tr = _run("homeokinesis", seeds, 5000)
    m = behaviour.measure(tr, loop.controller.record())
    active = m["regime"] == "active"
    assert active.mean() >= 0.75, f"homeokinesis regimes {m['regime']}, |y| {m['mean_abs_y']}"
    assert np.all(m["c_gain"][active] > 1.0), f"|C| should exceed 1 where active, got {m['c_gain']}"
    loop, tr = _run("prediction", seeds, 5000)
    m = behaviour.measure(tr, loop.controller.record())
    assert list(m["regime"]) == ["dead"] * len(seeds), (
        f"prediction regimes {m['regime']}, |y| {m['mean_abs_y']}"
    )
    assert np.all(m["c_gain"] < 0.3), f"prediction: C should shrink from 0.1-scale, got |C| {m['c_gain']}"


def test_turni_v0_and_mlp_model_run() -> None:
    """The learnt controller on the pymunk robot and with the MLP model (the numpy path): finite,
    the record's shapes, wall contacts counted by the world."""
    c = LearningController("homeokinesis")
    loop = build_loop(
        "Turni-v0", c, ["farlimit"] * 2, ["backmodel"] * 2, [0, 1], model_params=ModelParams(hidden=4)
    )
    tr = loop.run(200, fast=False)
    rec = c.record()
    assert rec.C.shape == (2, 2, 2, 2) and rec.W.shape == (2, 2, 2, 2), (rec.C.shape, rec.W.shape)
    assert np.isfinite(tr.y).all() and np.isfinite(c.C).all()
    assert loop.world.contacts.shape == (2,) and (loop.world.contacts >= 0).all()


# -- Rerun and the command line -------------------------------------------------------------------------
def test_rerun_matrix_views_read_back(tmp_path) -> None:  # noqa: ANN001
    from rerun.chunk import RrdReader

    from agents.rerun_log import RerunLog, log_controller, read_scalars

    loop, tr = _run("homeokinesis", [0], 600)
    rec = loop.controller.record()
    log = RerunLog("save", tmp_path / "c.rrd")
    log.log_trace(tr)
    log_controller(log, rec)
    log.close()
    series = read_scalars(tmp_path / "c.rrd")
    np.testing.assert_array_equal(series["controller/c_gain"][0], rec.steps)
    np.testing.assert_allclose(series["controller/c_gain"][1], rec.c_gain[:, 0])
    tensors = {}
    for chunk in RrdReader(str(tmp_path / "c.rrd")).stream().to_chunks():
        batch = chunk.to_record_batch()
        if "Tensor:data" in batch.schema.names:
            tensors.setdefault(str(chunk.entity_path).lstrip("/"), 0)
            tensors[str(chunk.entity_path).lstrip("/")] += batch.num_rows
    assert tensors == {"controller/C": len(rec.steps), "model/W": len(rec.steps)}, tensors


def test_cli_run_with_a_learnt_controller_and_resume(tmp_path) -> None:  # noqa: ANN001
    import subprocess
    import sys

    def turni(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "turni_lab", *args], capture_output=True, text=True, timeout=300
        )

    ck = tmp_path / "c.npz"
    flags = ["--strategy", "passive", "--learner", "backprop", "--steps", "300", "--ctrl-reg", "0.02"]
    done = turni("run", "--controller", "homeokinesis", *flags, "--no-progress", "--checkpoint", str(ck))
    assert done.returncode == 0, done.stderr
    assert "learnt controller (last quarter): regime" in done.stdout
    again = turni("run", "--resume", str(ck), "--steps", "100", "--no-progress")
    assert again.returncode == 0 and "steps 300..399" in again.stdout, again.stdout + again.stderr
    bad = turni("run", "--controller", "homeokinesis", "--ctrl-delay", "3", "--steps", "10")
    assert bad.returncode == 2 and "ctrl_delay must be 0 or 1, got 3" in bad.stderr, bad.stderr


def test_a_model_of_actions_and_sensors_runs_with_the_world_signal() -> None:
    """With ``ctrl_model = world`` and model_inputs = action+obs (psi(y, x), the MLP analogue of
    A y + S x + b) the controller learns through d psi / d x as well: finite, C moves."""
    c = LearningController("homeokinesis", LearningParams(ctrl_model="world"))
    loop = build_loop("TurniLinear-v0", c, ["passive"] * 2, ["backprop"] * 2, [0, 1],
                      model_params=ModelParams(model_inputs="action+obs", hidden=3))  # fmt: skip
    tr = loop.run(200, fast=False)
    assert np.isfinite(tr.y).all() and np.isfinite(c.C).all()
    assert not np.allclose(c.C, 0.1 * np.eye(2)), "C must learn"


def test_infra_red_robot_ten_sensors() -> None:
    """TurniIR-v0 (2 wheel + 8 IR sensors): C is 2 x 10, the model's W 10 x 2 (the numpy path)."""
    c = LearningController("homeokinesis", LearningParams(ctrl_record=50))
    loop = build_loop("TurniIR-v0", c, ["passive"] * 2, ["backprop"] * 2, [0, 1])
    tr = loop.run(150, fast=False)
    rec = c.record()
    assert rec.C.shape == (3, 2, 2, 10) and rec.W.shape == (3, 2, 10, 2), (rec.C.shape, rec.W.shape)
    assert np.isfinite(tr.y).all() and np.isfinite(c.C).all() and np.isfinite(rec.loop_gain[1:]).all()


# -- issue 21: Sox's model (A y + S x + b), any number of motors, the compiled kernel --------------------
def _own(m: int, n: int, extended: bool = True, seed: int = 5) -> OwnModel:
    rng = np.random.default_rng(seed)
    own = OwnModel(R, m, n, extended)
    own.A = own.A + rng.normal(0, 0.5, own.A.shape)
    if extended:
        own.S = own.S + rng.normal(0, 0.3, own.S.shape)
        own.b = rng.normal(0, 0.3, own.b.shape)
    return own


def _problem_m(m: int, n: int, seed: int = 1) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    return (rng.normal(0, 0.7, (R, m, n)), rng.normal(0, 0.3, (R, m)), rng.normal(0, 0.8, (R, n)),
            rng.normal(0, 0.8, (R, n)), rng.normal(0, 0.8, (R, n)))  # fmt: skip


def _world_xy(hidden: int, m: int, n: int) -> WorldModel:
    """A world model of (y, x) -> x (model_inputs action+obs) with weights far from tabula rasa."""
    return WorldModel(["backprop"] * R, ModelParams(hidden=hidden, init="0.8", model_inputs="action+obs"),
                      replica_rngs(range(R)), n_obs=n, n_motors=m)  # fmt: skip


@pytest.mark.parametrize(("m", "n"), [(2, 2), (3, 5), (2, 10)])
@pytest.mark.parametrize("which", ["own", "own-a", "world-linear-xy", "world-mlp-xy"])
@pytest.mark.parametrize("delay", [0, 1])
def test_gradients_with_the_sensor_term_match_finite_differences(
    m: int, n: int, which: str, delay: int
) -> None:
    """L = M G' C + S (Sox's timing) or M G' C (delay 1, psi's x is not the controller's input):
    the exact and Der's gradients against central differences, for m != 2 motors too."""
    model: Any = (_own(m, n, which == "own") if which.startswith("own")
                  else _world_xy(0 if "linear" in which else 4, m, n))  # fmt: skip
    C, h, u, x, xm = _problem_m(m, n)
    xm_arg = None if delay == 0 else xm
    E, gC, gh, L = homeokinesis_gradient(C, h, u, x, model, 0.05, xm=xm_arg)
    f_C = lambda P: homeokinesis_gradient(P, h, u, x, model, 0.05, xm=xm_arg)[0]  # noqa: E731
    f_h = lambda P: homeokinesis_gradient(C, P, u, x, model, 0.05, xm=xm_arg)[0]  # noqa: E731
    np.testing.assert_allclose(gC, _fd(f_C, C), rtol=2e-5, atol=1e-6 * np.abs(gC).max())
    np.testing.assert_allclose(gh, _fd(f_h, h), rtol=2e-5, atol=1e-6 * np.abs(gh).max())
    _, gCp, ghp = prediction_gradient(C, h, u, x, model, xm if delay else u)
    fp = lambda P: prediction_gradient(P, h, u, x, model, xm if delay else u)[0]  # noqa: E731
    np.testing.assert_allclose(gCp, _fd(fp, C), rtol=2e-5, atol=1e-6 * np.abs(gCp).max())
    if delay == 0 and which != "own-a":  # the loop Jacobian is d x_t / d x_{t-1} through y and directly
        y = np.tanh(np.einsum("rij,rj->ri", C, u) + h)
        J = np.empty((R, n, n))
        for k in range(n):
            up, um = u.copy(), u.copy()
            up[:, k] += 1e-6
            um[:, k] -= 1e-6
            yp = np.tanh(np.einsum("rij,rj->ri", C, up) + h)
            ym = np.tanh(np.einsum("rij,rj->ri", C, um) + h)
            J[:, :, k] = (model_terms(model, yp, up).psi - model_terms(model, ym, um).psi) / 2e-6
        np.testing.assert_allclose(L, J, rtol=1e-5, atol=1e-7)
        assert y.shape == (R, m)


@pytest.mark.parametrize(("m", "n"), [(2, 2), (3, 5), (2, 10)])
@pytest.mark.parametrize("ctrl_model", ["own", "own-a", "world"])
@pytest.mark.parametrize("rule", ["prediction", "homeokinesis"])
@pytest.mark.parametrize(("gradient", "delay"), [("der", 0), ("exact", 0), ("der", 1)])
def test_compiled_step_equals_the_numpy_step_any_size(m: int, n: int, ctrl_model: str, rule: str,
                                                      gradient: str, delay: int) -> None:  # fmt: skip
    """agents/learning_kernel.py (any m, n; the own model's step too) agrees with the numpy functions."""
    world = _model(0, n) if m == 2 else WorldModel(["backprop"] * R, ModelParams(hidden=0, init="0.8"),
                                                    replica_rngs(range(R)), n_obs=n, n_motors=m)  # fmt: skip
    C, h, u, x, xm = _problem_m(m, n)
    y_sent = np.random.default_rng(9).uniform(-1, 1, (R, m))
    p = LearningParams(ctrl_gradient=gradient, ctrl_eps=0.5, ctrl_eps_h=0.3, ctrl_clip=1.0, ctrl_delay=delay,
                       ctrl_model=ctrl_model, ctrl_eps_a=0.3)  # fmt: skip
    a, b = LearningController(rule, p), LearningController(rule, p)
    for c in (a, b):
        c.reset(range(R), x, n_motors=m)
        c.C, c.h, c.u, c.xm = C.copy(), h.copy(), u.copy(), (u if delay == 0 else xm).copy()
        if c.own is not None:
            c.own.load_state_dict(_own(m, n, ctrl_model == "own").state_dict())
    a.learn(world, x, y_sent)
    b.learn_numpy(world, x, y_sent)
    assert not np.allclose(a.C, C), "the step must change C"
    np.testing.assert_allclose(a.C, b.C, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a.h, b.h, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a.last_error, b.last_error, rtol=1e-9)
    if a.own is not None:
        assert b.own is not None
        for k in ("A", "S", "b"):
            np.testing.assert_allclose(getattr(a.own, k), getattr(b.own, k), rtol=1e-12, atol=1e-14)


def test_identity_init_and_sox_timing() -> None:
    """identity:c gives C_0 = c I on the wheel columns; with delay 0 the command of step t reads x_t."""
    c = LearningController("homeokinesis", LearningParams(ctrl_init="identity:0.4", ctrl_delay=0))
    obs = np.arange(2 * 10, dtype=float).reshape(2, 10) / 40
    c.reset([0, 1], obs, n_motors=2)
    np.testing.assert_array_equal(c.C[1], 0.4 * np.eye(2, 10))
    x1 = obs[::-1].copy()
    np.testing.assert_allclose(c(1, x1), np.tanh(0.4 * x1[:, :2]))
    d = LearningController("homeokinesis", LearningParams(ctrl_init="identity:0.4", ctrl_delay=1))
    d.reset([0, 1], obs, n_motors=2)
    d(0, obs)
    np.testing.assert_allclose(d(1, x1), np.tanh(0.4 * obs[:, :2]))  # delay 1: x_{t-1}
