"""TurniIR-v0 with real pymunk: IR geometry and response, the motor lag's step response, gains, dead
band, arenas, determinism and the IR rays in the picture."""

from __future__ import annotations

import math
import re

import gymnasium as gym
import numpy as np
import pytest

import turni_env  # noqa: F401  (registers the envs)
from turni_env import TurniIREnv
from turni_env.arenas import arena_geometry, clearance
from turni_env.ir import BEAM_DEG, MOUNT_DEG, N_IR, response
from turni_env.render import RAY
from turni_env.turni import BODY_RADIUS

CLEAN = {"sigma": 0.0, "ir_sigma": 0.0}  # noise-free readings
IDEAL_MOTORS = {"dead_band": 0.0, "wheel_gains": "1,1"}


def _ray_distance_to_wall(mount_deg: float, beam_deg: float, gap: float) -> float:
    """Distance along a sensor's beam to a wall facing the robot at ``gap`` m from its front rim
    (robot heading +x, wall normal -x): the hand-computed reference."""
    mx = BODY_RADIUS * math.cos(math.radians(mount_deg))
    return (BODY_RADIUS + gap - mx) / math.cos(math.radians(beam_deg))


def test_response_is_saturating_monotone_and_zero_beyond_range() -> None:
    d = np.linspace(0.0, 0.06, 61)
    s = response(d, 0.05, 0.01)
    assert s[0] == pytest.approx(1.0) and response(0.05, 0.05, 0.01) == 0.0
    assert np.all(np.diff(s) <= 0) and np.all(s[d >= 0.05] == 0.0)
    f_range = 1 / (1 + 25)
    assert response(0.01, 0.05, 0.01) == pytest.approx((0.5 - f_range) / (1 - f_range))


@pytest.mark.parametrize("gap", [0.004, 0.01, 0.03])
def test_a_wall_at_known_distance_gives_the_documented_reading(gap: float) -> None:
    env = TurniIREnv(arena="empty", **CLEAN)
    x0 = 0.5 - BODY_RADIUS - gap  # the front rim is `gap` from the inner face of the east wall
    obs, info = env.reset(seed=0, options={"pose": (x0, 0.0, 0.0)})
    for i in range(N_IR):
        expected_d = _ray_distance_to_wall(MOUNT_DEG[i], BEAM_DEG[i], gap)
        if abs(BEAM_DEG[i]) < 90 and expected_d < 0.05:
            assert info["ir_distance"][i] == pytest.approx(expected_d, abs=1e-6), i
            assert obs[2 + i] == pytest.approx(response(expected_d, 0.05, 0.01), abs=1e-6), i
        else:  # side and rear sensors look away from the wall (the other walls are ~0.5 m off)
            assert info["ir_distance"][i] == pytest.approx(0.05) and obs[2 + i] == 0.0, i
    assert obs[2 + 2] == obs[2 + 3]  # symmetric about the heading


def test_rear_sensors_see_a_wall_behind_and_obstacles_count() -> None:
    env = TurniIREnv(arena="empty", obstacles="0,0.1,0.03", **CLEAN)
    x0 = -0.5 + BODY_RADIUS + 0.01  # back rim 1 cm from the west wall
    obs, info = env.reset(seed=0, options={"pose": (x0, 0.0, 0.0)})
    assert obs[2 + 6] > 0.3 and obs[2 + 7] > 0.3 and obs[2:8].max() == 0.0
    # a pillar 3 cm left of the rim: sensor 0 (left, +90 deg) sees it at 0.1 - 0.03 - 0.035 = 0.035 m
    obs, info = env.reset(seed=0, options={"pose": (0.0, 0.0, 0.0)})
    assert info["ir_distance"][0] == pytest.approx(0.035, abs=1e-6)
    assert obs[2] == pytest.approx(response(0.035, 0.05, 0.01), abs=1e-6)


def test_fast_queries_equal_pymunks_public_api() -> None:
    env = TurniIREnv(arena="obstacles", **CLEAN)
    geometry = arena_geometry("obstacles", 1.0)
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(300):  # poses all over the arena, many of them near walls and pillars
        x, y = rng.uniform(-0.46, 0.46, 2)
        if clearance(geometry, 1.0, x, y) < BODY_RADIUS + 0.001:
            continue
        env.reset(seed=0, options={"pose": (x, y, rng.uniform(-math.pi, math.pi))})
        robot = env._world.robot
        x, y = robot.position
        c, s = robot.rotation_vector
        fast = env._ir.distances(env._world.space, x, y, c, s)
        assert fast == pytest.approx(env._ir.distances_public(env._world.space, x, y, c, s), abs=1e-12)
        hits += sum(d < 0.05 for d in fast)
    assert hits > 50  # the comparison covered rays that hit something


def test_motor_lag_step_response_is_first_order() -> None:
    """From rest, command 1: the encoder reports the step's mean speed 1 - e^{-(k-1)} (tau/dt)(1 - e^-1)
    ... in closed form: mean_k = 1 - a^(k-1) * (tau/dt)(1 - a), a = exp(-dt/tau)."""
    env = TurniIREnv(arena_size=20.0, arena="empty", motor_tau=0.1, **CLEAN, **IDEAL_MOTORS)
    env.reset(seed=0, options={"pose": (0.0, 0.0, 0.0)})
    a = math.exp(-1.0)
    m = 1.0 - a  # tau / dt = 1
    for k in range(1, 8):
        obs, *_ = env.step(np.float32([1.0, 1.0]))
        expected = 1.0 - a ** (k - 1) * m
        np.testing.assert_allclose(obs[:2], [expected, expected], atol=2e-3)
    assert 0.3 < 1.0 - m < 0.4  # the first step visibly lags: 37 % of the command


def test_turni_v0_has_no_lag_by_default_and_lag_slows_turning_too() -> None:
    fast = gym.make("Turni-v0", arena_size=20.0, sigma=0.0).unwrapped
    fast.reset(seed=0, options={"pose": (0.0, 0.0, 0.0)})
    np.testing.assert_allclose(fast.step(np.float32([0.5, -0.5]))[0], [0.5, -0.5], atol=1e-3)
    slow = TurniIREnv(arena_size=20.0, arena="empty", motor_tau=0.3, **CLEAN, **IDEAL_MOTORS)
    slow.reset(seed=0, options={"pose": (0.0, 0.0, 0.0)})
    first = slow.step(np.float32([0.5, -0.5]))[0][:2]
    assert 0.0 < first[0] < 0.25 and first[1] == pytest.approx(-first[0], abs=1e-6)


def test_unequal_gains_and_dead_band() -> None:
    env = TurniIREnv(arena_size=20.0, arena="empty", **CLEAN)  # gains (1, 0.85), dead band 0.05
    env.reset(seed=0, options={"pose": (0.0, 0.0, 0.0)})
    for _ in range(30):
        obs, _, _, _, info = env.step(np.float32([0.6, 0.6]))
    target = (0.6 - 0.05) / 0.95
    np.testing.assert_allclose(obs[:2], [target, 0.85 * target], atol=1e-3)  # A = diag(1, 0.85) != I
    assert info["turning_speed"] < 0  # the slow right wheel: it curves to the right
    env.reset(seed=0, options={"pose": (0.0, 0.0, 0.0)})
    for _ in range(10):
        obs, _, _, _, info = env.step(np.float32([0.04, -0.049]))
    assert np.all(obs[:2] == 0.0) and info["x"] == 0.0 and info["theta"] == 0.0


def test_stalled_wheels_read_zero_against_a_wall() -> None:
    env = TurniIREnv(arena="empty", **CLEAN, **IDEAL_MOTORS)  # straight into the wall
    env.reset(seed=0, options={"pose": (0.5 - BODY_RADIUS - 0.02, 0.0, 0.0)})
    for _ in range(20):
        obs, _, _, _, info = env.step(np.float32([1.0, 1.0]))
    assert info["wall_contact"] and np.all(np.abs(obs[:2]) < 0.02)
    assert obs[2 + 2] > 0.95 and obs[2 + 3] > 0.95  # front sensors saturated at contact


@pytest.mark.parametrize("arena", ["empty", "obstacles", "corridor"])
def test_arenas_start_free_and_obs_stay_in_space(arena: str) -> None:
    env = gym.make("TurniIR-v0", arena=arena)
    geometry = arena_geometry(arena, 1.0)
    rng = np.random.default_rng(1)
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        assert clearance(geometry, 1.0, info["x"], info["y"]) >= BODY_RADIUS
        for _ in range(100):
            obs, *_ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            assert env.observation_space.contains(obs)


def test_corridor_geometry() -> None:
    g = arena_geometry("corridor", 1.0)
    assert g.boxes == ((-0.3, -0.3, 0.3, 0.3),) and g.circles == ()
    assert clearance(g, 1.0, 0.0, 0.4) == pytest.approx(0.1)
    assert clearance(g, 1.0, 0.0, 0.0) == pytest.approx(-0.3)


def test_same_seed_same_trace() -> None:
    def trace(seed: int) -> list[float]:
        env = gym.make("TurniIR-v0")
        out = list(env.reset(seed=seed)[0])
        rng = np.random.default_rng(0)
        for _ in range(200):
            out += list(env.step(rng.uniform(-1, 1, 2).astype(np.float32))[0])
        return out

    assert trace(4) == trace(4)
    assert trace(4) != trace(5)


def test_rgb_array_draws_the_ir_rays() -> None:
    env = gym.make("TurniIR-v0", render_mode="rgb_array", arena="empty", render_size=256)
    env.reset(seed=0, options={"pose": (0.0, 0.0, 0.0)})
    assert np.all(env.render() == RAY, axis=-1).sum() > 8 * 5  # eight rays of ~5 cm (~12 px each)
    env.reset(seed=0, options={"pose": (0.5 - BODY_RADIUS - 0.01, 0.0, 0.0)})
    near = np.all(env.render() == RAY, axis=-1).sum()
    env.reset(seed=0, options={"pose": (0.0, 0.0, 0.0)})
    assert near < np.all(env.render() == RAY, axis=-1).sum()  # front rays end at the wall


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"arena": "coridor"},
            "arena must be one of ['empty', 'obstacles', 'corridor'], got 'coridor' "
            "(did you mean 'corridor'?)",
        ),
        ({"wheel_gains": "1"}, "wheel_gains must be 'gl,gr' (two numbers in [0.1, 2]), got '1'"),
        ({"motor_tau": -1.0}, "motor_tau must be a finite number in [0.0, 10.0], got -1.0"),
        ({"dead_band": 0.7}, "dead_band must be a finite number in [0.0, 0.5], got 0.7"),
        ({"ir_half": 0.06}, "ir_half must be below ir_range = 0.05, got 0.06"),
    ],
)
def test_bad_arguments_raise_clear_errors(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        TurniIREnv(**kwargs)
