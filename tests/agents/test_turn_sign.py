"""One turn sign everywhere: the loop's trace ``turn``, the RL playback's and Rerun's ``speed/turn`` are
``(x2 - x1) / 2``, positive when the robot turns left (counter-clockwise), as Turni-v0's
``info["turning_speed"]`` and its heading ``theta``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import turni_env  # noqa: F401
from agents.controllers import turni
from agents.loop import build_loop
from agents.params import WorldParams


def _heading_change(theta: np.ndarray) -> np.ndarray:
    return np.diff(np.unwrap(theta))


def test_the_loops_turn_has_the_sign_of_the_heading_change() -> None:
    loop = build_loop(
        "Turni-v0", turni(), ["passive"], ["backprop"], [0], world_params=WorldParams(sigma=0.0)
    )
    trace = loop.run(300)
    assert trace.pose is not None
    dtheta = _heading_change(trace.pose[:, 0, 2])  # theta after step t+1 minus after step t
    turn = trace.turn[1:, 0]
    strong = np.abs(turn) > 0.2  # the Turni controller rotates in place both ways
    assert strong.sum() > 100
    assert np.all(np.sign(turn[strong]) == np.sign(dtheta[strong]))


def test_the_rl_playback_turn_has_the_sign_of_the_envs_turning_speed() -> None:
    from agents.rl.playback import drive

    env = gym.make("Turni-v0", sigma=0.0)
    calls: list[int] = []

    def left_then_right(obs: np.ndarray) -> np.ndarray:
        y = np.array([-0.6, 0.6] if len(calls) < 40 else [0.6, -0.6], dtype=np.float32)
        calls.append(1)
        return y

    rollout = drive(env, left_then_right, 80, seed=0)
    turn = rollout.trace().turn[:, 0]
    dtheta = _heading_change(rollout.pose[:, 2])
    assert turn[5:40].min() > 0.3 and turn[45:].max() < -0.3  # left, then right
    assert np.all(np.sign(dtheta[5:39]) > 0) and np.all(np.sign(dtheta[45:]) < 0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([-0.6, 0.6], dtype=np.float32))
    for _ in range(5):
        _, _, _, _, info = env.step(np.array([-0.6, 0.6], dtype=np.float32))
    assert info["turning_speed"] > 0
