"""TorchRL: the batched adapter (B copies in TorchRL's multi-agent layout) and TorchRL's own
PettingZooWrapper around the PettingZoo env; both pass TorchRL's check_env_specs.

Needs the ``marl`` extra: ``pip install '.[marl]' --constraint constraints.txt``."""

import torch
from torchrl.envs import PettingZooWrapper
from torchrl.envs.utils import check_env_specs

from marl_sampling.envs import target_detection_v0
from marl_sampling.integrations.torchrl import make_env

torch.set_num_threads(1)
torch.manual_seed(0)  # the random actions of the rollouts below: the same numbers every run

batched = make_env("target_detection_v0", num_envs=4, seed=0, n_vehicles=2, horizon=30)
check_env_specs(batched)
rollout = batched.rollout(10)
reward = rollout["next", "agents", "reward"]  # (4, 10, 2, 1)
obs = rollout["next", "agents", "observation"]
print("batched rollout:", tuple(reward.shape), f"mean observation {obs.mean():.6f}")

wrapped = PettingZooWrapper(
    target_detection_v0.parallel_env(n_vehicles=2, horizon=30), use_mask=True, seed=0
)
check_env_specs(wrapped)
wrapped_rollout = wrapped.rollout(10)
obs = wrapped_rollout["next", "quad", "observation"]  # its group: the agents' name prefix
print("wrapped rollout:", wrapped_rollout.batch_size, f"mean observation {obs.mean():.6f}")
