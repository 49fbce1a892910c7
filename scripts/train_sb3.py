"""Train Stable-Baselines3 on Turni with plain Gymnasium: ``python scripts/train_sb3.py [--steps N]``.

PPO learns to drive Turni-v0 forward and away from the walls (``task="forward"``), on 4 envs of
``gym.make_vec(..., "sync")`` handed to SB3 through ``agents.rl.to_sb3``; then the trained policy drives
one episode. ``--curiosity`` adds the backward-modelling shift as an intrinsic reward (what
``turni train --intrinsic shift`` does).
"""

import argparse

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

import turni_env  # noqa: F401  (registers Turni-v0 and TurniLinear-v0)
from agents.rl import BackwardModellingCuriosity, CuriosityParams, to_sb3

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--steps", type=int, default=20_000, help="env steps to train (whole rollouts)")
parser.add_argument("--curiosity", action="store_true", help="add the shift-norm curiosity reward")
args = parser.parse_args()
torch.set_num_threads(1)  # small MLPs: one thread is much faster on few cores

wrappers = [lambda env: BackwardModellingCuriosity(env, CuriosityParams(coef=0.1))] if args.curiosity else []
envs = gym.make_vec("Turni-v0", num_envs=4, vectorization_mode="sync", wrappers=wrappers, task="forward")
model = PPO("MlpPolicy", VecMonitor(to_sb3(envs)), n_steps=256, seed=0, verbose=0)
model.learn(total_timesteps=args.steps)
print(f"trained {model.num_timesteps} env steps")

env = gym.make("Turni-v0", task="forward")
obs, info = env.reset(seed=1)
episode_return = 0.0
for _ in range(1000):
    action = model.predict(obs, deterministic=True)[0]
    obs, reward, terminated, truncated, info = env.step(action)
    episode_return += float(reward)
    if terminated or truncated:
        break
print(f"episode return {episode_return:.1f}, final position ({info['x']:.2f}, {info['y']:.2f}) m")
