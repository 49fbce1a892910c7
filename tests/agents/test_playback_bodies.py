"""Playback (turni enjoy / train --rerun) on a body that is not one of turni's robots: the robot/* series
(forward, turn, wheels from obs[:2]) exist only where obs[:2] are wheel speeds."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from agents.rl.playback import drive


def test_a_foreign_body_has_no_wheel_series_and_keeps_its_motors() -> None:
    env = gym.make("Pendulum-v1")
    try:
        ro = drive(env, lambda obs: np.array([0.5], dtype=np.float32), steps=5, seed=0)
    finally:
        env.close()
    cols = ro.columns()
    assert not any(k.startswith("robot/") for k in cols)
    assert cols["action/y"].shape == (5, 1) and cols["reward"].shape == (5,)
    tr = ro.trace()
    assert tr.forward is None and tr.turn is None and tr.y.shape == (5, 1, 1)
    np.testing.assert_array_equal(tr.y[:, 0, 0], np.full(5, 0.5))


def test_turni_robots_keep_their_wheel_series() -> None:
    import turni_env  # noqa: F401  (registers the envs)

    env = gym.make("Turni-v0")
    try:
        ro = drive(env, lambda obs: np.array([0.3, 0.3], dtype=np.float32), steps=4, seed=0)
    finally:
        env.close()
    cols = ro.columns()
    np.testing.assert_allclose(cols["robot/forward"], 0.5 * (ro.obs[:, 0] + ro.obs[:, 1]))
    np.testing.assert_allclose(cols["robot/wheels"], ro.obs[:, :2])
    assert ro.trace().forward is not None


def test_a_loop_recording_of_a_foreign_body_has_no_wheel_series() -> None:
    """A loop trace with sensors recorded (what `turni run --rerun-save` logs) on Pendulum-v1: its
    sensors go to sensors/*, and its first two are not called wheel speeds (they are cos and sin)."""
    from agents import build_loop
    from agents.rerun_log import trace_columns

    loop = build_loop("Pendulum-v1", "sine", "far", "backmodel", seeds=[0])
    loop.record_sensors = True
    trace = loop.run(20)
    assert trace.sensors is not None and trace.sensors.shape == (20, 1, 3)
    cols = trace_columns(trace, 0, slice(0, 20))
    assert not any(k.startswith("robot/") for k in cols)
    assert cols["action/y"].shape == (20, 1)
