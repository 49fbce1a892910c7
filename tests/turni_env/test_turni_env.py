"""Turni-v0 with real pymunk: free-space kinematics, eq. 6.2 (A = I) by least squares, walls, rendering."""

from __future__ import annotations

import math
import re

import gymnasium as gym
import numpy as np
import pytest

import turni_env
from turni_env import TurniEnv
from turni_env.turni import BODY_RADIUS, WHEEL_BASE

BIG = 20.0  # m: an arena so large that the robot never reaches a wall in these tests ("free space")


def _drive(env: TurniEnv, action: tuple[float, float], steps: int) -> tuple[np.ndarray, dict]:
    for _ in range(steps):
        obs, _, _, _, info = env.step(np.array(action, dtype=np.float32))
    return obs, info


def test_equal_commands_drive_straight() -> None:
    env = TurniEnv(arena_size=BIG, sigma=0.0)
    _, start = env.reset(seed=0, options={"pose": (0.0, 0.0, 0.7)})
    obs, info = _drive(env, (0.8, 0.8), 20)
    assert info["theta"] == pytest.approx(0.7, abs=1e-9)  # heading unchanged
    distance = math.hypot(info["x"], info["y"])
    assert distance == pytest.approx(0.8 * 0.1 * 20 * 0.1, rel=0.02)  # 0.8 * v_max for 2 s
    assert math.atan2(info["y"], info["x"]) == pytest.approx(0.7, abs=1e-6)  # along the heading
    np.testing.assert_allclose(obs, [0.8, 0.8], atol=1e-5)
    assert info["forward_speed"] == pytest.approx(0.08, rel=1e-4) and abs(info["turning_speed"]) < 1e-9


def test_opposite_commands_turn_in_place() -> None:
    env = TurniEnv(arena_size=BIG, sigma=0.0)
    env.reset(seed=0, options={"pose": (0.3, -0.2, 0.0)})
    obs, info = _drive(env, (0.6, -0.6), 30)
    assert info["x"] == pytest.approx(0.3, abs=1e-6) and info["y"] == pytest.approx(-0.2, abs=1e-6)
    omega = -2 * 0.6 * 0.1 / WHEEL_BASE  # rad/s, clockwise
    assert info["turning_speed"] == pytest.approx(omega, rel=1e-4)
    lag = math.remainder(omega * 3.0 - info["theta"], 2 * math.pi) / omega  # s behind the ideal turn
    # chipmunk moves positions with the previous substep's velocity: the pose lags one substep (0.02 s),
    # the motors' acceleration (270 rad/s^2 here) adds ~4 ms
    assert 0.0 < lag < 0.1 / 5 + 0.006
    np.testing.assert_allclose(obs, [0.6, -0.6], atol=1e-5)


def test_least_squares_fit_of_measured_on_commanded_speeds_is_identity() -> None:
    """Eq. 6.2: x = A y + xi with A = I. Tolerance 0.03 per entry: the noise alone gives a standard error
    of sigma / sqrt(n var(y)) = 0.05 / sqrt(600 / 3) ~ 0.004 per entry; the motors' lag is < 1 step."""
    env = TurniEnv(arena_size=BIG, sigma=0.05)
    env.reset(seed=3, options={"pose": (0.0, 0.0, 0.0)})
    rng = np.random.default_rng(4)
    Y = rng.uniform(-1, 1, (600, 2))
    X = np.array([env.step(y.astype(np.float32))[0] for y in Y])
    A_T, *_ = np.linalg.lstsq(Y, X, rcond=None)
    np.testing.assert_allclose(A_T.T, np.eye(2), atol=0.03)


def test_measured_speeds_lag_commands_with_weak_motors() -> None:
    env = TurniEnv(arena_size=BIG, sigma=0.0, motor_force=0.02)  # 0.02 N on 80 g: 0.25 m/s^2
    env.reset(seed=0, options={"pose": (0.0, 0.0, 0.0)})
    first, _ = _drive(env, (1.0, 1.0), 1)
    assert 0.1 < first[0] < 0.5  # measured, not echoed: 0.025 m/s after 0.1 s, a quarter of the command
    later, _ = _drive(env, (1.0, 1.0), 10)
    np.testing.assert_allclose(later, [1.0, 1.0], atol=1e-4)


def test_wall_stops_the_robot_and_measured_speeds_drop() -> None:
    env = TurniEnv(sigma=0.0)  # 1 m arena: wall inner face at x = 0.5
    env.reset(seed=0, options={"pose": (0.3, 0.0, 0.2)})
    obs, info = _drive(env, (1.0, 1.0), 60)
    assert info["wall_contact"]
    assert np.all(obs < 0.3)  # well below the command 1.0
    assert info["x"] <= 0.5 - BODY_RADIUS + 1e-3
    env.reset(seed=0, options={"pose": (0.0, 0.0, 0.0)})
    _, info = _drive(env, (1.0, 1.0), 5)
    assert not info["wall_contact"]


@pytest.mark.parametrize("max_wheel_speed", [0.1, 1.0])
def test_robot_never_leaves_the_arena_and_obs_stay_in_the_space(max_wheel_speed: float) -> None:
    env = gym.make("Turni-v0", max_wheel_speed=max_wheel_speed, obstacles="0.2,0.2,0.1", sigma=0.1)
    obs, info = env.reset(seed=2)
    rng = np.random.default_rng(0)
    # at an impact the body overshoots the wall's face by at most one substep's travel (chipmunk moves
    # positions before it resolves the new contact), then settles at collision_slop (0.1 mm)
    overshoot = max_wheel_speed * 0.1 / 5 + 1e-3
    limit = 0.5 - BODY_RADIUS + overshoot
    contacts = 0
    for t in range(1500):
        action = np.array([1.0, 1.0]) if t % 50 < 40 else rng.uniform(-1, 1, 2)  # mostly full speed ahead
        obs, _, terminated, truncated, info = env.step(action.astype(np.float32))
        assert env.observation_space.contains(obs)
        assert abs(info["x"]) <= limit and abs(info["y"]) <= limit, f"left the arena at step {t}: {info}"
        assert math.hypot(info["x"] - 0.2, info["y"] - 0.2) >= 0.1 + BODY_RADIUS - overshoot
        assert not terminated and truncated == (t == 999)
        contacts += info["wall_contact"]
        if truncated:
            obs, info = env.reset()
    assert contacts > 100  # it did push against walls


def test_forward_task_rewards_progress_and_punishes_contact() -> None:
    env = TurniEnv(sigma=0.0, task="forward")
    env.reset(seed=0, options={"pose": (0.0, 0.0, 0.0)})
    rewards = [env.step(np.float32([0.5, 0.5]))[1] for _ in range(5)]
    assert rewards[-1] == pytest.approx(0.5, rel=1e-4)
    env.reset(seed=0, options={"pose": (0.4, 0.0, 0.0)})
    assert [env.step(np.float32([1.0, 1.0]))[1] for _ in range(20)][-1] == -1.0
    assert TurniEnv(task="none", sigma=0.0).reset(seed=0)[0].tolist() == [0.0, 0.0]


def test_same_seed_same_trace() -> None:
    def trace(seed: int) -> list:
        env = gym.make("Turni-v0", obstacles="0.1,-0.2,0.05", tau=3.0)
        out = [env.reset(seed=seed)]
        rng = np.random.default_rng(1)
        out += [env.step(rng.uniform(-1, 1, 2).astype(np.float32))[::4] for _ in range(200)]
        return [(o.tolist(), i) for o, i in out]

    assert trace(5) == trace(5)
    assert trace(5) != trace(6)


def test_rgb_array_render() -> None:
    env = gym.make("Turni-v0", render_mode="rgb_array", render_size=128, obstacles="0.25,0.25,0.1")
    env.reset(seed=0, options={"pose": (-0.2, 0.0, 0.0)})
    img = env.render()
    assert img.shape == (128, 128, 3) and img.dtype == np.uint8
    robot = sum(np.all(img == colour, axis=-1) for colour in ((40, 90, 200), (20, 20, 20), (250, 250, 250)))
    assert 40 < robot.sum() < 70  # body, wheels and heading line: pi (0.035 m * 128 px / 1.08 m)^2 ~ 54 px
    blue = np.all(img == (40, 90, 200), axis=-1)
    cols = np.nonzero(blue.any(axis=0))[0]
    assert abs(cols.mean() - (-0.2 + 0.54) * 128 / 1.08) < 2  # drawn where it is
    _drive(env.unwrapped, (1.0, 1.0), 20)
    assert not np.array_equal(env.render(), img)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_wheel_speed": 0.0}, "max_wheel_speed must be a finite number in [0.001, 1.0], got 0.0"),
        ({"substeps": 0}, "substeps must be an integer in [1, 1000], got 0"),
        ({"substeps": 2.5}, "substeps must be an integer in [1, 1000], got 2.5"),
        ({"arena_size": 0.05}, "arena_size must be a finite number in [0.1, 100.0], got 0.05"),
        (
            {"task": "forwad"},
            "task must be one of ['none', 'forward'], got 'forwad' (did you mean 'forward'?)",
        ),
        (
            {"obstacles": "0,0"},
            "each obstacle must be (x, y, r) in metres with finite values and r > 0, got [0.0, 0.0]",
        ),
        (
            {"motor_forse": 1.0},
            "unknown parameter 'motor_forse' for TurniParams (did you mean 'motor_force'?)",
        ),
        ({"render_mode": "human"}, "render_mode must be None or 'rgb_array', got 'human'"),
    ],
)
def test_bad_constructor_arguments_raise_clear_errors(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        TurniEnv(**kwargs)


def test_bad_actions_and_poses_raise_clear_errors() -> None:
    env = TurniEnv()
    with pytest.raises(RuntimeError, match=re.escape("call reset() before step()")):
        env.step(np.zeros(2, dtype=np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape("action must be finite, got [0.0, nan]")):
        env.step(np.float32([0.0, np.nan]))
    with pytest.raises(
        ValueError,
        match=re.escape("action must have shape (2,) (left, right motor values), got shape (1, 2)"),
    ):
        env.step(np.zeros((1, 2)))
    with pytest.raises(
        ValueError, match=re.escape("options['pose'] must be (x, y, theta) with finite values, got (0, 0)")
    ):
        env.reset(options={"pose": (0, 0)})
    saturated = TurniEnv(arena_size=BIG, sigma=0.0)
    saturated.reset(seed=0, options={"pose": (0.0, 0.0, 0.0)})
    obs, _ = _drive(saturated, (5.0, -9.0), 3)  # saturates like (1, -1)
    np.testing.assert_allclose(obs, [1.0, -1.0], atol=1e-5)
    assert gym.spec("Turni-v0").max_episode_steps == turni_env.TURNI_MAX_EPISODE_STEPS == 1000
