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
seed: the env's generators continue), as ``tests/envs/test_vector.py`` checks.

Auto-reset (``autoreset_mode=``, Gymnasium 1.x's ``AutoresetMode``: a member, its value or its
snake-case name):

* ``SAME_STEP`` (``"SameStep"``, ``"same_step"``; the default, what stable-baselines3 and most
  MARL trainers expect): a copy whose episode ends in a step is reset within that step; the
  step returns the new episode's first observation for it, and ``info["final_obs"]``
  (B, N, D), ``info["final_info"]`` (a dict of (B, N) arrays) hold the ended episode's last
  ones, for the copies flagged in ``info["_final_obs"]`` (B,) (zeros elsewhere), with
  ``info["final_state"]`` (B, S) its last ``state()``. Its rewards and flags are the ended
  episode's.
* ``DISABLED``: nothing resets itself; ``reset(options={"reset_mask": mask})`` resets the copies
  of the (B,) bool mask (TorchRL's partial reset). Stepping a finished copy raises ``ValueError``.
* ``NEXT_STEP`` (Gymnasium's default, and that of the single-agent ``BatchVectorEnv`` below)
  is not offered for team envs: it would need a step that moves only some copies.

Agents that leave early (``proximity_flight_v0``: goal reached or crashed) keep their slot
until the copy's episode ends ("black death", as SuperSuit and BenchMARL do): after the step in
which they terminated, their observation is zeros, their reward 0, ``terminated`` stays True
and ``active`` is False.

Infos: a dict of (B, N) arrays, one per numeric info key of the single env's per-agent infos
(float64, int64 or bool; an agent that has left reports 0), plus ``info["active"]`` (B, N).

Tasks. ``TeamVectorEnv`` takes any ``envs.task.BatchedTask`` (the attributes ``num_envs``,
``possible_agents``, ``observation_layout``, ``obs_dim``, ``act_dim``, ``state_dim``,
``obs_bound``, ``active`` and the methods ``reset_copy(i, seed)``, ``step(actions, live)`` ->
``(rewards, terminated, truncated)``, ``observations()``, ``infos()``, ``state()``). An env
module's ``Task`` (``target_detection``'s and ``proximity_flight``'s step all copies in numba
kernels; their PettingZoo envs are the same tasks with B = 1) is used when there is one;
otherwise (``gp_coverage_v0``) ``LoopTask`` steps B single envs one after another (same
episodes, no speed-up). ``BatchVectorEnv`` is the Gymnasium face of a one-agent task (the
single-agent envs' ``QuadrotorWindBatch`` and ``PitchStandBatch``).
"""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from marl_sampling._validation import check_cost, positive_int, reset_options, seed_value
from marl_sampling.envs._common import build_config, check_copy_actions
from marl_sampling.envs.task import held_step, task_spaces

TEAM_AUTORESET_MODES = (AutoresetMode.SAME_STEP, AutoresetMode.DISABLED)


def autoreset_mode_of(mode) -> AutoresetMode:
    """Gymnasium's ``AutoresetMode`` of ``mode``: a member, its value (``"SameStep"``) or its
    name in snake case (``"same_step"``); ``ValueError`` otherwise."""
    if isinstance(mode, AutoresetMode):
        return mode
    for m in AutoresetMode:
        if mode in (m.value, m.name.lower()):
            return m
    known = [m.value for m in AutoresetMode] + [m.name.lower() for m in AutoresetMode]
    raise ValueError(f"autoreset_mode must be one of {known}, got {mode!r}")


class LoopTask:
    """B single PettingZoo envs behind the task interface (``envs.task.BatchedTask``; the
    fallback of ``make_vec``, and the one copy of ``gp_coverage``'s own PettingZoo env). Each
    env provides ``reset_episode(seed)`` and ``step_once(actions)``: its reset and one step of
    ``dt`` (the held decision is ``envs.task.held_step``'s). Agents leave when every agent's
    episode ends (``gp_coverage`` has no other end)."""

    def __init__(self, make_env, num_envs: int):
        self._setup([make_env() for _ in range(num_envs)])

    @classmethod
    def of(cls, envs: list) -> LoopTask:
        """The task over the given envs (copy i is ``envs[i]``)."""
        task = cls.__new__(cls)
        task._setup(list(envs))
        return task

    def _setup(self, envs: list) -> None:
        self.envs = envs
        first = self.envs[0]
        num_envs = len(envs)
        self.num_envs = num_envs
        self.possible_agents = list(first.possible_agents)
        self.observation_layout = dict(first.observation_layout)
        agent = self.possible_agents[0]
        self.obs_dim = first.observation_space(agent).shape[0]
        self.act_dim = first.action_space(agent).shape[0]
        self.state_dim = first.state_space.shape[0]
        self.obs_bound = float(first.observation_space(agent).high.max())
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
        obs, infos = self.envs[i].reset_episode(seed=seed)
        self._store(i, obs, infos)

    def step(self, actions, live=None):
        B, N = self.active.shape
        rewards = np.zeros((B, N))
        terminated = np.zeros((B, N), np.bool_)
        truncated = np.zeros((B, N), np.bool_)
        index = {a: k for k, a in enumerate(self.possible_agents)}
        for i, env in enumerate(self.envs):
            if live is not None and not live[i]:
                continue  # left as it was
            was = self.active[i].copy()
            agents = [a for k, a in enumerate(self.possible_agents) if was[k]]
            obs, rew, term, trunc, infos = env.step_once({a: actions[i, index[a]] for a in agents})
            terminated[i] = ~was  # agents gone before this step stay terminated
            for a in agents:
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

    def agent_infos(self, i: int) -> list[dict]:
        """Copy i's per-agent info dicts of its last step or reset, as its env made them."""
        return self._infos[i]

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

    def __init__(self, task, autoreset_mode=AutoresetMode.SAME_STEP):
        autoreset_mode = autoreset_mode_of(autoreset_mode)
        if autoreset_mode not in TEAM_AUTORESET_MODES:
            raise ValueError(
                f"autoreset_mode of a team env must be SameStep or Disabled, got "
                f"{autoreset_mode.value!r}"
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

    def reset(self, seed=None, options=None):
        """Reset every copy (or those of ``options["reset_mask"]``); see the module docstring."""
        mask = reset_copies(self.task, seed, options)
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
        rewards, terminated, truncated, obs, info = held_step(self.task, a)
        info["active"] = self.task.active.copy()
        ended = ~self.task.active.any(axis=1)
        if ended.any():
            if self.autoreset_mode == AutoresetMode.SAME_STEP:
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
            f"autoreset_mode={self.autoreset_mode.value!r})"
        )


def make_vec(env_id: str, num_envs: int, autoreset_mode=None, threaded: bool = False, **config):
    """``num_envs`` copies of a registered env; ``config`` overrides the env's config fields as
    in ``marl_sampling.make``. A team env gives a ``TeamVectorEnv``; a single-agent Gymnasium env
    its ``BatchVectorEnv`` (what ``gymnasium.make_vec(id, num_envs,
    vectorization_mode="vector_entry_point")`` builds). ``autoreset_mode``: a Gymnasium
    ``AutoresetMode`` (or its value or snake-case name); by default ``SameStep`` for a team env,
    Gymnasium's ``NextStep`` for a single-agent one. ``threaded``: spread the copies over numba's
    threads where the env's kernels can (``target_detection_v0``, ``proximity_flight_v0``,
    ``quadrotor_wind_v0``; the same episodes at any thread count); ``ValueError`` for the
    others."""
    from marl_sampling import registry

    B = positive_int(num_envs, "num_envs")
    spec = registry.spec(env_id)
    module = spec.load()
    if not isinstance(threaded, bool):  # 1 == True, so a membership test would pass it
        raise ValueError(f"threaded must be True or False, got {threaded!r}")
    if spec.kind != "parallel":  # a single-agent env: its Gymnasium VectorEnv
        mode = AutoresetMode.NEXT_STEP if autoreset_mode is None else autoreset_mode
        if threaded:
            config["threaded"] = True  # an env without threads refuses it by name
        return module.vector_env(B, autoreset_mode=autoreset_mode_of(mode), **config)
    if autoreset_mode is None:
        autoreset_mode = AutoresetMode.SAME_STEP
    task_class = getattr(module, "Task", None)
    if task_class is not None:
        cfg = module.raw_env.config_class
        cfg = build_config(cfg, config.pop("config", None), **config)
        check_cost(cfg.cost(), num_envs=B)
        if threaded and "threaded" not in inspect.signature(task_class).parameters:
            raise ValueError(f"{env_id} has no threaded kernels; make it with threaded=False")
        task = task_class(cfg, B, threaded=True) if threaded else task_class(cfg, B)
    else:
        if threaded:
            raise ValueError(f"{env_id} has no threaded kernels; make it with threaded=False")
        check_cost(module.parallel_env(**config).cfg.cost(), num_envs=B)  # a bad config: once
        task = LoopTask(lambda: module.parallel_env(**config), B)
    return TeamVectorEnv(task, autoreset_mode)


# --------------------------------------------------------------------------------------
# Gymnasium VectorEnvs of the single-agent envs (quadrotor_wind_v0, pitch_stand_v0)


def reset_mask(options, n: int) -> np.ndarray:
    """The (n,) bool mask of the copies a vector ``reset`` resets: all of them, or
    ``options["reset_mask"]`` (a bool array of shape (n,) with a True; ``ValueError`` otherwise,
    and for any other option)."""
    options = reset_options(options, ("reset_mask",))
    if "reset_mask" not in options:
        return np.ones(n, np.bool_)
    mask = np.asarray(options["reset_mask"])
    if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
        raise ValueError(
            f"options['reset_mask'] must be a ({n},) bool array with a True, got {mask!r}"
        )
    return mask.copy()


def vector_seeds(seed, n: int) -> list:
    """Per-copy seeds of a vector ``reset``: ``None`` -> ``None`` each, an int s -> s + i for copy
    i (as Gymnasium's ``SyncVectorEnv``), a list of n seeds -> as given; each seed ``None`` or an
    integer >= 0 (``_validation.seed_value``, the single envs' rule); anything else raises
    ``ValueError``."""
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
        s = seed_value(seed)
        return [s + i for i in range(n)]
    seeds = list(seed) if isinstance(seed, (list, tuple)) or np.ndim(seed) == 1 else None
    if seeds is None or len(seeds) != n:
        raise ValueError(f"seed must be None, an int or a list of {n} ints, got {seed!r}")
    return [seed_value(s, f"seed of copy {i}") for i, s in enumerate(seeds)]


def reset_copies(task, seed, options) -> np.ndarray:
    """A vector ``reset`` of a task's copies: those of ``options["reset_mask"]`` (default all,
    ``reset_mask``) with their seeds (``vector_seeds``); returns the (B,) mask."""
    seeds = vector_seeds(seed, task.num_envs)
    mask = reset_mask(options, task.num_envs)
    for i in np.flatnonzero(mask):
        task.reset_copy(int(i), seeds[i])
    return mask


def masked_info(values: dict, mask, base: dict | None = None) -> dict:
    """Gymnasium's vector-info layout: ``values`` (arrays of B) where mask (B,) holds, zeros (or
    ``None`` for object arrays) elsewhere, each key ``k`` with its mask ``_k``; nested dicts
    recurse. Added to ``base`` if given."""
    out = {} if base is None else base
    for key, v in values.items():
        if isinstance(v, dict):
            out[key] = masked_info(v, mask, out.get(key))
        else:
            a = np.array(v, copy=True)
            a[~mask] = None if a.dtype == object else 0
            out[key] = a
        out[f"_{key}"] = mask.copy()
    return out


class BatchVectorEnv(VectorEnv):
    """The Gymnasium ``VectorEnv`` of a one-agent batched task (``envs.task.BatchedTask``:
    ``quadrotor_wind.QuadrotorWindBatch``, ``pitch_stand.PitchStandBatch``): seeds, autoreset
    modes, observations (B, D), rewards and flags (B,), infos as arrays of B with Gymnasium's
    ``_key`` masks (the task's ``reset_infos()`` added where copies were reset).

    ``__init__(num_envs, config=None, autoreset_mode=NEXT_STEP, **overrides)``; a subclass
    gives ``config_class`` (the env's config dataclass) and ``task_class`` (built as
    ``task_class(cfg, num_envs)``), or overrides ``make_task(cfg, n, options)`` to take the
    overrides that are not config fields (``options``, popping what it takes). Under
    ``NEXT_STEP`` a copy whose episode ended at the last step is reset and left out of this
    step (``task.step``'s ``live``): its reward is 0 and its flags False.
    """

    config_class = None
    task_class = None

    def __init__(
        self, num_envs: int = 1, config=None, autoreset_mode=AutoresetMode.NEXT_STEP, **overrides
    ):
        n = self.num_envs = positive_int(num_envs, "num_envs")
        names = {f.name for f in dataclasses.fields(self.config_class)}
        options = {k: overrides.pop(k) for k in list(overrides) if k not in names}
        self.cfg = build_config(self.config_class, config, **overrides)
        check_cost(self.cfg.cost(), num_envs=n)
        self.task = self.make_task(self.cfg, n, options)
        if options:
            raise ValueError(f"unknown {type(self).__module__}.vector_env option(s) {options}")
        single_obs, single_act = task_spaces(self.task)
        self.single_observation_space = single_obs
        self.single_action_space = single_act
        self.observation_space = batch_space(single_obs, n)
        self.action_space = batch_space(single_act, n)
        self.metadata = {**self.metadata, "autoreset_mode": autoreset_mode_of(autoreset_mode)}
        self.render_mode = None
        self._ended = np.zeros(n, bool)  # copies whose episode ended at the last step
        self._started = False
        self._reset_infos = getattr(self.task, "reset_infos", dict)

    def make_task(self, cfg, n: int, options: dict):
        """The task of the ``n`` copies (``task_class(cfg, n)``)."""
        return self.task_class(cfg, n)

    def _infos(self, mask, base=None) -> dict:
        """The task's infos of one agent, as arrays of B masked by ``mask``."""
        return masked_info({k: v[:, 0] for k, v in self.task.infos().items()}, mask, base)

    def reset(self, *, seed=None, options=None):
        task = self.task
        mask = reset_copies(task, seed, options)
        self._ended[mask] = False
        self._started = True
        infos = self._infos(mask)
        masked_info(self._reset_infos(), mask, infos)
        return task.observations()[:, 0], infos

    def step(self, actions):
        if not self._started:
            raise ValueError("step() called before reset()")
        n = self.num_envs
        task = self.task
        a = check_copy_actions(actions, n, self.single_action_space.shape[0])[:, None]
        mode = self.metadata["autoreset_mode"]
        ended = self._ended
        if mode == AutoresetMode.DISABLED and ended.any():
            raise ValueError(
                f"copies {np.flatnonzero(ended).tolist()} have finished their episode: reset "
                "them (options={'reset_mask': ...}) before stepping (autoreset_mode DISABLED)"
            )
        if mode == AutoresetMode.NEXT_STEP and ended.any():
            for i in np.flatnonzero(ended):
                task.reset_copy(int(i))
            reward, terminated, truncated = (v[:, 0] for v in task.step(a, ~ended))
            reward[ended] = 0.0
            terminated[ended] = truncated[ended] = False
        else:
            reward, terminated, truncated = (v[:, 0] for v in task.step(a))
        done = terminated | truncated
        all_copies = np.ones(n, bool)
        if mode == AutoresetMode.SAME_STEP and done.any():
            obs = task.observations()[:, 0]
            final_obs = np.full(n, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = obs[i].copy()
            final = {"final_obs": final_obs, "_final_obs": done.copy()}
            final["final_info"] = self._infos(done)
            final["_final_info"] = done.copy()
            for i in np.flatnonzero(done):
                task.reset_copy(int(i))
            infos = self._infos(all_copies)
            masked_info(self._reset_infos(), done, infos)
            infos.update(final)
        else:
            infos = self._infos(all_copies)
            if mode == AutoresetMode.NEXT_STEP and ended.any():
                masked_info(self._reset_infos(), ended, infos)
        self._ended = done if mode != AutoresetMode.SAME_STEP else np.zeros(n, bool)
        return task.observations()[:, 0], reward, terminated, truncated, infos
