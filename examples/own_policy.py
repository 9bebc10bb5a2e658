"""Write your own Policy and score it the way the leaderboard does (eval.rollout)."""

import numpy as np

import baselines
import marl_sampling
from eval.rollout import rollout


class SpiralPolicy(baselines.Policy):
    """Every vehicle flies a slow circle: its velocity command turns at a fixed rate."""

    name = "spiral"
    privileged = False  # reads nothing beyond the observations and the published config

    def reset(self, seed=None):
        super().reset(seed)
        self.t = 0

    def act(self, observations):
        self.t += 1
        angle = 0.05 * self.t
        command = np.array([np.cos(angle), np.sin(angle)], dtype=np.float32)
        return {agent: command for agent in observations}


env = marl_sampling.make("target_detection_v0", n_vehicles=3, horizon=200)
for policy in (SpiralPolicy(env), baselines.make("random", env)):
    episode = rollout(env, policy, seed=0)
    print(f"{policy.name}: {episode.steps} steps, coverage {episode.final('coverage'):.2f}")
