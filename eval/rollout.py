"""Run one episode of a ParallelEnv under a Policy and collect its curves and metrics.

``rollout(env, policy, seed)`` returns an ``Episode`` with per-step curves of every numeric info
key (for a ParallelEnv taken from the first agent still in the episode: the infos that metrics
read are the team's, shared by all agents) and of the reward: ``reward``, the single-agent env's
reward or the first live agent's (the team's, where the env's reward is shared), and for a
ParallelEnv ``team_reward``, the step's rewards summed over the agents and divided by the number
of ``possible_agents`` (its sum over the episode is the mean per-agent return, agents that finish
early included). ``rollout_lanes`` plays several envs at once in lockstep under a policy with
lanes (the sandbox's, one round trip per step for all). The leaderboard runner builds on this.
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


class _Play:
    """One episode's env loop: ``obs`` to act on, ``step(action)`` records the step's curves,
    ``done``, and ``episode()`` (``rollout`` and ``rollout_lanes`` share it)."""

    def __init__(self, env, seed: int):
        self.env, self.seed = env, seed
        self.multi = hasattr(env, "possible_agents")
        self.obs, _ = env.reset(seed=seed)
        self.curves: dict[str, list] = {"reward": []}
        if self.multi:
            self.curves["team_reward"] = []
            self.n_agents = len(env.possible_agents)
        self.steps = 0
        self.done = False

    def step(self, action) -> None:
        env, curves = self.env, self.curves
        if self.multi:
            self.obs, rewards, _, _, infos = env.step(action)
            first = next(iter(rewards))
            reward, info = rewards[first], infos[first]
            curves["team_reward"].append(float(sum(rewards.values())) / self.n_agents)
            self.done = not env.agents
        else:
            self.obs, reward, terminated, truncated, info = env.step(action)
            self.done = terminated or truncated
        curves["reward"].append(float(reward))
        for k, v in info.items():
            if isinstance(v, (bool, int, float, np.integer, np.floating)):
                curves.setdefault(k, []).append(float(v))
        self.steps += 1

    def episode(self) -> Episode:
        curves = {k: np.asarray(v, dtype=np.float64) for k, v in self.curves.items()}
        return Episode(self.seed, self.steps, curves)


def rollout(env, policy, seed: int, max_steps: int | None = None, callback=None) -> Episode:
    """Play one episode from ``env.reset(seed=seed)``; ``callback(env, step)`` after each step.

    Works for PettingZoo ParallelEnvs (``policy.act`` maps the observation dict to an action
    dict) and for single-agent Gymnasium envs (``policy.act`` maps an observation array to an
    action array).
    """
    play = _Play(env, seed)
    policy.reset(seed)
    while not play.done and (max_steps is None or play.steps < max_steps):
        play.step(policy.act(play.obs))
        if callback is not None:
            callback(env, play.steps)
    return play.episode()


def rollout_lanes(envs, policy, seeds) -> list[Episode]:
    """``rollout`` of ``envs[i]`` from seed ``seeds[i]`` for every ``i`` at once, in lockstep,
    under a policy with lanes (``eval.leaderboard.sandbox.SandboxedPolicy``:
    ``reset_lanes(seeds)`` starts one fresh policy per lane, ``act_lanes({lane: obs})`` answers
    the lanes still playing in one call). Each episode equals ``rollout`` of its env and seed, bit
    for bit."""
    plays = [_Play(env, seed) for env, seed in zip(envs, seeds, strict=True)]
    policy.reset_lanes(list(seeds))
    while True:
        live = {i: play.obs for i, play in enumerate(plays) if not play.done}
        if not live:
            break
        for i, action in policy.act_lanes(live).items():
            plays[i].step(action)
    return [play.episode() for play in plays]
