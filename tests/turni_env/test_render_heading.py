"""Turni-v0's rgb_array render at the default render_size shows the heading: the white heading line's
pixels lie on the robot's front side, in the direction theta."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import turni_env  # noqa: F401
from turni_env.render import BODY, HEADING, WHEEL


@pytest.mark.parametrize("theta", [0.0, 0.6, 2.0, -2.5])
def test_default_size_render_shows_the_heading(theta: float) -> None:
    env = gym.make("Turni-v0", render_mode="rgb_array")
    env.reset(seed=0, options={"pose": (0.1, -0.2, theta)})
    img = env.render()
    assert img.shape == (256, 256, 3)
    line = np.all(img == HEADING, axis=-1)
    robot = line | np.all(img == BODY, axis=-1) | np.all(img == WHEEL, axis=-1)
    assert line.sum() >= 4  # visible: several pixels
    rows, cols = np.nonzero(line)
    centre_r, centre_c = np.nonzero(robot)
    # the line's direction from the robot's centre (image rows grow downwards, the world's y upwards)
    dx, dy = cols.mean() - centre_c.mean(), -(rows.mean() - centre_r.mean())
    assert np.cos(np.arctan2(dy, dx) - theta) > 0.9
    env.close()
