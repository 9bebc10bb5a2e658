"""Batched team envs: ``make_vec(env_id, num_envs, **config)`` steps B copies in one call.

``TeamVectorEnv`` is the one adapter from a *task* (the env's step over B copies, on arrays) to
the arrays a learner wants. Shapes, with B copies of N agents:

| call / attribute            | returns                                                        |
|-----------------------------|----------------------------------------------------------------|
| ``reset(seed, options)``    | ``obs`` float32 (B, N, D), ``info`` (below)                    |
| ``step(actions)``           | ``obs`` (B, N, D), ``rewards`` float64 (B, N), ``terminated``, |
|                             | ``truncated`` bool (B, N), ``info``                            |
| ``state()``                 | float32 (B, S): each copy's ``state()`` of the single env      |
| ``active``                  | bool (B, N): the agents still in their copy's episode          |
| ``single_observation_space``| the single env's ``Box`` (D,); ``single_action_space`` (A,)    |
| ``observation_space``, ...  | ``Box`` (B, N, D), ``action_space`` (B, N, A), ``state_space`` |
|                             | (B, S)                                                         |

The observation layout (``observation_layout``), config fields and meaning of every entry are
the single env's (its module docstring); agent n of a copy is ``possible_agents[n]``.

Actions: a real array (B, N, A), as the single env's action space documents (planar velocity
fractions, norms clipped to 1). A wrong shape, a non-real dtype, NaN or inf in an active agent's
slot raise ``ValueError`` naming the copy and the agent, before any copy is stepped (nothing is
half-applied). The slots of agents that have left are ignored.

Seeds: ``reset(seed=s)`` with an int seeds copy i with ``s + i``; with a list of B ints, copy i
with ``seed[i]``; with None, each copy continues its own generators (a fresh copy draws fresh
entropy). Copy i seeded with s replays, bit for bit, the episode of ``marl_sampling.make(env_id,
**config)`` reset with ``seed=s`` under the same actions (observations, rewards, flags, infos and
``state()``), and each of its later episodes replays that single env's next ``reset()`` (no
seed: the env's generators continue), as ``tests/test_vector.py`` checks.

Auto-reset (Gymnasium 1.x ``AutoresetMode`` names, ``autoreset_mode=``):

* ``"same_step"`` (default, what stable-baselines3 and most MARL trainers expect): a copy whose
  episode ends in a step is reset within that step; the step returns the new episode's first
  observation for it, and ``info["final_obs"]`` (B, N, D), ``info["final_info"]`` (a dict of
  (B, N) arrays) hold the ended episode's last ones, for the copies flagged in
  ``info["_final_obs"]`` (B,) (zeros elsewhere), with ``info["final_state"]`` (B, S) its last
  ``state()``. Its rewards and flags are the ended episode's.
* ``"disabled"``: nothing resets itself; ``reset(options={"reset_mask": mask})`` resets the copies
  of the (B,) bool mask (TorchRL's partial reset). Stepping a finished copy raises ``ValueError``.
* ``"next_step"`` (Gymnasium's default) is not offered: it would need a step that moves only
  some copies.

Agents that leave early (``proximity_flight_v0``: goal reached or crashed) keep their slot
until the copy's episode ends ("black death", as SuperSuit and BenchMARL do): after the step in
which they terminated, their observation is zeros, their reward 0, ``terminated`` stays True
and ``active`` is False.

Infos: a dict of (B, N) arrays, one per numeric info key of the single env's per-agent infos
(float64, int64 or bool; an agent that has left reports 0), plus ``info["active"]`` (B, N).

Tasks. ``TeamVectorEnv`` takes any object with the attributes ``num_envs``, ``possible_agents``,
``observation_layout``, ``obs_dim``, ``act_dim``, ``state_dim``, ``active`` and the methods
``reset_copy(i, seed)``, ``step(actions)`` -> ``(rewards, terminated, truncated)``,
``observations()``, ``infos()``, ``state()``. An env module's ``Task`` (``target_detection``'s
steps all copies in numba kernels; its PettingZoo env is the same task with B = 1) is used when
there is one; otherwise ``LoopTask`` steps B single envs one after another (same episodes, no
speed-up).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

AUTORESET_MODES = ("same_step", "disabled")


class LoopTask:
    """B single PettingZoo envs behind the task interface (the fallback of ``make_vec``)."""

    def __init__(self, make_env, num_envs: int):
        self.envs = [make_env() for _ in range(num_envs)]
        first = self.envs[0]
        self.num_envs = num_envs
        self.possible_agents = list(first.possible_agents)
        self.observation_layout = dict(first.observation_layout)
        agent = self.possible_agents[0]
        self.obs_dim = first.observation_space(agent).shape[0]
        self.act_dim = first.action_space(agent).shape[0]
        self.state_dim = first.state_space.shape[0]
        self.cfg = first.cfg
        n = len(self.possible_agents)
        self.active = np.zeros((num_envs, n), np.bool_)
        self._obs = np.zeros((num_envs, n, self.obs_dim), np.float32)
        self._infos: list[list[dict]] = [[{} for _ in range(n)] for _ in range(num_envs)]

    def _store(self, i, obs, infos):
        self._obs[i] = 0.0
        for k, agent in enumerate(self.possible_agents):
            if agent in obs:
                self._obs[i, k] = obs[agent]
            self._infos[i][k] = infos.get(agent, {})
        self.active[i] = [a in self.envs[i].agents for a in self.possible_agents]

    def reset_copy(self, i: int, seed) -> None:
        obs, infos = self.envs[i].reset(seed=seed)
        self._store(i, obs, infos)

    def step(self, actions):
        B, N = self.active.shape
        rewards = np.zeros((B, N))
        terminated = np.zeros((B, N), np.bool_)
        truncated = np.zeros((B, N), np.bool_)
        for i, env in enumerate(self.envs):
            was = self.active[i].copy()
            live = [a for k, a in enumerate(self.possible_agents) if was[k]]
            index = {a: k for k, a in enumerate(self.possible_agents)}
            obs, rew, term, trunc, infos = env.step({a: actions[i, index[a]] for a in live})
            terminated[i] = ~was  # agents gone before this step stay terminated
            for a in live:
                k = index[a]
                rewards[i, k] = rew[a]
                terminated[i, k] = term[a]
                truncated[i, k] = trunc[a]
            self._store(i, obs, infos)
        return rewards, terminated, truncated

    def observations(self):
        return self._obs.copy()

    def infos(self) -> dict:
        return stack_infos(self._infos)

    def state(self):
        return np.stack([env.state() for env in self.envs]).astype(np.float32)

    def close(self):
        for env in self.envs:
            env.close()


def stack_infos(per_copy: list[list[dict]]) -> dict:
    """{key: (B, N) array} of the numeric entries of per-agent info dicts (0 where absent)."""
    B, N = len(per_copy), len(per_copy[0])
    keys: dict[str, type] = {}
    for row in per_copy:
        for d in row:
            for k, v in d.items():
                if isinstance(v, (bool, np.bool_)):
                    keys.setdefault(k, np.bool_)
                elif isinstance(v, (int, np.integer)):
                    keys.setdefault(k, np.int64)
                elif isinstance(v, (float, np.floating)):
                    keys[k] = np.float64
    out = {k: np.zeros((B, N), t) for k, t in keys.items()}
    for i, row in enumerate(per_copy):
        for n, d in enumerate(row):
            for k in keys:
                if k in d:
                    out[k][i, n] = d[k]
    return out


class TeamVectorEnv:
    """B copies of a team env stepped in one call; see the module docstring."""

    def __init__(self, task, autoreset_mode: str = "same_step"):
        if autoreset_mode not in AUTORESET_MODES:
            raise ValueError(
                f"autoreset_mode must be one of {AUTORESET_MODES}, got {autoreset_mode!r}"
            )
        self.task = task
        self.autoreset_mode = autoreset_mode
        self.metadata = {"autoreset_mode": autoreset_mode}
        self.num_envs = task.num_envs
        self.possible_agents = list(task.possible_agents)
        self.n_agents = len(self.possible_agents)
        self.observation_layout = dict(task.observation_layout)
        B, N = self.num_envs, self.n_agents
        D, A, S = task.obs_dim, task.act_dim, task.state_dim
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (D,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (A,), np.float32)
        self.single_state_space = spaces.Box(-np.inf, np.inf, (S,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (B, N, D), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (B, N, A), np.float32)
        self.state_space = spaces.Box(-np.inf, np.inf, (B, S), np.float32)
        self._started = np.zeros(B, np.bool_)
        self._done = np.zeros(B, np.bool_)

    @property
    def cfg(self):
        return self.task.cfg

    @property
    def active(self) -> np.ndarray:
        return self.task.active.copy()

    def _seeds(self, seed) -> list:
        B = self.num_envs
        if seed is None:
            return [None] * B
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            if seed < 0:
                raise ValueError(f"seed must be a non-negative integer, got {seed}")
            return [int(seed) + i for i in range(B)]
        seeds = list(seed) if isinstance(seed, (list, tuple, np.ndarray)) else None
        if seeds is None or len(seeds) != B:
            raise ValueError(f"seed must be None, an int or a list of {B} ints, got {seed!r}")
        for i, s in enumerate(seeds):
            ok = s is None or (isinstance(s, (int, np.integer)) and not isinstance(s, bool))
            if not ok or (s is not None and s < 0):
                raise ValueError(f"seed of copy {i} must be a non-negative int or None, got {s!r}")
        return [None if s is None else int(s) for s in seeds]

    def reset(self, seed=None, options=None):
        """Reset every copy (or those of ``options["reset_mask"]``); see the module docstring."""
        seeds = self._seeds(seed)
        mask = np.ones(self.num_envs, np.bool_)
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({self.num_envs},), "
                    f"got {mask.dtype} {mask.shape}"
                )
        for i in np.flatnonzero(mask):
            self.task.reset_copy(int(i), seeds[i])
        self._started |= mask
        self._done &= ~mask
        info = self.task.infos()
        info["active"] = self.task.active.copy()
        return self.task.observations(), info

    def check_actions(self, actions) -> np.ndarray:
        """The actions as float64 (B, N, A), or ``ValueError`` naming the copy and agent."""
        B, N, A = self.action_space.shape
        a = np.asarray(actions)
        if a.dtype.kind not in "fiu":
            raise ValueError(f"actions must be a real array of shape {(B, N, A)}, got {a.dtype}")
        if a.shape != (B, N, A):
            raise ValueError(
                f"actions must have shape {(B, N, A)} (copies, agents, action), got {a.shape}"
            )
        a = a.astype(np.float64)
        active = self.task.active
        bad = ~np.isfinite(a).all(axis=2) & active
        if bad.any():
            i, n = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(
                f"action of copy {i}, agent {self.possible_agents[n]!r} is not finite: {a[i, n]}"
            )
        return np.where(active[:, :, None], a, 0.0)

    def step(self, actions):
        if not self._started.all():
            raise ValueError(
                f"copies {np.flatnonzero(~self._started).tolist()} were never reset; "
                "call reset() first"
            )
        if self._done.any():
            raise ValueError(
                f"copies {np.flatnonzero(self._done).tolist()} have finished their "
                "episodes; reset them (options={'reset_mask': ...})"
            )
        a = self.check_actions(actions)
        rewards, terminated, truncated = self.task.step(a)
        obs = self.task.observations()
        info = self.task.infos()
        info["active"] = self.task.active.copy()
        ended = ~self.task.active.any(axis=1)
        if ended.any():
            if self.autoreset_mode == "same_step":
                final_info = {
                    k: np.where(ended[:, None], v, np.zeros_like(v)) for k, v in info.items()
                }
                info["final_info"] = final_info
                info["final_obs"] = np.where(ended[:, None, None], obs, 0.0).astype(np.float32)
                info["_final_obs"] = ended.copy()
                info["final_state"] = np.where(ended[:, None], self.task.state(), 0.0).astype(
                    np.float32
                )
                for i in np.flatnonzero(ended):
                    self.task.reset_copy(int(i), None)
                obs = self.task.observations()
                fresh = self.task.infos()
                for k in fresh:
                    info[k] = fresh[k]
                info["active"] = self.task.active.copy()
            else:
                self._done |= ended
        return obs, rewards, terminated, truncated, info

    def state(self) -> np.ndarray:
        return self.task.state()

    def close(self) -> None:
        close = getattr(self.task, "close", None)
        if close is not None:
            close()

    def __repr__(self):
        return (
            f"TeamVectorEnv({self.cfg.__class__.__name__}, num_envs={self.num_envs}, "
            f"autoreset_mode={self.autoreset_mode!r})"
        )


def make_vec(env_id: str, num_envs: int, autoreset_mode: str = "same_step", **config):
    """``num_envs`` copies of a registered team env (a ``TeamVectorEnv``); ``config`` overrides
    the env's config fields as in ``marl_sampling.make``."""
    from marl_sampling import registry
    from marl_sampling._validation import positive_int

    B = positive_int(num_envs, "num_envs")
    spec = registry.spec(env_id)
    if spec.kind != "parallel":
        raise ValueError(
            f"{env_id} is a single-agent Gymnasium env: use gymnasium.make_vec("
            f"{spec.gymnasium_id!r}, num_envs={B}, vectorization_mode='vector_entry_point')"
        )
    module = spec.load()
    task_class = getattr(module, "Task", None)
    if task_class is not None:
        cfg = module.raw_env.config_class
        from marl_sampling.envs._common import build_config

        task = task_class(build_config(cfg, config.pop("config", None), **config), B)
    else:
        module.parallel_env(**config)  # a bad config raises here, once
        task = LoopTask(lambda: module.parallel_env(**config), B)
    return TeamVectorEnv(task, autoreset_mode)
