"""The ``Policy`` interface shared by every baseline and every trained policy.

A policy maps the dict of observations of a PettingZoo ParallelEnv to a dict of actions:

    policy.reset(seed)                    # at the start of each episode
    actions = policy.act(observations)    # {agent: action}

``privileged`` is True when the policy uses knowledge beyond the observations and the env's
published configuration (the leaderboard shows the flag). Analytic baselines read geometry from
``env.cfg`` and the observation layout from ``env.observation_layout``; both are public.
"""

from __future__ import annotations

import numpy as np


class Policy:
    """Base class: subclasses set ``name``, ``privileged`` and ``envs`` and implement ``act``.

    ``envs`` : the env ids the policy supports (None: any env); a later version of a listed id
    is supported too, through its registry record (``registry.inherited``: ``gp_coverage_v1``
    through ``gp_coverage_v0``); ``baselines.supporting(env_id)`` and ``baselines.supports``
    read it, so eval, the soak and train find a baseline's envs here."""

    name: str = "policy"
    privileged: bool = False
    envs: tuple[str, ...] | None = None

    def __init__(self, env):
        self.env = env
        self._rng = np.random.default_rng()

    def reset(self, seed=None) -> None:
        """Start an episode; ``seed`` seeds any randomness of the policy itself."""
        self._rng = np.random.default_rng(seed)

    def act(self, observations: dict) -> dict:  # pragma: no cover - abstract
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, privileged={self.privileged})"
