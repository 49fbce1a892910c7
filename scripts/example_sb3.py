"""The ~20 lines a user writes to train Stable-Baselines3 on Turni: ``python scripts/example_sb3.py``.

PPO learns to drive Turni-v0 forward and away from the walls (``task="forward"``); then the trained
policy drives one episode. With the curiosity wrapper the reward is the backward-modelling shift
instead (see ``turni train --intrinsic shift``).
"""

import gymnasium as gym
import torch
from stable_baselines3 import PPO

import turni_env  # noqa: F401  (registers Turni-v0 and TurniLinear-v0)

torch.set_num_threads(1)  # small MLPs: one thread is much faster on few cores

env = gym.make("Turni-v0", task="forward")
model = PPO("MlpPolicy", env, seed=0, verbose=0)
model.learn(total_timesteps=10_000)
model.save("ppo_turni")

obs, info = env.reset(seed=1)
episode_return = 0.0
for _ in range(1000):
    action, _ = model.predict(obs, deterministic=True)
    obs, reward, terminated, truncated, info = env.step(action)
    episode_return += float(reward)
    if terminated or truncated:
        break
print(f"episode return {episode_return:.1f}, final position ({info['x']:.2f}, {info['y']:.2f}) m")
