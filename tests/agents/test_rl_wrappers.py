"""The RL wrappers: env checkers, the intrinsic reward against an independent shift, identity strategies."""

from __future__ import annotations

import copy
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest

import turni_env  # noqa: F401
from agents.rl.world_model import OnlineWorldModel, WorldModelParams
from agents.rl.wrappers import (
    INFO_ACTIVE,
    INFO_SHIFT,
    INFO_VIRTUAL,
    INFO_Y,
    BackwardModellingCuriosity,
    CuriosityParams,
    StrategyActionWrapper,
)
from agents.strategies import StrategyParams

pytestmark = pytest.mark.rl

# The one warning gymnasium's checker gives for *any* wrapper (it recommends checking env.unwrapped).
WRAPPER_NOTE = "is different from the unwrapped version"


class RecordActions(gym.Wrapper):
    """Records the actions that reach the inner env."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.actions: list[np.ndarray] = []

    def step(self, action):  # noqa: ANN001, ANN201
        self.actions.append(np.array(action, copy=True))
        return self.env.step(action)


WRAPPED = {
    "curiosity-shift": lambda e: BackwardModellingCuriosity(e, CuriosityParams("shift")),
    "curiosity-error": lambda e: BackwardModellingCuriosity(e, CuriosityParams("error", task_reward=False)),
    "curiosity-obs-mlp": lambda e: BackwardModellingCuriosity(
        e, model=WorldModelParams(inputs="action+obs", hidden=3, rule="backmodel-fullbp")
    ),
    "strategy-middle": lambda e: StrategyActionWrapper(e, "middle"),
    "strategy-far": lambda e: StrategyActionWrapper(e, "far"),
    "strategy-farlimit": lambda e: StrategyActionWrapper(e, "farlimit"),
    "strategy-faradapt-on-curiosity": lambda e: StrategyActionWrapper(
        BackwardModellingCuriosity(e), "faradapt"
    ),
}


@pytest.mark.parametrize("env_id", ["TurniLinear-v0", "Turni-v0"])
@pytest.mark.parametrize("name", list(WRAPPED))
def test_both_env_checkers_pass(env_id: str, name: str) -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = WRAPPED[name](gym.make(env_id))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
        sb3_check_env(env, warn=True)
    others = [str(w.message) for w in caught if WRAPPER_NOTE not in str(w.message)]
    assert others == [], others
    assert env.observation_space == env.unwrapped.observation_space
    assert env.action_space == env.unwrapped.action_space


def _copy_model(wm: OnlineWorldModel) -> OnlineWorldModel:
    twin = OnlineWorldModel(wm.params, wm.n_action, wm.n_obs, np.random.default_rng(999))
    twin.load_state_dict(copy.deepcopy(wm.state_dict()))
    return twin


@pytest.mark.parametrize("rule", ["backmodel", "backmodelgiant"])
def test_intrinsic_reward_is_the_shift_norm_of_an_independent_copy(rule: str) -> None:
    from worldmodels import LearnParams, shift

    coef = 0.7
    env = BackwardModellingCuriosity(
        gym.make("TurniLinear-v0"),
        CuriosityParams("shift", coef=coef, task_reward=False, clip=0.0),
        WorldModelParams(rule=rule, damping=0.0),
    )
    env.reset(seed=3)
    env.action_space.seed(3)
    lp = LearnParams(eta=0.1, gamma=0.5, damping=0.0, max_iter=100).for_rule(rule)  # the rule's shift scheme
    nonzero = 0
    for _ in range(60):
        twin = _copy_model(env.world_model)
        y = env.action_space.sample()
        obs, reward, _, _, info = env.step(y)
        x = twin.model_input(y, None)
        v = shift(twin.net, x, twin.target(obs), lp).v[0]
        assert reward == pytest.approx(coef * np.linalg.norm(v), rel=1e-9, abs=1e-12)
        assert reward == coef * env.world_model.last.shift_norm  # what the model reports, exactly
        assert info[INFO_SHIFT] == pytest.approx(np.linalg.norm(v), rel=1e-9, abs=1e-12)
        assert np.allclose(info[INFO_VIRTUAL], y + v, rtol=1e-9, atol=1e-12)
        nonzero += np.linalg.norm(v) > 1e-6
    assert nonzero > 30  # the shift is really computed, not always 0


@pytest.mark.parametrize("rule", __import__("worldmodels").RULES)
def test_every_worldmodels_learner_drives_the_curiosity(rule: str) -> None:
    """Any learner of worldmodels.RULES: the reward is coef * the shift norm its learn() reports."""
    env = BackwardModellingCuriosity(
        gym.make("TurniLinear-v0"),
        CuriosityParams("shift", coef=0.5, task_reward=False, clip=0.0),
        WorldModelParams(rule=rule),
    )
    env.reset(seed=0)
    env.action_space.seed(0)
    W0 = env.world_model.net.W.copy()
    shifts = []
    for _ in range(20):
        _, reward, _, _, info = env.step(env.action_space.sample())
        assert reward == 0.5 * info[INFO_SHIFT] == 0.5 * env.world_model.last.shift_norm
        shifts.append(info[INFO_SHIFT])
    assert not np.array_equal(env.world_model.net.W, W0)  # the model learnt
    if rule == "backprop":  # plain backprop has no shift (LearnInfo.v = 0): the reward is 0
        assert max(shifts) == 0.0
    else:
        assert min(shifts) > 0.0


def test_error_reward_is_the_squared_prediction_error_before_learning() -> None:
    env = BackwardModellingCuriosity(
        gym.make("Turni-v0"), CuriosityParams("error", coef=2.0, task_reward=False, clip=0.0)
    )
    env.reset(seed=1)
    env.action_space.seed(1)
    for _ in range(30):
        twin = _copy_model(env.world_model)
        y = env.action_space.sample()
        obs, reward, _, _, info = env.step(y)
        E = float(np.sum((obs.astype(np.float64) - twin.predict(y)) ** 2))  # eq. 3.4
        assert reward == pytest.approx(2.0 * E, rel=1e-9)
        assert info["model/error"] == pytest.approx(E, rel=1e-9)


def test_task_reward_is_kept_and_clip_caps_the_intrinsic_part() -> None:
    env = BackwardModellingCuriosity(
        gym.make("Turni-v0", task="forward"), CuriosityParams("shift", coef=1e6, task_reward=True, clip=0.5)
    )
    env.reset(seed=0)
    for _ in range(20):
        _, reward, _, _, info = env.step(np.array([0.5, 0.5], np.float32))
        assert 0.0 <= info["reward/intrinsic"] <= 0.5
        assert reward == pytest.approx(info["reward/intrinsic"] + info["reward/task"])
    assert info["reward/task"] > 0  # driving forward in free space earns the forward task reward


def _trajectory(env: gym.Env, actions: np.ndarray, seed: int) -> np.ndarray:
    obs = [env.reset(seed=seed)[0]]
    for a in actions:
        obs.append(env.step(a)[0])
    return np.array(obs)


@pytest.mark.parametrize("env_id", ["TurniLinear-v0", "Turni-v0"])
@pytest.mark.parametrize(
    "strategy,params", [("passive", StrategyParams()), ("middle", StrategyParams(alpha=1.0))]
)
def test_passive_and_middle_alpha_1_are_the_identity(
    env_id: str, strategy: str, params: StrategyParams
) -> None:
    actions = np.random.default_rng(0).uniform(-1, 1, size=(80, 2)).astype(np.float32)
    plain = RecordActions(gym.make(env_id))
    wrapped_inner = RecordActions(gym.make(env_id))
    wrapped = StrategyActionWrapper(BackwardModellingCuriosity(wrapped_inner), strategy, params)
    assert np.array_equal(_trajectory(plain, actions, 5), _trajectory(wrapped, actions, 5))
    assert np.array_equal(np.array(wrapped_inner.actions), actions)


def test_middle_alpha_half_mixes_with_the_virtual_value() -> None:
    """Not the identity: eq. 6.12 with the previous step's virtual controller value."""
    inner = RecordActions(gym.make("TurniLinear-v0"))
    env = StrategyActionWrapper(inner, "middle", StrategyParams(alpha=0.5))
    env.reset(seed=0)
    y_hat = None
    for t in range(40):
        y_K = np.array([np.sin(0.1 * t), -np.sin(0.1 * t)], np.float32)
        _, _, _, _, info = env.step(y_K)
        expected = y_K if y_hat is None else np.clip(0.5 * y_K + 0.5 * np.clip(y_hat, -1, 1), -1, 1)
        assert np.allclose(inner.actions[-1], expected, atol=1e-6)
        assert np.allclose(info[INFO_Y], expected, atol=1e-6)
        assert info[INFO_ACTIVE] == (y_hat is not None)
        y_hat = env.world_model.last.virtual_action  # the strategy wrapper's own model
    assert not np.allclose(
        np.array(inner.actions)[1:], [[np.sin(0.1 * t), -np.sin(0.1 * t)] for t in range(1, 40)]
    )


def test_strategy_uses_the_inner_curiosity_model() -> None:
    env = StrategyActionWrapper(
        BackwardModellingCuriosity(gym.make("TurniLinear-v0")), "far", StrategyParams(rho=0.0)
    )
    env.reset(seed=2)
    prev_virtual = None
    for _ in range(20):
        _, _, _, _, info = env.step(np.array([0.3, -0.3], np.float32))
        if prev_virtual is not None and info[INFO_ACTIVE]:  # FAR with rho 0: y = y_hat of the last step
            assert np.allclose(info[INFO_Y], np.clip(prev_virtual, -1, 1), atol=1e-6)
        prev_virtual = info[INFO_VIRTUAL]
    assert env._own_model is None  # no second model was learnt
    assert env.world_model is env.env.world_model


def test_any_callable_is_the_restricted_controller() -> None:
    """The thesis's Turni controller (a closure over the step count) through FARLIMIT, driven by drive()."""
    from agents.rl.playback import drive

    t = [0]

    def turni(obs: np.ndarray) -> np.ndarray:  # y1 = -y2 = sin(omega t), §6.2
        t[0] += 1
        return np.array([np.sin(0.1 * t[0]), -np.sin(0.1 * t[0])])

    env = StrategyActionWrapper(
        BackwardModellingCuriosity(gym.make("TurniLinear-v0")), "farlimit", StrategyParams(rho=0.05, limit=10)
    )
    out = drive(env, turni, steps=400, seed=0)
    assert np.allclose(out.action[:, 0], -out.action[:, 1])  # the controller only rotates
    assert out.active.any() and not out.active.all()  # short active periods
    active = out.active
    assert np.abs(out.sent[active, 0] + out.sent[active, 1]).max() > 0.05  # queries go straight-ish
    assert np.array_equal(out.sent[~active], np.clip(out.action[~active], -1, 1).astype(np.float32))


def test_seeded_reset_reproduces_and_unseeded_reset_keeps_learning() -> None:
    env = BackwardModellingCuriosity(gym.make("Turni-v0"))
    actions = np.random.default_rng(1).uniform(-1, 1, size=(30, 2)).astype(np.float32)

    def rewards(seed: int | None) -> list[float]:
        env.reset(seed=seed)
        return [float(env.step(a)[1]) for a in actions]

    first = rewards(4)
    assert rewards(4) == first  # reset(seed) re-initialises the world model
    assert rewards(None) != first  # reset() keeps the model: it learns across episodes


def test_make_vec_with_the_wrappers() -> None:
    envs = gym.make_vec(
        "TurniLinear-v0", num_envs=3, vectorization_mode="sync",
        wrappers=[lambda e: StrategyActionWrapper(BackwardModellingCuriosity(e), "faradapt")],
    )  # fmt: skip
    obs, _ = envs.reset(seed=0)
    for _ in range(10):
        obs, reward, _, _, info = envs.step(envs.action_space.sample())
    assert obs.shape == (3, 2) and reward.shape == (3,)
    assert np.all(np.asarray(info[INFO_SHIFT]) >= 0) and len(info[INFO_SHIFT]) == 3
    envs.close()


def test_bad_parameters_are_named() -> None:
    with pytest.raises(
        ValueError, match=re.escape("intrinsic must be one of ('shift', 'error', 'none'), got 'shfit'")
    ):
        CuriosityParams("shfit")
    with pytest.raises(ValueError, match="did you mean 'action\\+obs'"):
        WorldModelParams(inputs="action+ob")
    with pytest.raises(ValueError, match=re.escape("init 'identity' (W = I) needs the linear model")):
        WorldModelParams(init="identity", inputs="action+obs")
    with pytest.raises(ValueError, match=re.escape("init must be a number in (0, 10] or 'identity'")):
        WorldModelParams(init="x")
    with pytest.raises(ValueError, match=re.escape("coef must be a finite number >= 0, got -1.0")):
        CuriosityParams(coef=-1.0)
    with pytest.raises(ValueError, match="rule must be one of .* got 'backmodl'.*did you mean 'backmodel'"):
        BackwardModellingCuriosity(gym.make("TurniLinear-v0"), model=WorldModelParams(rule="backmodl"))
    with pytest.raises(ValueError, match="unknown strategy 'midle'.*did you mean 'middle'"):
        StrategyActionWrapper(gym.make("TurniLinear-v0"), "midle")
    with pytest.raises(ValueError, match="the action space must be a 1-D gymnasium.spaces.Box"):
        BackwardModellingCuriosity(gym.make("CartPole-v1"))


def test_world_model_identity_init_is_the_correct_model() -> None:
    """init 'identity' (the loop's option, shared through agents.params.ModelParams) starts at W = A = I."""
    model = OnlineWorldModel(WorldModelParams(init="identity", damping=0.0), 2, 2, np.random.default_rng(0))
    np.testing.assert_array_equal(model.predict(np.array([0.3, -0.5])), [0.3, -0.5])
    assert model.det(np.zeros(2)) == 1.0
