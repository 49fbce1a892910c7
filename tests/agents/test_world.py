"""The loop on any body (issue 18): Gymnasium Box envs of 1, 2 and 6 motors, a user's World class of 3
and 6 motors, episode ends, the det generalisation, and the bad inputs refused before any work."""

from __future__ import annotations

import re
import sys

import gymnasium as gym
import numpy as np
import pytest

from agents.controllers import ControllerParams, make_controller
from agents.loop import build_loop
from agents.model import motor_det
from agents.params import ModelParams
from agents.summary import summarize
from agents.world import GymWorld, World, make_world

MLP = ModelParams(hidden=4, model_inputs="action+obs")


class LinearBody:
    """A user's own world (the agents.world.World protocol): n motors, n sensors, x = A y + noise;
    optional NaN from replica ``bad`` at step ``bad_at``, and episodes of ``episode`` steps."""

    has_pose = False

    def __init__(self, R: int, n: int, bad: int = -1, bad_at: int = -1, episode: int = 0) -> None:
        self.R, self.n_motors, self.n_obs = R, n, n
        self.A = np.eye(n) + 0.3 * np.eye(n, k=1)
        self.bad, self.bad_at, self.episode = bad, bad_at, episode
        self.t = 0
        if episode:
            self.done = np.zeros(R, bool)
            self.reset_obs = np.full((R, n), 0.5)

    def reset(self, seeds):
        self.rngs = [np.random.default_rng(int(s)) for s in seeds]
        return np.zeros((self.R, self.n_obs))

    def step(self, y):
        x = y @ self.A.T + 0.05 * np.stack([g.standard_normal(self.n_obs) for g in self.rngs])
        self.t += 1
        if self.t == self.bad_at:
            x[self.bad] = np.nan
        if self.episode:
            self.done[:] = self.t % self.episode == 0
        return x, None


def test_a_user_world_follows_the_protocol():
    assert isinstance(LinearBody(2, 3), World)


@pytest.mark.parametrize(("env", "motors", "sensors"), [("Pendulum-v1", 1, 3),
                                                       ("MountainCarContinuous-v0", 1, 2)])  # fmt: skip
def test_gym_ids_run_with_the_spaces_motor_and_sensor_counts(env, motors, sensors):
    loop = build_loop(env, "sine", ["passive", "far"], "backmodel", [0, 1], model_params=MLP)
    assert (loop.n_motors, loop.world.n_obs, loop.model.n_in) == (motors, sensors, motors + sensors)
    trace = loop.run(40)
    assert trace.y.shape == (40, 2, motors) and trace.forward is None and trace.done is not None
    assert np.isfinite(trace.det).all() and (np.abs(trace.y) <= 1).all()
    assert (trace.det >= 0).all(), "sensors != motors: det is the product of singular values"


def test_commands_are_scaled_onto_the_action_bounds_in_one_place():
    world = make_world("Pendulum-v1", 3)
    assert isinstance(world, GymWorld)
    np.testing.assert_array_equal(world.to_action(np.array([[-1.0], [0.0], [1.0]]))[:, 0], [-2, 0, 2])


def test_same_seed_same_trace_and_a_replica_equals_its_run_alone():
    a = build_loop("Pendulum-v1", "turni", ["middle", "far"], "backmodel", [3, 4], model_params=MLP).run(60)
    b = build_loop("Pendulum-v1", "turni", ["far"], "backmodel", [4], model_params=MLP).run(60)
    for key, value in b.arrays().items():
        np.testing.assert_array_equal(a.arrays()[key][:, 1:], value, err_msg=key)


def test_a_same_step_vector_env_gives_the_trace_of_single_envs():
    vec = gym.make_vec("Pendulum-v1", 2, vectorization_mode="sync",
                       vector_kwargs={"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP})  # fmt: skip
    a = build_loop(vec, "sine", "far", "backprop", [0, 1], model_params=MLP).run(230)
    b = build_loop("Pendulum-v1", "sine", "far", "backprop", [0, 1], model_params=MLP).run(230)
    assert a.done is not None and a.done[199].all() and a.done.sum() == 2  # Pendulum's TimeLimit: 200
    for key, value in b.arrays().items():
        np.testing.assert_allclose(a.arrays()[key], value, rtol=1e-6, atol=1e-6, err_msg=key)


def test_episode_ends_reset_the_replica_and_the_model_keeps_learning():
    seen = []

    def controller(t, x):
        seen.append(np.array(x))
        return np.zeros((len(x), 2))

    body = LinearBody(2, 2, episode=5)
    loop = build_loop(body, controller, "passive", "backprop", [0, 1])
    w0 = loop.model.weights()
    trace = loop.run(12)
    assert trace.done is not None and np.flatnonzero(trace.done[:, 0]).tolist() == [4, 9]
    np.testing.assert_array_equal(seen[5], np.full((2, 2), 0.5, np.float32))  # the next episode's start
    assert not np.array_equal(loop.model.weights(), w0)


@pytest.mark.parametrize("n", [3, 6])
def test_square_bodies_of_n_motors_take_det_of_the_motor_block(n):
    loop = build_loop(LinearBody(2, n), "sine", ["passive", "middle"], "backmodel", [0, 1])
    trace = loop.run(30)
    assert trace.y.shape == (30, 2, n)
    np.testing.assert_allclose(trace.det[-1], np.linalg.det(loop.model.matrix()), rtol=1e-5)


def test_motor_det_is_det_or_the_product_of_singular_values():
    rng = np.random.default_rng(0)
    for m, n in [(1, 1), (2, 2), (3, 3), (6, 6), (3, 1), (10, 2), (17, 6), (2, 3)]:
        J = rng.normal(size=(4, m, n))
        want = np.linalg.det(J) if m == n else np.prod(np.linalg.svd(J, compute_uv=False), axis=1)
        np.testing.assert_allclose(motor_det(J), want, rtol=1e-10, err_msg=f"{m}x{n}")
    J = rng.normal(size=(4, 10, 2))
    np.testing.assert_allclose(motor_det(J, (0, 1)), np.linalg.det(J[:, :2]), rtol=1e-12)


@pytest.mark.slow
def test_halfcheetah_runs_with_six_motors():
    pytest.importorskip("mujoco")
    loop = build_loop("HalfCheetah-v5", "sine", ["passive", "far"], "backmodel", [0, 1], model_params=MLP)
    assert (loop.n_motors, loop.world.n_obs) == (6, 17)
    trace = loop.run(20)
    assert trace.y.shape == (20, 2, 6) and np.isfinite(trace.det).all()


def test_a_non_finite_observation_marks_that_replica_diverged_and_the_run_goes_on():
    loop = build_loop(LinearBody(2, 3, bad=1, bad_at=5), "sine", "far", "backmodel", [0, 1])
    trace = loop.run(20)
    assert loop.diverged.tolist() == [False, True]
    assert summarize(trace, loop.model.finite()).diverged.tolist() == [False, True]
    alone = build_loop(LinearBody(1, 3), "sine", "far", "backmodel", [0]).run(20)
    np.testing.assert_array_equal(trace.det[:, 0], alone.det[:, 0])
    assert np.isfinite(trace.y).all(), "a diverged replica still gets finite commands"


def test_per_motor_sine_lists():
    params = ControllerParams(amplitude="1,0.5,0.2", period="50,60,70", phase="0,1,2")
    loop = build_loop(LinearBody(1, 3), make_controller("sine", params), "passive", "backprop", [0])
    np.testing.assert_allclose(loop.controller.amplitude, [1, 0.5, 0.2])
    with pytest.raises(
        ValueError, match=re.escape("controller sine drives 3 motors, the world LinearBody has 2")
    ):
        build_loop(LinearBody(1, 2), make_controller("sine", params), "passive", "backprop", [0])


def test_an_sb3_style_policy_answers_in_env_units():
    class Policy:  # predict() answers in Pendulum's torque units, [-2, 2]
        def predict(self, obs, deterministic=True):
            return np.full((len(obs), 1), 2.0), None

    loop = build_loop("Pendulum-v1", make_controller(Policy()), "passive", "backprop", [0])
    assert loop.run(3).y[:, 0, 0].tolist() == [1.0, 1.0, 1.0]


class DictEnv(gym.Env):
    action_space = gym.spaces.Box(-1, 1, (1,))
    observation_space = gym.spaces.Dict({"a": gym.spaces.Box(-1, 1, (1,))})


class ImageEnv(gym.Env):
    action_space = gym.spaces.Box(-1, 1, (1,))
    observation_space = gym.spaces.Box(0, 255, (8, 8, 3), np.uint8)


class UnboundedEnv(gym.Env):
    action_space = gym.spaces.Box(-np.inf, np.inf, (2,))
    observation_space = gym.spaces.Box(-1, 1, (2,))


@pytest.mark.parametrize(
    ("env", "message"),
    [
        ("CartPole-v1", "env CartPole-v1: the loop needs a continuous Box action space, got Discrete"),
        (DictEnv, "env DictEnv: the loop needs a Box observation space, got Dict"),
        (
            ImageEnv,
            "env ImageEnv: the loop needs a float Box observation space of shape (m,), got shape (8, 8, 3)",
        ),
        (UnboundedEnv, "env UnboundedEnv: the action bounds must be finite with low < high"),
        ("Pendulum-v2", "unknown env 'Pendulum-v2'"),
    ],
)
def test_bad_envs_are_refused_before_any_step(env, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        build_loop(env, "sine", "passive", "backprop", [0])


def test_a_next_step_vector_env_and_a_wrong_controller_shape_are_refused():
    vec = gym.make_vec("Pendulum-v1", 1, vectorization_mode="sync")
    with pytest.raises(ValueError, match="autoreset_mode NEXT_STEP answers a command with a reset"):
        build_loop(vec, "sine", "passive", "backprop", [0])
    loop = build_loop("Pendulum-v1", lambda t, x: np.zeros((len(x), 2)), "passive", "backprop", [0])
    with pytest.raises(
        ValueError, match=re.escape("returned commands of shape (1, 2), the world Pendulum-v1 needs (1, 1)")
    ):
        loop.run(1)


def test_the_python_api_says_compiling_once(monkeypatch: pytest.MonkeyPatch):
    import numba

    from agents import fast

    @numba.njit(cache=False)
    def thrice(x):  # a fresh function: its first call compiles
        return 3 * x

    monkeypatch.setattr(fast, "_said", [])
    said: list[str] = []
    with fast.compile_notice(said.append):
        assert thrice(2) == 6
    with fast.compile_notice(said.append):  # once per process
        assert thrice(2.5) == 7.5
    assert said == [fast.COMPILE_MESSAGE] and "compiling (once)" in said[0]


class WrongWidthBody(LinearBody):
    """Declares n sensors but its step answers with n + 1 of them (a user's bug)."""

    def step(self, y):
        return np.zeros((self.R, self.n_obs + 1)), None


@pytest.mark.parametrize("fast", [False, True])
def test_a_world_whose_step_has_the_wrong_shape_is_refused_at_the_first_step(fast):
    loop = build_loop(WrongWidthBody(2, 2), "sine", "far", "backmodel", [0, 1])
    with pytest.raises(
        ValueError,
        match=re.escape("world WrongWidthBody: step returned observations of shape (2, 3), expected (2, 2)"),
    ):
        loop.run(3, fast=fast)


def test_an_incomplete_world_names_what_it_lacks_and_no_seeds_is_refused():
    class NoStep:
        R, n_motors, n_obs, has_pose = 1, 1, 1, False

        def reset(self, seeds):
            return np.zeros((1, 1))

    with pytest.raises(ValueError, match=re.escape("world NoStep: missing step (the agents.world.World")):
        build_loop(NoStep(), "sine", "far", "backmodel", [0])
    with pytest.raises(ValueError, match=re.escape("seeds: expected at least one seed")):
        build_loop(LinearBody(1, 2), "sine", "far", "backmodel", [])


def test_the_hidden_help_gives_the_model_shapes_of_a_foreign_body():
    """ModelParams.hidden's help (turni run --help) said 'an MLP 2-n-2'; on Pendulum-v1 (n = 1 motor,
    m = 3 sensors) the inputs are n, or n + m with action+obs, and the outputs m."""
    import dataclasses

    help_text = {f.name: f.metadata["help"] for f in dataclasses.fields(ModelParams)}["hidden"]
    assert "2-n-2" not in help_text
    assert "in: the n motors (n + m with action+obs), m: the sensors" in help_text
    for inputs, n_in in (("action", 1), ("action+obs", 4)):
        loop = build_loop("Pendulum-v1", "sine", "passive", "backprop", [0],
                          model_params=ModelParams(hidden=5, model_inputs=inputs))  # fmt: skip
        assert (loop.model.n_in, loop.model.n_obs) == (n_in, 3)


def test_an_sb3_model_is_a_controller_as_it_is_and_a_non_controller_is_named():
    """build_loop(env, PPO(...)) stopped at the first step with "'PPO' object is not callable"."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    model = PPO("MlpPolicy", "Pendulum-v1", n_steps=64, batch_size=64, seed=0, device="cpu")
    loop = build_loop("Pendulum-v1", model, "passive", "backprop", [0])
    y = loop.run(5).y[:, 0, 0]
    obs = build_loop("Pendulum-v1", "sine", "passive", "backprop", [0]).obs.astype(np.float32)
    torque = model.predict(obs, deterministic=True)[0][0, 0]
    assert y[0] == pytest.approx(np.clip(torque / 2.0, -1, 1), abs=1e-6), "SB3 answers in env units"
    with pytest.raises(ValueError, match=re.escape("controller must be a name, a callable controller(t, x)")):
        build_loop("Pendulum-v1", 3.0, "passive", "backprop", [0])


def test_gym_packages_says_why_a_module_in_the_current_folder_does_not_import(tmp_path, monkeypatch):
    """The ``turni`` script does not import from the current folder (python -m does): a stranger's
    ``--gym-packages mybody`` beside their mybody.py got only "No module named 'mybody'"."""
    from agents.world import import_gym_packages

    (tmp_path / "turni_review_body.py").write_text("")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    with pytest.raises(ValueError, match=re.escape(
        "--gym-packages: cannot import 'turni_review_body' (No module named 'turni_review_body'); "
        "turni_review_body.py is in the current folder, which the turni command does not import from: "
        "PYTHONPATH=. turni ..., or python -m turni_lab ...")):  # fmt: skip
        import_gym_packages("turni_review_body")
    with pytest.raises(ValueError, match=re.escape("(No module named 'no_such_body')") + "$"):
        import_gym_packages("no_such_body")


def test_a_world_with_episode_ends_but_no_reset_obs_is_refused_before_any_step():
    """It ran until the first episode end and stopped there with an AttributeError."""

    class Episodic(LinearBody):
        def __init__(self) -> None:
            super().__init__(1, 2, episode=5)
            del self.reset_obs

    with pytest.raises(ValueError, match=re.escape("world Episodic: has done but no reset_obs (R, 2)")):
        build_loop(Episodic(), "sine", "far", "backmodel", [0])


def test_a_world_whose_step_returns_only_the_observations_is_named():
    """``return x`` instead of ``return x, None``: R = 2 unpacked the two rows as (obs, pose), R = 3 gave
    Python's 'too many values to unpack'."""

    class ObsOnly(LinearBody):
        def step(self, y):
            return super().step(y)[0]

    for R in (2, 3):
        with pytest.raises(ValueError, match=re.escape(
            "world ObsOnly: step must return (observations (R, n_obs), poses (R, 3) or None), got ndarray"
        )):  # fmt: skip
            build_loop(ObsOnly(R, 2), "sine", "far", "backmodel", list(range(R))).run(2)
