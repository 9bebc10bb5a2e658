"""A minimal ParallelEnv that follows every convention the conformance suite checks.

It stands in for the real environments in ``tests/envs/test_conformance.py`` so that the suite is
itself tested: the probe must pass, and its broken variants must fail.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec, wrappers


class raw_env(ParallelEnv):  # noqa: N801 - PettingZoo's naming convention
    metadata = {
        "name": "probe_v0",
        "render_modes": ["rgb_array", "human"],
        "is_parallelizable": True,
    }

    def __init__(self, n_agents: int = 2, horizon: int = 20, render_mode=None, fresh_spaces=False):
        self.possible_agents = [f"quad_{i}" for i in range(n_agents)]
        self.horizon = horizon
        self.render_mode = render_mode
        self.fresh_spaces = fresh_spaces
        self._rng = np.random.default_rng()
        # one space object per agent, held by the instance (a class-level cache such as
        # functools.cache on the method would keep every env alive)
        self.observation_spaces = {a: self._obs_space() for a in self.possible_agents}
        self.action_spaces = {
            a: spaces.Box(-1.0, 1.0, (2,), np.float32) for a in self.possible_agents
        }

    def _obs_space(self):
        return spaces.Box(-np.inf, np.inf, (3,), np.float32)

    def observation_space(self, agent):
        return self._obs_space() if self.fresh_spaces else self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self._t = 0
        self._pos = self._rng.uniform(-1, 1, (len(self.agents), 2))
        return self._observe(), {a: {} for a in self.agents}

    def _observe(self):
        frac = self._t / self.horizon
        return {a: np.array([*self._pos[i], frac], np.float32) for i, a in enumerate(self.agents)}

    def step(self, actions):
        for i, a in enumerate(self.agents):
            self._pos[i] += 0.1 * np.asarray(actions[a], float)
        self._t += 1
        obs = self._observe()
        reward = float(-np.abs(self._pos).sum())
        rewards = {a: reward for a in self.agents}
        terms = {a: False for a in self.agents}
        truncs = {a: self._t >= self.horizon for a in self.agents}
        infos = {a: {} for a in self.agents}
        if self._t >= self.horizon:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def render(self):
        if self.render_mode == "rgb_array":
            return np.zeros((8, 8, 3), np.uint8)
        return None

    def state(self):
        return self._pos.astype(np.float32).ravel()


def parallel_env(**config):
    return raw_env(**config)


def env(**config):
    return wrappers.OrderEnforcingWrapper(parallel_to_aec(raw_env(**config)))
