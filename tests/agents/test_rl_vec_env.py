"""agents.rl.to_sb3: any Gymnasium VectorEnv, every autoreset mode, equals SB3's own DummyVecEnv."""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import turni_env  # noqa: F401
from agents.rl import to_sb3
from turni_env.linear_vector import TurniLinearVectorEnv

pytestmark = pytest.mark.rl


def _make(limit: int) -> gym.Env:
    return gym.make("TurniLinear-v0", max_episode_steps=limit)


def _drive(vec, steps: int, seed: int) -> list:  # noqa: ANN001
    """(obs, rewards, dones, terminal obs, TimeLimit.truncated) of every step, fixed actions."""
    vec.seed(seed)
    rows = [vec.reset().copy()]
    actions = np.random.default_rng(0).uniform(-1, 1, size=(steps, vec.num_envs, 2)).astype(np.float32)
    for a in actions:
        obs, rew, done, infos = vec.step(a)
        terminal = [info.get("terminal_observation") for info in infos]
        rows.append(
            (obs.copy(), rew.copy(), done.copy(), terminal, [i["TimeLimit.truncated"] for i in infos])
        )
    vec.close()
    return rows


def _assert_same(a: list, b: list) -> None:
    assert np.array_equal(a[0], b[0])
    for (oa, ra, da, ta, la), (ob, rb, db, tb, lb) in zip(a[1:], b[1:], strict=True):
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb) and np.array_equal(da, db)
        assert la == lb
        for x, y in zip(ta, tb, strict=True):
            assert (x is None and y is None) or np.array_equal(x, y)


@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_sync_vector_env_in_every_autoreset_mode_equals_dummy_vec_env(mode: AutoresetMode) -> None:
    """Sub-envs of episode lengths 3, 4, 5: partial resets on most steps."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    factories = [functools.partial(_make, k) for k in (3, 4, 5)]
    ours = _drive(to_sb3(SyncVectorEnv(factories, autoreset_mode=mode)), 17, seed=5)
    sb3 = _drive(DummyVecEnv(factories), 17, seed=5)
    _assert_same(ours, sb3)
    assert sum(d.sum() for _, _, d, _, _ in ours[1:]) == 5 + 4 + 3  # 17 // 3 + 17 // 4 + 17 // 5 episodes


def test_native_vector_env_equals_dummy_vec_env_through_truncations() -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    ours = _drive(to_sb3(TurniLinearVectorEnv(num_envs=4, max_episode_steps=6)), 20, seed=2)
    sb3 = _drive(DummyVecEnv([functools.partial(_make, 6)] * 4), 20, seed=2)
    _assert_same(ours, sb3)
    assert all(all(trunc) for _, _, d, _, trunc in ours[1:] if d.any())  # a time limit, not a termination


def test_ppo_learns_on_the_native_vector_env_and_counts_every_env_step() -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    envs = gym.make_vec("TurniLinear-v0", num_envs=8, vectorization_mode="vector_entry_point")
    model = PPO("MlpPolicy", VecMonitor(to_sb3(envs)), n_steps=16, batch_size=64, n_epochs=1, seed=0)
    model.learn(total_timesteps=256)
    assert model.num_timesteps == 256
    assert model.get_env().get_attr("num_envs") == [8] * 8


def test_a_single_env_is_refused_with_a_clear_message() -> None:
    with pytest.raises(TypeError, match="to_sb3 needs a gymnasium.vector.VectorEnv"):
        to_sb3(gym.make("TurniLinear-v0"))


def test_agents_rl_exports_its_api_and_stays_light_to_import() -> None:
    """agents.rl.BackwardModellingCuriosity etc. resolve; importing agents.rl loads neither torch nor SB3."""
    import subprocess
    import sys

    code = (
        "import sys, agents.rl as rl\n"
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules\n"
        "names = [rl.BackwardModellingCuriosity, rl.StrategyActionWrapper, rl.CuriosityParams, rl.to_sb3,\n"
        "         rl.OnlineWorldModel, rl.WorldModelParams, rl.TrainParams, rl.train, rl.load_run]\n"
        "assert sorted(dir(rl)) == sorted(rl.__all__)\n"
        "print(len(names))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stdout.strip() == "9", res.stderr
    with pytest.raises(AttributeError, match="module 'agents.rl' has no attribute 'nonsense'"):
        import agents.rl

        agents.rl.nonsense  # noqa: B018


def test_get_and_set_attr_reach_the_chosen_sub_envs() -> None:
    vec = to_sb3(SyncVectorEnv([functools.partial(_make, k) for k in (3, 4, 5)]))
    assert vec.get_attr("_max_episode_steps") == [3, 4, 5]
    vec.set_attr("_max_episode_steps", 9, indices=[1])
    assert vec.get_attr("_max_episode_steps") == [3, 9, 5] and vec.get_attr("_max_episode_steps", [2]) == [5]
    vec.close()
