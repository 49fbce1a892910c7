"""turni_lab/experiments/rl_compare.py: the quality measures and (slow) the whole quick comparison."""

from __future__ import annotations

import numpy as np
import pytest

from turni_lab.experiments import rl_compare

pytestmark = pytest.mark.rl


def test_quality_of_the_true_model_is_det_1_and_the_noise_power() -> None:
    from worldmodels import Network, NetworkSpec

    spec = NetworkSpec(sizes=(2, 2), activations=("linear",), bias=(False,))
    net = Network.from_weights(spec, [np.stack([np.eye(2), 0.5 * np.eye(2)])])  # R = 2: W = I and W = I/2
    Y, X = rl_compare.held_out("TurniLinear-v0", n=200)
    q = rl_compare.quality(net.forward, net.jacobian, 2, Y, X)
    assert q["det"] == pytest.approx([1.0, 0.25])
    noise = np.mean(np.sum((X - Y) ** 2, axis=1))  # eq. 6.1 with A = I: x = y + xi
    assert q["heldout_mse"][0] == pytest.approx(noise)
    assert 2 * 0.05**2 * 0.7 < noise < 2 * 0.05**2 * 1.3  # sigma 0.05 per component
    assert q["heldout_mse"][1] == pytest.approx(np.mean(np.sum((X - 0.5 * Y) ** 2, axis=1)))


def test_random_actions_teach_the_model_the_world() -> None:
    Y, X = rl_compare.held_out("TurniLinear-v0", n=200)
    row = rl_compare.run_random("TurniLinear-v0", seed=0, steps=1000, Y=Y, X=X)
    assert row["det"] > 0.5 and row["heldout_mse"] < 0.05


def test_ppo_row_assesses_the_model_ppo_trained() -> None:
    """The model assessed is the one that learnt PPO's transitions (not the one before SB3's reset)."""
    Y, X = rl_compare.held_out("TurniLinear-v0", n=100)
    row = rl_compare.run_ppo("TurniLinear-v0", "shift", seed=0, steps=1024, Y=Y, X=X)
    untrained = 2 / 3  # E||x||^2 for uniform commands: the error of a model that predicts ~0
    assert row["heldout_mse"] < 0.3 * untrained and row["det"] > 0.3


def test_every_method_starts_a_seed_from_the_loops_initial_model() -> None:
    """Paired starts: the RL wrappers' model gets the agents loop's tabula rasa W of the same seed."""
    from agents.controllers import make_controller
    from agents.loop import build_loop
    from agents.rl.world_model import OnlineWorldModel

    seeds = [0, 3, 4]
    loop = build_loop("TurniLinear-v0", make_controller("turni"), ["passive"] * 3, ["backmodel"] * 3, seeds)
    loop_W = loop.model.groups[0][2].W  # (R, 4), before any step
    wm = OnlineWorldModel(rl_compare._model_params(), 2, 2, np.random.default_rng(99))
    for r, seed in enumerate(seeds):
        wm.load_state_dict(rl_compare.initial_state(seed))
        assert np.array_equal(wm.net.W[0], loop_W[r])
    from turni_lab.experiments.chapter6 import initial_det_signs

    signs = initial_det_signs(5)
    assert [np.sign(rl_compare.initial_det(s)) for s in range(5)] == list(signs)


def test_wall_contact_from_the_pose_agrees_with_the_env() -> None:
    import gymnasium as gym

    import turni_env  # noqa: F401

    contact, ours = [], []
    for seed, action in ((0, [1.0, 1.0]), (1, [1.0, 0.5]), (2, [-1.0, -0.8])):  # into a wall, along it
        env = gym.make("Turni-v0")
        env.reset(seed=seed)
        for _ in range(250):
            _, _, _, _, info = env.step(np.array(action, np.float32))
            contact.append(info["wall_contact"])
            ours.append(bool(rl_compare.at_wall(info["x"], info["y"])))
    assert 0.1 < np.mean(contact) < 0.9
    assert ours == contact


@pytest.mark.parametrize("steps", [2048, 20480, 1001])
def test_checkpoints_cover_the_second_half(steps: int) -> None:
    c = np.array(rl_compare.checkpoints(steps))
    assert len(c) == rl_compare.N_CHECKPOINTS and c[-1] == steps and c[0] > steps // 2
    gaps = np.diff(np.concatenate([[steps // 2], c]))
    assert gaps.min() >= 1 and gaps.max() - gaps.min() <= 1  # evenly spaced


@pytest.mark.slow
def test_quick_comparison_writes_a_report(tmp_path) -> None:  # noqa: ANN001
    path = rl_compare.main(tmp_path, quick=True)
    text = path.read_text()
    for method in rl_compare.METHODS:
        assert f"| {method} |" in text
    assert "| det < 0 | wall |" in text  # Turni-v0's table has the wall column
    assert text.count("Best mean held-out error on") == 2
    assert (tmp_path / "rl_compare.json").exists()
    assert len(list((tmp_path / "parts").glob("*.json"))) == 2 * len(rl_compare.METHODS)
    again = []  # a second invocation reuses every finished part
    rl_compare.main(tmp_path, quick=True, log=again.append)
    assert len(again) == 2 * len(rl_compare.METHODS) and all("reused" in line for line in again)


def test_bad_sizes_are_named(tmp_path) -> None:  # noqa: ANN001
    with pytest.raises(ValueError, match="seeds must be an integer >= 1, got 0"):
        rl_compare.main(tmp_path, seeds=0)
    with pytest.raises(ValueError, match="steps must be an integer >= 20, got 5"):
        rl_compare.main(tmp_path, steps=5)
    with pytest.raises(ValueError, match="envs must be among"):
        rl_compare.main(tmp_path, envs=("CartPole-v1",))
