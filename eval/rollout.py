"""Run one episode of a ParallelEnv under a Policy and collect its curves and metrics.

``rollout(env, policy, seed)`` returns an ``Episode`` with per-step curves of every numeric info
key (for a ParallelEnv taken from the first agent still in the episode: the infos that metrics
read are the team's, shared by all agents) and of the reward: ``reward``, the single-agent env's
reward or the first live agent's (the team's, where the env's reward is shared), and for a
ParallelEnv ``team_reward``, the step's rewards summed over the agents and divided by the number
of ``possible_agents`` (its sum over the episode is the mean per-agent return, agents that finish
early included). The leaderboard runner builds on this.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Episode:
    seed: int
    steps: int
    curves: dict = field(default_factory=dict)  # name -> (steps,) array

    def final(self, key: str) -> float:
        return float(self.curves[key][-1])


def rollout(env, policy, seed: int, max_steps: int | None = None, callback=None) -> Episode:
    """Play one episode from ``env.reset(seed=seed)``; ``callback(env, step)`` after each step.

    Works for PettingZoo ParallelEnvs (``policy.act`` maps the observation dict to an action
    dict) and for single-agent Gymnasium envs (``policy.act`` maps an observation array to an
    action array).
    """
    multi = hasattr(env, "possible_agents")
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    curves: dict[str, list] = {"reward": []}
    if multi:
        curves["team_reward"] = []
        n_agents = len(env.possible_agents)
    steps = 0
    done = False
    while not done and (max_steps is None or steps < max_steps):
        if multi:
            obs, rewards, _, _, infos = env.step(policy.act(obs))
            first = next(iter(rewards))
            reward, info = rewards[first], infos[first]
            curves["team_reward"].append(float(sum(rewards.values())) / n_agents)
            done = not env.agents
        else:
            obs, reward, terminated, truncated, info = env.step(policy.act(obs))
            done = terminated or truncated
        curves["reward"].append(float(reward))
        for k, v in info.items():
            if isinstance(v, (bool, int, float, np.integer, np.floating)):
                curves.setdefault(k, []).append(float(v))
        steps += 1
        if callback is not None:
            callback(env, steps)
    return Episode(seed, steps, {k: np.asarray(v, dtype=np.float64) for k, v in curves.items()})
