"""TurniLinear-v0 (eq. 6.1): noise statistics, saturation, vector == single envs, determinism, bad input."""

from __future__ import annotations

import math
import re

import gymnasium as gym
import numpy as np
import pytest

import turni_env
from turni_env import TurniLinearEnv, TurniLinearParams, TurniLinearVectorEnv


def _noise_samples(num_envs: int, steps: int, **kwargs) -> np.ndarray:
    """Observations under zero commands, ``(steps, num_envs, 2)``: pure noise xi (A y = 0)."""
    env = TurniLinearVectorEnv(num_envs=num_envs, **kwargs)
    obs = [env.reset(seed=11)[0]]
    zeros = np.zeros((num_envs, 2))
    obs += [env.step(zeros)[0] for _ in range(steps - 1)]
    return np.asarray(obs, dtype=np.float64)


@pytest.mark.parametrize("noise", ["gaussian", "uniform"])
@pytest.mark.parametrize("tau", [1.0, 5.0])
def test_noise_has_the_configured_variance_and_autocorrelation(noise: str, tau: float) -> None:
    sigma = 0.1
    X = _noise_samples(100, 2000, noise=noise, sigma=sigma, tau=tau)  # 200k samples per channel
    # relative s.e. of the variance ~ sqrt(2 (1 + a^2) / ((1 - a^2) n)) <= 0.7 %: 5 % is > 7 s.e.
    assert np.var(X) == pytest.approx(sigma**2, rel=0.05)
    assert abs(np.mean(X)) < 0.03 * sigma  # s.e. of the mean <= sigma / sqrt(44000) ~ 0.005 sigma
    a = 1.0 - 1.0 / tau
    Z = X - X.mean()
    for lag in (1, 2, 3):
        rho = np.mean(Z[lag:] * Z[:-lag]) / np.mean(Z * Z)
        assert rho == pytest.approx(a**lag, abs=0.02), f"lag {lag}: autocorrelation {rho}, expected {a**lag}"
    channel_corr = np.mean(Z[..., 0] * Z[..., 1]) / np.mean(Z * Z)
    assert abs(channel_corr) < 0.02  # the two wheel sensors have independent noise
    if noise == "uniform" and tau == 1.0:  # white uniform noise is uniform on [-sqrt(3) sigma, sqrt(3) sigma]
        assert np.max(np.abs(X)) <= math.sqrt(3) * sigma + 1e-6
        assert np.max(np.abs(X)) > 0.98 * math.sqrt(3) * sigma


def test_noise_free_world_is_a_times_saturated_command() -> None:
    A = ((0.9, -0.2), (0.3, 1.1))
    env = TurniLinearEnv(A=A, sigma=0.0)
    obs, _ = env.reset(seed=0)
    assert np.array_equal(obs, np.zeros(2, dtype=np.float32))  # x_0 = xi_0 = 0 at rest
    for y in ([0.5, -0.25], [3.0, -7.0], [-1.0, 1.0]):
        obs, reward, terminated, truncated, info = env.step(np.array(y, dtype=np.float32))
        expected = np.asarray(A) @ np.clip(y, -1.0, 1.0)  # eq. 6.1 with commands saturated at +-1
        np.testing.assert_allclose(obs, expected, rtol=1e-6)
        assert (reward, terminated, truncated, info) == (0.0, False, False, {})


def test_observation_space_holds_every_observation() -> None:
    env = gym.make("TurniLinear-v0", noise="gaussian", sigma=0.3)
    assert env.observation_space.high[0] == pytest.approx(1.0 + 10 * 0.3)
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(2000):
        assert env.observation_space.contains(obs)
        obs = env.step(rng.uniform(-3, 3, 2).astype(np.float32))[0]
    venv = TurniLinearVectorEnv(num_envs=8, sensor_range=1.2, sigma=0.3)
    obs, _ = venv.reset(seed=2)
    for _ in range(500):
        assert venv.observation_space.contains(obs)
        obs = venv.step(rng.uniform(-3, 3, (8, 2)))[0]
    assert np.max(np.abs(obs)) == pytest.approx(1.2)  # saturated sensors


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"noise": "uniform", "tau": 4.0, "sigma": 0.2, "A": "0.9,-0.2,0.3,1.1"}],
    ids=["default", "coloured-uniform-A"],
)
def test_vector_env_equals_sync_vector_env_of_single_envs(kwargs: dict) -> None:
    N, T = 5, 7  # episodes of 7 steps: autoresets every 8th step; 1500 steps cross noise blocks
    native = gym.make_vec(
        "TurniLinear-v0", num_envs=N, vectorization_mode="vector_entry_point", max_episode_steps=T, **kwargs
    )
    sync = gym.vector.SyncVectorEnv([lambda: gym.make("TurniLinear-v0", max_episode_steps=T, **kwargs)] * N)
    o1, i1 = native.reset(seed=123)
    o2, i2 = sync.reset(seed=123)
    assert np.array_equal(o1, o2) and i1 == i2 == {}
    rng = np.random.default_rng(5)
    for t in range(1500):
        actions = rng.uniform(-1.5, 1.5, (N, 2)).astype(np.float32)
        r1, r2 = native.step(actions), sync.step(actions)
        for name, a, b in zip(("obs", "reward", "terminated", "truncated"), r1[:4], r2[:4], strict=True):
            assert a.dtype == b.dtype and np.array_equal(a, b), f"step {t}: {name} differs: {a} vs {b}"
        assert r1[4] == r2[4] == {}
        assert bool(r1[3].all()) == ((t + 1) % (T + 1) == T)


@pytest.mark.parametrize("noise_block", [None, 7])
def test_vector_env_equals_n_single_envs_seeded_s_plus_i(noise_block: int | None) -> None:
    N = 4  # noise_block 7: the vector env draws its noise in other chunks than the single envs (1024)
    venv = TurniLinearVectorEnv(num_envs=N, tau=3.0, noise_block=noise_block)
    singles = [TurniLinearEnv(tau=3.0) for _ in range(N)]
    obs = venv.reset(seed=40)[0]
    assert np.array_equal(obs, np.stack([env.reset(seed=40 + i)[0] for i, env in enumerate(singles)]))
    rng = np.random.default_rng(1)
    for _ in range(1100):
        actions = rng.uniform(-1, 1, (N, 2))
        obs = venv.step(actions)[0]
        assert np.array_equal(
            obs, np.stack([env.step(a)[0] for env, a in zip(singles, actions, strict=True)])
        )
    seeds = [7, 3, 9, 1]
    obs = venv.reset(seed=seeds)[0]
    assert np.array_equal(
        obs, np.stack([env.reset(seed=s)[0] for env, s in zip(singles, seeds, strict=True)])
    )


def test_same_seed_same_trace_different_seed_different_trace() -> None:
    def trace(seed: int, vector: bool) -> np.ndarray:
        env = (
            gym.make_vec("TurniLinear-v0", num_envs=3, vectorization_mode="vector_entry_point")
            if vector
            else gym.make("TurniLinear-v0", tau=2.0)
        )
        out = [env.reset(seed=seed)[0]]
        shape = (3, 2) if vector else (2,)
        out += [env.step(np.full(shape, 0.5, dtype=np.float32))[0] for _ in range(50)]
        return np.asarray(out)

    for vector in (False, True):
        assert np.array_equal(trace(8, vector), trace(8, vector))
        assert not np.array_equal(trace(8, vector), trace(9, vector))


def test_registration_and_direct_construction_without_episode_limit() -> None:
    assert gym.spec("TurniLinear-v0").max_episode_steps == turni_env.TURNI_LINEAR_MAX_EPISODE_STEPS == 20000
    assert gym.spec("TurniLinear-v0").vector_entry_point is not None
    venv = gym.make_vec("TurniLinear-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert venv.unwrapped.max_episode_steps == 20000
    direct = TurniLinearVectorEnv(num_envs=2)  # agent runs: no truncation at all
    direct.reset(seed=0)
    actions = np.zeros((2, 2))
    assert not any(direct.step(actions)[3].any() for _ in range(25000))


def test_step_does_not_modify_the_callers_actions() -> None:
    venv = TurniLinearVectorEnv(num_envs=2, sigma=0.0)
    venv.reset(seed=0)
    actions = np.array([[2.0, -3.0], [0.5, 0.25]])
    obs = venv.step(actions)[0]
    assert np.array_equal(actions, [[2.0, -3.0], [0.5, 0.25]])
    assert np.array_equal(obs, np.float32([[1.0, -1.0], [0.5, 0.25]]))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"sigma": -0.1}, "sigma must be a finite number >= 0, got -0.1"),
        ({"tau": 0.5}, "tau must be a finite number >= 1 (control steps; 1 = white noise), got 0.5"),
        (
            {"noise": "gausian"},
            "noise must be one of ['gaussian', 'uniform'], got 'gausian' (did you mean 'gaussian'?)",
        ),
        ({"A": (1.0, 2.0, 3.0)}, "A must be a 2x2 matrix (or 4 numbers, row-major), got shape (3,)"),
        ({"A": "1,0,x,1"}, "A must be 4 comma-separated numbers (row-major 2x2), got '1,0,x,1'"),
        ({"A": ((1.0, float("nan")), (0.0, 1.0))}, "A must be finite, got ((1.0, nan), (0.0, 1.0))"),
        ({"sensor_range": 0.0}, "sensor_range must be a finite number > 0 or None, got 0.0"),
        ({"sigmaa": 0.1}, "unknown parameter 'sigmaa' for TurniLinearParams (did you mean 'sigma'?)"),
        (
            {"render_mode": "human"},
            "render_mode must be None (TurniLinear-v0 has nothing to draw), got 'human'",
        ),
    ],
)
def test_bad_constructor_arguments_raise_clear_errors(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        TurniLinearEnv(**kwargs)
    with pytest.raises(ValueError, match=re.escape(message)):
        TurniLinearVectorEnv(num_envs=2, **kwargs)


def test_bad_actions_raise_clear_errors() -> None:
    env = TurniLinearEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape("action must be finite, got [nan, 0.0]")):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match=re.escape("action must be finite, got [0.0, inf]")):
        env.step([0.0, np.inf])
    with pytest.raises(
        ValueError, match=re.escape("action must have shape (2,) (left, right motor values), got shape (3,)")
    ):
        env.step(np.zeros(3))
    venv = TurniLinearVectorEnv(num_envs=3)
    with pytest.raises(RuntimeError, match=re.escape("call reset() before step()")):
        venv.step(np.zeros((3, 2)))
    venv.reset(seed=0)
    with pytest.raises(
        ValueError, match=re.escape("actions must have shape (3, 2) (num_envs, 2), got shape (2, 3)")
    ):
        venv.step(np.zeros((2, 3)))
    bad = np.zeros((3, 2))
    bad[1, 0] = np.nan
    with pytest.raises(
        ValueError, match=re.escape("actions must be finite, got non-finite values in rows [1]")
    ):
        venv.step(bad)
    with pytest.raises(ValueError, match=re.escape("num_envs must be an integer >= 1, got 0")):
        TurniLinearVectorEnv(num_envs=0)
    with pytest.raises(
        ValueError,
        match=re.escape("seed must be an int, None or a list of num_envs=3 seeds, got a list of length 2"),
    ):
        venv.reset(seed=[1, 2])
    assert TurniLinearParams(A="1,0;0,1").A == (1.0, 0.0, 0.0, 1.0)


def test_draw_noise_continues_the_stream_that_step_would_use() -> None:
    """Eq. 6.1 evaluated with ``draw_noise`` equals stepping the env (the fast loop's contract)."""
    kwargs = {"noise": "uniform", "tau": 5.0, "sigma": 0.1}  # coloured (tau > 1) uniform noise
    stepped = TurniLinearVectorEnv(num_envs=3, **kwargs)
    drawn = TurniLinearVectorEnv(num_envs=3, **kwargs)
    stepped.reset(seed=7)
    drawn.reset(seed=7)
    y = np.full((3, 2), 0.25)
    want = np.stack([stepped.step(y)[0] for _ in range(5)])
    eta = drawn.draw_noise(4)
    got = np.clip(
        y @ np.reshape(drawn.params.A, (2, 2)).T + eta, -drawn.params.obs_high, drawn.params.obs_high
    )
    np.testing.assert_array_equal(got.astype(np.float32), want[:4])
    np.testing.assert_array_equal(drawn.step(y)[0], want[4])  # the clock and the stream moved on by 4
    limited = TurniLinearVectorEnv(num_envs=1, max_episode_steps=3)
    limited.reset(seed=0)
    with pytest.raises(ValueError, match=r"steps=4 would run past max_episode_steps=3"):
        limited.draw_noise(4)


@pytest.mark.parametrize(("noise", "tau"), [("gaussian", 1.0), ("uniform", 1.0), ("gaussian", 3.0)])
def test_draw_noise_across_buffer_refills_equals_stepping(noise: str, tau: float) -> None:
    """White noise is taken from the rest of the buffer, then drawn straight from the Generators: across
    refills (a block of 3 steps) it gives the values ``step`` would use, as the coloured recurrence does."""
    stepped = TurniLinearVectorEnv(num_envs=2, noise=noise, tau=tau, noise_block=3)
    drawn = TurniLinearVectorEnv(num_envs=2, noise=noise, tau=tau, noise_block=3)
    stepped.reset(seed=3)
    drawn.reset(seed=3)
    y = np.zeros((2, 2))  # A y = 0: the observation is the (clipped) noise itself
    want = np.stack([stepped.step(y)[0] for _ in range(9)])
    eta = np.concatenate([drawn.draw_noise(1), drawn.draw_noise(5), drawn.draw_noise(0), drawn.draw_noise(2)])
    h = drawn.params.obs_high
    np.testing.assert_array_equal(np.clip(eta, -h, h).astype(np.float32), want[:8])
    np.testing.assert_array_equal(drawn.step(y)[0], want[8])
