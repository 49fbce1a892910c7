"""SB3 training on the Turni envs: a 2,048-step PPO run, reload, determinism, vec envs, the slow check."""

from __future__ import annotations

import json
import re

import gymnasium as gym
import numpy as np
import pytest

import turni_env  # noqa: F401
from agents.rl.playback import rollout
from agents.rl.policy_file import load_run
from agents.rl.training import TrainParams, algo_kwargs, train

pytestmark = pytest.mark.rl


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    """One 2,048-step PPO run on Turni-v0 with the shift-norm curiosity on top of the task reward."""
    out = tmp_path_factory.mktemp("ppo")
    params = TrainParams(
        env="Turni-v0", steps=2048, seed=0, intrinsic="shift", intrinsic_coef=0.1, progress=False
    )
    return train(params, out, env_kwargs={"task": "forward"}), out


def test_ppo_2048_steps_on_turni_writes_model_curve_and_png(ppo_run) -> None:  # noqa: ANN001
    result, out = ppo_run
    assert result.agent.num_timesteps == result.timesteps == 2048
    for name in ("model.zip", "policy.pt", "policy.json", "run.json", "curve.json", "curve.png"):
        assert (out / name).stat().st_size > 0, name
    curve = json.loads((out / "curve.json").read_text())
    # the reward-per-step curve: windows of 20 steps (1 % of the run), the last one partial
    assert curve["window_steps"][-1] == 2048 and len(curve["window_steps"]) == -(-2048 // (2048 // 100))
    # SB3's Monitor CSV (two finished episodes) and logger
    monitor = (out / "monitor" / "0.monitor.csv").read_text().splitlines()
    assert monitor[1] == "r,l,t" and len(monitor) == 4 and monitor[2].split(",")[1] == "1000"
    header = (out / "logs" / "progress.csv").read_text().splitlines()[0].split(",")
    assert "time/total_timesteps" in header
    # the world model's figures in SB3's logger (curiosity: det, shift, error; no strategy: no active)
    assert {"world_model/det", "world_model/shift", "world_model/error"} <= set(header)
    assert "strategy/active_fraction" not in header
    rows = [line.split(",") for line in (out / "logs" / "progress.csv").read_text().splitlines()[1:]]
    shifts = [
        float(r[header.index("world_model/shift")]) for r in rows if r[header.index("world_model/shift")]
    ]
    assert shifts and all(np.isfinite(shifts)) and min(shifts) >= 0
    assert list((out / "logs").glob("events.out.tfevents.*"))  # TensorBoard (in the rl extra)
    # Turni-v0 episodes are 1,000 steps (registration): two finished episodes in 2,048 steps.
    assert curve["steps"] == [1000, 2000]
    assert len(curve["returns"]) == len(curve["task_returns"]) == 2
    # the optimised return = task return + intrinsic reward (>= 0, clipped)
    assert all(r >= t - 1e-6 for r, t in zip(curve["returns"], curve["task_returns"], strict=True))
    run = json.loads((out / "run.json").read_text())
    assert run["train"]["intrinsic"] == "shift" and run["env_kwargs"] == {"task": "forward"}


@pytest.mark.parametrize("trust_pickle", [False, True])
def test_saved_model_reloads_and_gives_the_same_actions(ppo_run, trust_pickle: bool) -> None:  # noqa: ANN001
    """The weights-only policy.pt (default) and SB3's zip (--trust-pickle) act like the trained model."""
    result, out = ppo_run
    loaded, run = load_run(out / "model.zip", trust_pickle=trust_pickle)
    obs = np.random.default_rng(0).uniform(-2, 2, size=(50, 2)).astype(np.float32)
    a_mem, _ = result.agent.predict(obs, deterministic=True)
    a_disk, _ = loaded.predict(obs, deterministic=True)
    assert np.array_equal(a_mem, a_disk)
    assert run["train"]["algo"] == "ppo" and run["timesteps"] == 2048


def test_rollout_of_the_saved_model_is_deterministic(ppo_run) -> None:  # noqa: ANN001
    _, out = ppo_run
    model, run = load_run(out / "model.zip")
    a, b = rollout(model, run, steps=120, seed=3), rollout(model, run, steps=120, seed=3)
    assert np.array_equal(a.obs, b.obs) and np.array_equal(a.shift, b.shift)
    assert np.all(np.isfinite(a.det)) and np.all(a.shift >= 0)
    assert np.all(np.isfinite(a.pose))  # Turni-v0 reports the pose


def test_enjoy_continues_with_the_trained_world_model(ppo_run) -> None:  # noqa: ANN001
    result, out = ppo_run
    state = dict(np.load(out / "world_model.npz", allow_pickle=False))
    trained_W = result.agent.get_env().get_attr("world_model", indices=[0])[0].net.W
    assert np.array_equal(state["W"], trained_W)
    model, run = load_run(out / "model.zip")
    fresh = rollout(model, run, steps=5, seed=0)
    cont = rollout(model, run, steps=5, seed=0, world_model_state=state)
    assert np.array_equal(fresh.obs[0], cont.obs[0])  # same env, same first action
    assert fresh.shift[0] != cont.shift[0]  # but another model


def test_same_seed_same_training_run(tmp_path) -> None:  # noqa: ANN001
    params = TrainParams(
        env="TurniLinear-v0", steps=512, n_steps=256, batch_size=64, intrinsic="error", progress=False
    )
    a = train(params, tmp_path / "a").agent
    b = train(params, tmp_path / "b").agent
    obs = np.random.default_rng(1).uniform(-1, 1, size=(20, 2)).astype(np.float32)
    assert np.array_equal(a.predict(obs, deterministic=True)[0], b.predict(obs, deterministic=True)[0])


def test_several_envs_per_process_each_with_its_own_world_model(tmp_path) -> None:  # noqa: ANN001
    params = TrainParams(
        env="TurniLinear-v0", steps=512, n_envs=2, n_steps=128, batch_size=64, intrinsic="shift",
        strategy="middle", progress=False,
    )  # fmt: skip
    result = train(params, tmp_path)
    assert result.agent.num_timesteps == 512
    vec = result.agent.get_env()
    assert {p.name for p in (tmp_path / "monitor").iterdir()} == {"0.monitor.csv", "1.monitor.csv"}
    assert not (tmp_path / "eval").exists() and not (tmp_path / "checkpoints").exists()  # 512 < eval_freq
    models = vec.get_attr("world_model")
    assert len(models) == 2 and models[0] is not models[1]
    assert not np.array_equal(models[0].net.W, models[1].net.W)  # different seeds, different data


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_algorithms_run(tmp_path, algo: str) -> None:  # noqa: ANN001
    params = TrainParams(env="TurniLinear-v0", algo=algo, steps=150, progress=False)
    result = train(params, tmp_path, hyperparams={"learning_starts": 100, "batch_size": 32})
    assert result.agent.num_timesteps == 150 and result.model_path.exists()
    policy, _ = load_run(tmp_path)
    obs = np.zeros((3, 2), dtype=np.float32)
    assert np.array_equal(
        policy.predict(obs, deterministic=True)[0], result.agent.predict(obs, deterministic=True)[0]
    )


def test_a2c_trains_and_its_policy_reloads_weights_only(tmp_path) -> None:  # noqa: ANN001
    params = TrainParams(env="TurniLinear-v0", algo="a2c", steps=40, n_steps=8, gamma=0.9, progress=False)
    result = train(params, tmp_path)
    assert result.agent.num_timesteps == 40 and result.agent.gamma == 0.9  # --gamma: SB3's discount
    policy, _ = load_run(tmp_path)
    obs = np.zeros((3, 2), dtype=np.float32)
    np.testing.assert_array_equal(policy.predict(obs, deterministic=True)[0],
                                  result.agent.predict(obs, deterministic=True)[0])  # fmt: skip


def test_trained_agent_continues_with_its_replay_buffer(tmp_path) -> None:  # noqa: ANN001
    """-i/--trained-agent (rl-zoo3): SAC continues from model.zip and replay_buffer.pkl; the step count
    goes on (timesteps_total), the buffer holds the first run's transitions; save_freq writes
    checkpoints without evaluations; tensorboard_log gets SB3's numbered run folders."""
    hyper = {"learning_starts": 50, "batch_size": 16, "buffer_size": 1000}
    first = TrainParams(env="TurniLinear-v0", algo="sac", steps=60, save_replay_buffer=True, save_freq=30,
                        eval_freq=0, tensorboard_log=str(tmp_path / "tb"), progress=False)  # fmt: skip
    train(first, tmp_path / "a", hyperparams=hyper)
    assert (tmp_path / "a" / "replay_buffer.pkl").stat().st_size > 0
    assert sorted(p.name for p in (tmp_path / "a" / "checkpoints").iterdir()) == [
        "model_30_steps.zip", "model_60_steps.zip", "model_replay_buffer_30_steps.pkl",
        "model_replay_buffer_60_steps.pkl",
    ]  # fmt: skip
    again = TrainParams(env="TurniLinear-v0", algo="sac", steps=40, trained_agent=str(tmp_path / "a"),
                        eval_freq=0, tensorboard_log=str(tmp_path / "tb"), progress=False)  # fmt: skip
    result = train(again, tmp_path / "b", hyperparams=hyper)
    run = json.loads((tmp_path / "b" / "run.json").read_text())
    assert result.timesteps == run["timesteps"] == 40 and run["timesteps_total"] == 100
    assert result.agent.replay_buffer.size() == 100  # 60 loaded + 40 new
    assert sorted(p.name for p in (tmp_path / "tb").iterdir()) == ["SAC_1", "SAC_2"]


def test_flags_map_onto_sb3_kwargs() -> None:
    params = TrainParams(algo="ppo", learning_rate=1e-3, n_steps=64, gamma=0.9, net_arch="32,32")
    assert algo_kwargs(params, {"clip_range": 0.1}) == {
        "learning_rate": 1e-3, "gamma": 0.9, "n_steps": 64,
        "policy_kwargs": {"net_arch": [32, 32]}, "clip_range": 0.1,
    }  # fmt: skip
    with pytest.raises(
        ValueError, match=re.escape("algo must be one of ('ppo', 'a2c', 'sac', 'td3'), got 'ppo2'")
    ):
        TrainParams(algo="ppo2")
    with pytest.raises(ValueError, match="net_arch must be comma-separated integers"):
        TrainParams(net_arch="64,x")


def _mean_return(env_id: str, policy, seeds: list[int], env_kwargs: dict) -> float:  # noqa: ANN001
    returns = []
    for seed in seeds:
        env = gym.make(env_id, **env_kwargs)
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        total, done = 0.0, False
        while not done:
            obs, r, terminated, truncated, _ = env.step(policy(env, obs))
            total += float(r)
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


@pytest.mark.slow
def test_ppo_on_the_task_reward_beats_random_actions(tmp_path) -> None:  # noqa: ANN001
    """PPO (20,480 steps) vs uniformly random actions on Turni-v0's forward task, 3 training seeds."""
    kwargs = {"task": "forward"}
    eval_seeds = [100, 101]
    random_return = _mean_return("Turni-v0", lambda env, obs: env.action_space.sample(), eval_seeds, kwargs)
    for seed in range(3):
        params = TrainParams(env="Turni-v0", steps=20_480, seed=seed, progress=False)
        agent = train(params, tmp_path / str(seed), env_kwargs=kwargs).agent
        ppo_return = _mean_return(
            "Turni-v0", lambda env, obs, a=agent: a.predict(obs, deterministic=True)[0], eval_seeds, kwargs
        )
        assert ppo_return > random_return + 50, (seed, ppo_return, random_return)


def test_missing_extra_names_the_pinned_install(monkeypatch):
    import importlib.util

    import agents.rl

    assert agents.rl.missing_extra() is None  # the rl extra is installed here
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None)
    message = agents.rl.missing_extra()
    assert message is not None and "pip install -e '.[rl]' torch==2.13.0" in message


def test_the_real_step_count_is_reported_when_rollouts_round_steps_up(tmp_path) -> None:  # noqa: ANN001
    """--steps 300 on 4 native envs with 64-step rollouts trains two whole rollouts: 512 steps."""
    params = TrainParams(
        env="TurniLinear-v0", steps=300, n_envs=4, n_steps=64, batch_size=64, n_epochs=1, progress=False
    )
    result = train(params, tmp_path)
    assert result.agent.num_timesteps == result.timesteps == 512 and result.rollout == 256
    run = json.loads((tmp_path / "run.json").read_text())
    assert (run["steps_requested"], run["timesteps"], run["vec"]) == (300, 512, "native")
    assert run["steps_per_s"] == pytest.approx(512 / run["seconds"])
    curve = json.loads((tmp_path / "curve.json").read_text())
    assert curve["window_steps"][-1] == 512 and sum(np.diff([0, *curve["window_steps"]])) == 512


def test_zero_reward_is_warned_and_recorded_and_the_curve_is_not_empty(tmp_path) -> None:  # noqa: ANN001
    """TurniLinear-v0 is task-free (reward 0) and its episodes (20,000 steps) outlast the run."""
    params = TrainParams(env="TurniLinear-v0", steps=256, n_steps=128, batch_size=64, progress=False)
    with pytest.warns(UserWarning, match="the reward was 0 on every step so far"):
        result = train(params, tmp_path)
    assert result.zero_reward and json.loads((tmp_path / "run.json").read_text())["zero_reward"]
    curve = json.loads((tmp_path / "curve.json").read_text())
    assert curve["steps"] == [] and len(curve["reward_per_step"]) > 0
    assert set(curve["reward_per_step"]) == {0.0}


def test_a_task_reward_gives_no_zero_reward_warning(tmp_path) -> None:  # noqa: ANN001
    import warnings

    params = TrainParams(env="Turni-v0", steps=128, n_steps=128, batch_size=64, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        result = train(params, tmp_path, env_kwargs={"task": "forward"})
    assert not result.zero_reward


def test_eval_callback_evaluates_and_checkpoints_and_keeps_the_best_policy_weights_only(tmp_path) -> None:  # noqa: ANN001
    params = TrainParams(
        env="Turni-v0", steps=256, n_steps=64, batch_size=64, n_epochs=1, eval_freq=128, eval_episodes=1,
        eval_max_steps=20, progress=False,
    )  # fmt: skip
    train(params, tmp_path, env_kwargs={"task": "forward"})
    evals = np.load(tmp_path / "eval" / "evaluations.npz")
    assert list(evals["timesteps"]) == [128, 256] and evals["results"].shape == (2, 1)
    assert (evals["ep_lengths"] == 20).all()  # eval_max_steps caps an evaluation episode
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "model_128_steps.zip", "model_256_steps.zip",
    ]  # fmt: skip
    policy, run = load_run(tmp_path / "eval")  # the best policy, run.json from the parent
    assert run["train"]["eval_freq"] == 128
    assert policy.predict(np.zeros(2, dtype=np.float32), deterministic=True)[0].shape == (2,)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"seed": -1}, "seed must be an integer in [0, 2**32), got -1"),
        ({"learning_rate": float("nan")}, "learning_rate must be a finite number >= 0"),
        ({"gamma": 1.5}, "gamma must be in [0, 1] (0 = SB3's default), got 1.5"),
        ({"learning_rate": "fast"}, "learning_rate must be a number, got 'fast'"),
        ({"n_envs": 2.5}, "n_envs must be an integer, got 2.5"),
        ({"vec": "nativ"}, "did you mean 'native'?"),
    ],
)
def test_bad_train_params_name_the_parameter(kwargs: dict, message: str) -> None:
    with pytest.raises((ValueError, TypeError), match=re.escape(message)):
        TrainParams(**kwargs)
