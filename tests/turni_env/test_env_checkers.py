"""Both env checkers (Gymnasium's and stable-baselines3's) pass on both envs without a single warning."""

from __future__ import annotations

import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

import turni_env  # noqa: F401  (registers the envs)

ENV_IDS = ["TurniLinear-v0", "Turni-v0", "TurniIR-v0"]
VARIANTS = [{}, {"noise": "uniform", "tau": 5.0}]


@pytest.mark.parametrize("kwargs", VARIANTS, ids=["white", "coloured"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env_passes_without_warnings(env_id: str, kwargs: dict) -> None:
    env = gym.make(env_id, **kwargs).unwrapped  # unwrapped: the checker warns about wrappers otherwise
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=False)


@pytest.mark.rl
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env_passes_without_warnings(env_id: str) -> None:
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(env_id).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(env, warn=True)


def test_turni_render_mode_is_the_only_declared_one() -> None:
    assert gym.make("Turni-v0").unwrapped.metadata["render_modes"] == ["rgb_array"]
    assert gym.make("TurniLinear-v0").unwrapped.metadata["render_modes"] == []
