"""The compiled per-step path (agents.fast_step.StepAgent) on any body: bit-identical to the reference loop
for 1, 2, 3 and 6 motors, the linear model, the ``action+obs`` MLP and the residual model, every strategy
(with and without the gate) and every rule (backmodel-query included); on our robots and Gymnasium
envs; deterministic; chosen by default where it applies."""

from __future__ import annotations

import numpy as np
import pytest

from agents import fast, fast_step
from agents.controllers import make_controller
from agents.learning import LearningController
from agents.loop import build_loop
from agents.params import ModelParams
from agents.strategies import STRATEGIES, StrategyParams
from agents.types import Trace
from worldmodels import RULES

R = 2 * len(STRATEGIES)  # every strategy, the second half with the gate; the rules cycle (interleaved groups)
STRATS = [STRATEGIES[i % len(STRATEGIES)] for i in range(R)]
LEARNERS = [RULES[i % len(RULES)] for i in range(R)]
SP = [StrategyParams(rho=0.05, limit=3, beta=0.05, gate=i >= len(STRATEGIES)) for i in range(R)]
MODELS = {
    "linear": ModelParams(),
    "mlp-action+obs": ModelParams(hidden=5, model_inputs="action+obs"),
    "residual": ModelParams(hidden=4, model_inputs="action+obs", residual=True),
}


def _equal(a: Trace, b: Trace) -> None:
    assert a.arrays().keys() == b.arrays().keys()
    for key, value in a.arrays().items():
        np.testing.assert_array_equal(value, b.arrays()[key], err_msg=key)


def _pair(env_of, controller="turni", model=None, seeds=None, **kw):  # noqa: ANN001, ANN202
    seeds = list(range(R)) if seeds is None else seeds
    n = len(seeds)
    return tuple(
        build_loop(env_of(), controller, STRATS[:n], LEARNERS[:n], seeds, SP[:n], model, **kw)
        for _ in range(2)
    )


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize(("n", "m"), [(1, 1), (2, 2), (3, 3), (6, 6), (3, 5)])
def test_per_step_kernel_is_bit_identical_to_the_reference_loop(n: int, m: int, model: str) -> None:
    a, b = _pair(lambda: fast_step.CheckWorld(R, n, m), make_controller("turni", n_motors=n), MODELS[model])
    _equal(a.run(300, fast=True), b.run(300, fast=False))
    np.testing.assert_array_equal(a.model.weights(), b.model.weights())
    for name in ("counter", "off", "_rho_adapt"):
        np.testing.assert_array_equal(getattr(a.strategy, name), getattr(b.strategy, name))
    _equal(a.run(100, fast=False), b.run(100, fast=True))  # and on in the other path
    assert a.diverged.tolist() == b.diverged.tolist() and a.t == b.t == 400


def test_nine_motors_take_numpys_pairwise_sum_of_the_shift_norm() -> None:
    """From 8 motors on, numpy sums |v|^2 pairwise (8 partial sums): the kernel does the same."""
    a, b = _pair(
        lambda: fast_step.CheckWorld(4, 9, 9), make_controller("turni", n_motors=9), seeds=[0, 1, 2, 3]
    )
    _equal(a.run(200, fast=True), b.run(200, fast=False))


@pytest.mark.parametrize("model", ["mlp-action+obs", "residual"])
def test_turni_ir_with_sensors_recorded(model: str) -> None:
    a, b = _pair(lambda: "TurniIR-v0", model=MODELS[model], seeds=[0, 1, 2])
    a.record_sensors = b.record_sensors = True
    _equal(a.run(80, fast=True), b.run(80, fast=False))


def test_a_policy_and_braitenberg_on_the_physical_robots() -> None:
    policy = make_controller(lambda obs: np.tile([0.5, 0.3], (len(obs), 1)).astype(np.float32))
    a, b = _pair(lambda: "Turni-v0", policy, ModelParams(hidden=4), seeds=[0, 1])
    _equal(a.run(60, fast=True), b.run(60, fast=False))
    a, b = _pair(lambda: "TurniIR-v0", "braitenberg", MODELS["mlp-action+obs"], seeds=[3, 4])
    _equal(a.run(60, fast=True), b.run(60, fast=False))


def test_gym_bodies_with_episode_ends() -> None:
    """Pendulum-v1 (1 motor, 200-step episodes: ends reset that replica, the model learns on)."""
    a, b = _pair(lambda: "Pendulum-v1", "sine", MODELS["mlp-action+obs"], seeds=[0, 1, 2])
    got = a.run(450, fast=True)
    assert got.done is not None and got.done.sum() == 6
    _equal(got, b.run(450, fast=False))


@pytest.mark.parametrize("env", ["Reacher-v5", "HalfCheetah-v5"])
def test_mujoco_bodies(env: str) -> None:
    pytest.importorskip("mujoco")
    a, b = _pair(lambda: env, model=MODELS["mlp-action+obs"], seeds=[0, 1, 2])
    _equal(a.run(60, fast=True), b.run(60, fast=False))


def test_same_seed_same_trace_and_a_replica_equals_its_seed_alone() -> None:
    world = lambda: fast_step.CheckWorld(3, 3, 4)  # noqa: E731
    model = MODELS["residual"]
    one, two = (
        build_loop(world(), "turni", "farlimit", "backmodel", [5, 6, 7], model_params=model) for _ in "ab"
    )
    first = one.run(200, fast=True)
    _equal(first, two.run(200, fast=True))
    other = build_loop(world(), "turni", "farlimit", "backmodel", [8, 6, 7], model_params=model).run(200)
    assert not np.array_equal(first.det[:, 0], other.det[:, 0])
    np.testing.assert_array_equal(first.det[:, 1:], other.det[:, 1:])


def test_the_default_takes_the_per_step_kernel_where_it_applies(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []
    call = fast_step.StepAgent.__call__

    def counted(self, i, *args):  # noqa: ANN001, ANN202
        calls.append(i)
        return call(self, i, *args)

    monkeypatch.setattr(fast_step.StepAgent, "__call__", counted)
    build_loop("TurniIR-v0", "turni", "middle", "backmodel", [0], model_params=MODELS["residual"]).run(20)
    assert calls == list(range(1, 20))  # t = 0 (nothing learnt yet) is the reference step
    calls.clear()
    build_loop("TurniIR-v0", "turni", "middle", "backmodel", [0]).run(20, fast=False)
    assert calls == []
    learning = build_loop("TurniLinear-v0", LearningController("prediction"), "passive", "backprop", [0])
    learning.run(20)  # the learnt controller steps inside the step: the reference loop
    assert calls == []
    with pytest.raises(ValueError, match="the fast path needs a controller that does not learn"):
        learning.run(5, fast=True)


def test_the_python_api_says_compiling_once_when_the_per_step_kernel_compiles(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A first compile of the per-step kernel inside loop.run (a fresh dispatcher of its own code, no
    disk cache: it compiles on its first call, ~10 s) says the notice on stderr, once per process."""
    import numba

    build_loop(fast_step.CheckWorld(1, 3, 3), "turni", "middle", "backmodel", [0]).run(
        5
    )  # the rest is loaded
    capsys.readouterr()
    monkeypatch.setattr(fast, "_said", [])
    fresh = numba.njit(nogil=True, error_model="numpy")(fast_step._step_kernel.py_func)
    monkeypatch.setattr(fast_step, "_step_kernel", fresh)
    build_loop(fast_step.CheckWorld(1, 3, 3), "turni", "middle", "backmodel", [0]).run(5)
    assert fresh.signatures  # it did compile, in the run
    build_loop(fast_step.CheckWorld(1, 3, 3), "turni", "middle", "backmodel", [0]).run(5)
    assert capsys.readouterr().err.count("compiling (once)") == 1


class _Breaks(fast_step.CheckWorld):
    """A CheckWorld whose replica 1 answers with NaN from step 40 on (a foreign env going bad)."""

    def step(self, y: np.ndarray) -> tuple[np.ndarray, None]:
        x, _ = super().step(y)
        self.k = getattr(self, "k", 0) + 1
        if self.k >= 40:
            x[1] = np.nan
        return x, None


def test_a_replica_whose_world_goes_non_finite_is_marked_diverged_and_the_others_go_on() -> None:
    a, b = _pair(lambda: _Breaks(3, 3, 3), model=MODELS["mlp-action+obs"], seeds=[0, 1, 2])
    got = a.run(100, fast=True)
    _equal(got, b.run(100, fast=False))
    assert a.diverged.tolist() == [False, True, False]
    assert np.all(got.y[41:, 1] == 0.0) and np.isfinite(got.det[:, [0, 2]]).all()
