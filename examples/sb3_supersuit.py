"""SuperSuit + stable-baselines3: one PPO policy shared by every agent (parameter sharing).

Needs the ``train`` extra: ``pip install '.[train]' --constraint constraints.txt``."""

import supersuit as ss
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecMonitor

from marl_sampling.envs import target_detection_v0

torch.set_num_threads(1)  # small MLPs: one thread is fastest and leaves the other cores free
# SB3's own randomness (torch, and NumPy's global generator that shuffles the minibatches), as
# PPO(seed=0) would seed it; PPO(seed=...) would also call vec.seed, which ConcatVecEnv lacks
set_random_seed(0)

env = target_detection_v0.parallel_env(n_vehicles=2, horizon=64, grid_n=20)
env.reset(seed=0)  # the episodes SB3 starts with reset() go on from this seed's generators
vec = ss.pettingzoo_env_to_vec_env_v1(env)  # one SB3 sub-env per agent
vec = ss.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="stable_baselines3")
vec = VecMonitor(vec)  # episode returns and lengths in the logs
model = PPO("MlpPolicy", vec, n_steps=32, batch_size=64, n_epochs=1, verbose=0)
model.learn(total_timesteps=256)
print("trained for", model.num_timesteps, "agent steps")
print(f"mean value estimate of the last rollout: {model.rollout_buffer.values.mean():.6f}")
