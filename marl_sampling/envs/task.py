"""The batched-task seam: an env's step over B copies, on arrays, and its decision interval.

A *task* is the one implementation of an env's step, team envs and single-agent envs alike
(``BatchedTask`` says what it provides; ``docs/adding-a-task.md`` shows how to write one).
Generic adapters sit on it, and no env writes its own:

| adapter                                  | face                                          |
|------------------------------------------|-----------------------------------------------|
| ``envs._common.TaskParallelEnv``         | PettingZoo ``ParallelEnv``, B = 1 (team envs)  |
| ``envs._common.TaskGymEnv``              | ``gymnasium.Env``, B = 1 (one-agent tasks)     |
| ``envs.vector.TeamVectorEnv``            | B copies as (B, N, ...) arrays (team envs)     |
| ``envs.vector.BatchVectorEnv``           | Gymnasium ``VectorEnv`` of B copies (one-agent |
|                                          | tasks: (B, ...) arrays, Gymnasium's infos)     |

Every adapter steps a task through ``held_step`` (the vector env of a one-agent task through
``task.step`` with ``live``, for Gymnasium's next-step auto-reset), the one place where an
action is held for ``action_repeat`` steps.

Decision interval. Every team env's config has ``action_repeat`` = k (an int >= 1, default 1;
a config without the field, as the single-agent envs', means 1). One decision (one ``step`` of
an adapter) holds each agent's action for k steps of the task
(each of the env's ``dt``; the physics is unchanged) and returns:

| output        | under a hold of k steps                                                      |
|---------------|------------------------------------------------------------------------------|
| reward        | the sum of the agent's rewards over the steps of the hold it took part in    |
| observation   | the last step's; for an agent that left during the hold, that of its last step |
| terminated,   | those of the agent's last step                                               |
| truncated     |                                                                              |
| infos         | the last step's (an agent that left: its last step's). Per-step counters     |
|               | (``captures``, ``collisions``, ...) are the last step's, the running totals  |
|               | (``total_captures``, ``team_exposure``, ...) cover every step                |
| state         | after the last step                                                          |

The hold ends early where an episode ends: a copy whose episode ends (every agent terminated
or truncated) at the j-th step of the hold is not stepped again (``step(actions, live)`` leaves
it exactly as it was, generators included) while the other copies finish theirs, and an agent
that leaves during the hold (goal reached, crashed) is out of the rest of it, as it is out of
the episode. ``horizon`` stays in steps of ``dt``: an episode that runs to its horizon has
ceil(horizon / k) decisions, the last one shorter when k does not divide the horizon. With
k = 1 a decision is one step, through the very calls of the unheld step (the same episodes, bit
for bit). Holding the action for k steps and summing the rewards is exactly what stepping the
k = 1 env k times with the same action and adding its rewards gives
(``tests/envs/test_action_repeat.py``).

Shaping. A config with ``shaping_weight`` = w > 0 (``target_detection_v0``; docs/training.md
says why the other team envs have none) adds w (gamma Phi_i(s') - Phi_i(s)) to agent i's
reward of each decision from s to s' (``shaped``; Phi the task's ``potential()``, gamma the
config's ``shaping_gamma``, per decision), which telescopes over an episode whatever k is.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
from gymnasium import spaces


@runtime_checkable
class BatchedTask(Protocol):
    """What a task over B copies provides (B = ``num_envs``, N agents, D, A, S the observation,
    action and state sizes). Team envs have N >= 1 agents; a single-agent env's task has N = 1
    (``possible_agents`` = ``["agent_0"]``).

    Config and spaces. ``cfg`` is the env's frozen config (its ``action_repeat``, if it has
    one, read by ``held_step``). Each agent observes a float32 vector of D entries within
    +-``obs_bound`` (``numpy.inf`` where unbounded), laid out by ``observation_layout``
    (``{name: slice or index}``), and acts with A floats in [-1, 1] (``task_spaces`` gives the
    two ``Box`` spaces).

    ``reset_copy(i, seed)`` starts copy i's next episode: ``seed`` an int seeds its generators
    afresh (the single env's ``reset(seed=seed)``), None continues them (its ``reset()``).

    ``step(actions, live)``: one step of the copies of the (B,) bool mask ``live`` (None: all)
    under actions (B, N, A) float64 (checked finite; the slots of agents that left are
    ignored); returns rewards (B, N) float64, terminated and truncated (B, N) bool. A copy
    outside ``live`` is left exactly as it was (its arrays, its generators' states, its outputs
    below); its rows of the returned arrays are to be ignored. ``active`` (B, N) bool: the
    agents still in their copy's episode (a copy whose episode ended has none).

    Outputs after the last step or reset: ``observations()`` (B, N, D) float32, ``infos()``
    {key: (B, N, ...) array} (numbers, bools, or objects such as an event's name), ``state()``
    (B, S) float32. An optional ``reset_infos()`` gives what a reset adds to the infos: {key:
    (B,) array, or a dict of them} (read at the copies that were reset).

    Render data: a task keeps each copy's world in its arrays (positions, the wind, the
    target); the env class over it (an adapter's subclass) draws copy 0 from them
    (``draw``)."""

    cfg: Any
    num_envs: int
    possible_agents: list
    observation_layout: dict
    obs_dim: int
    act_dim: int
    state_dim: int
    obs_bound: float
    active: np.ndarray

    def reset_copy(self, i: int, seed=None) -> None: ...

    def step(self, actions: np.ndarray, live: np.ndarray | None = None) -> tuple: ...

    def observations(self) -> np.ndarray: ...

    def infos(self) -> dict: ...

    def state(self) -> np.ndarray: ...


def task_spaces(task: BatchedTask) -> tuple:
    """One agent's observation and action spaces of ``task``: ``Box(-obs_bound, obs_bound,
    (D,), float32)`` and ``Box(-1, 1, (A,), float32)``."""
    b = task.obs_bound
    return (
        spaces.Box(-b, b, (task.obs_dim,), np.float32),
        spaces.Box(-1.0, 1.0, (task.act_dim,), np.float32),
    )


class ShapedTask(BatchedTask, Protocol):
    """A task whose config can turn on potential-based shaping (``shaping_weight``,
    ``shaping_gamma``): ``potential()`` (B, N) float64, each agent's Phi of its copy's state
    now (``shaped``)."""

    def potential(self) -> np.ndarray: ...


class Decision(NamedTuple):
    """One decision's outputs (``held_step``): rewards (B, N), terminated, truncated (B, N),
    observations (B, N, D), infos {key: (B, N)}."""

    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    observations: np.ndarray
    infos: dict


def held_step(task: BatchedTask, actions: np.ndarray) -> Decision:
    """One decision of ``task``: ``actions`` (B, N, A) held for ``task.cfg.action_repeat`` = k
    steps (the module docstring's table), plus the potential-based shaping where the config
    turns it on (``shaping_weight`` > 0, ``shaped``)."""
    w = getattr(task.cfg, "shaping_weight", 0.0)
    if not w:
        return _held(task, actions)
    phi = task.potential()
    was = task.active.copy()
    out = _held(task, actions)
    return out._replace(rewards=shaped(out.rewards, was, phi, task.potential(), task.cfg))


def shaped(rewards, active, phi, phi_next, cfg) -> np.ndarray:
    """``rewards`` (B, N) plus w (gamma Phi(s') - Phi(s)) for the agents ``active`` at the
    decision's start (w = ``cfg.shaping_weight``, gamma = ``cfg.shaping_gamma``, ``phi`` and
    ``phi_next`` (B, N) the task's ``potential()`` before and after the decision): Ng, Harada
    and Russell's (1999) potential-based shaping, one potential per agent (Devlin and Kudenko
    2011). It is taken per decision, with gamma the discount per decision, so that the
    discounted sum over an episode of D decisions telescopes to w (gamma^D Phi(s_D) - Phi(s_0))
    at any ``action_repeat`` (a learner that discounts each of the k env steps by g sets gamma
    = g^k)."""
    F = cfg.shaping_weight * (cfg.shaping_gamma * phi_next - phi)
    return np.where(active, rewards + F, rewards)


def _held(task: BatchedTask, actions: np.ndarray) -> Decision:
    """The decision without shaping. With k = 1, ``task.step(actions)`` and the outputs after
    it. With k > 1, step j runs the copies still in their episode (``live``); an agent's
    reward is added where it was active before the step; an agent that leaves before the last
    step keeps its observation and infos of the step it left in."""
    k = getattr(task.cfg, "action_repeat", 1)
    if k == 1:
        rewards, terminated, truncated = task.step(actions)
        return Decision(rewards, terminated, truncated, task.observations(), task.infos())
    live = task.active.any(axis=1)
    kept = None  # agents that left before the hold's last step: (mask, observations, infos)
    for j in range(k):
        was = task.active.copy()
        r, te, tr = task.step(actions, None if live.all() else live)
        if j == 0:
            rewards, terminated, truncated = r.copy(), te.copy(), tr.copy()
        else:  # the agents in this step: their reward added, their flags the step's
            np.add(rewards, r, out=rewards, where=was)
            np.copyto(terminated, te, where=was)
            np.copyto(truncated, tr, where=was)
        live &= task.active.any(axis=1)
        if not live.any():
            break
        left = was & ~task.active & live[:, None]  # left, in a copy that goes on
        if j < k - 1 and left.any():
            obs, infos = task.observations(), task.infos()
            if kept is None:
                kept = (left, obs, infos)
            else:
                mask, old_obs, old_infos = kept
                old_obs[left] = obs[left]
                for key, v in old_infos.items():
                    if key in infos:
                        v[left] = infos[key][left]
                kept = (mask | left, old_obs, old_infos)
    obs, infos = task.observations(), task.infos()
    if kept is not None:
        mask, old_obs, old_infos = kept
        obs[mask] = old_obs[mask]
        for key, v in infos.items():
            if key in old_infos:
                v[mask] = old_infos[key][mask]
    return Decision(rewards, terminated, truncated, obs, infos)


@contextmanager
def copies_kept(frozen: np.ndarray, arrays, rngs=(), attributes=()):
    """Within the block a batched step may run over every copy; on leaving it, the copies of
    the (B,) bool mask ``frozen`` are put back as they were on entering: their rows of each
    array of ``arrays`` (``(owner, name, rows_per_copy)``: ``getattr(owner, name)`` read on
    leaving, so an array the step replaces is restored too), the states of their generators
    (``rngs``: one ``{name: Generator}`` per copy, set in place, so pointers to them stay
    valid), and the attributes ``(objects, name)`` of their per-copy objects (one object per
    copy). This is how a task whose kernels step all copies at once implements
    ``BatchedTask.step``'s ``live``."""
    idx = np.flatnonzero(frozen)
    saved = []
    for owner, name, per in arrays:
        rows = (idx[:, None] * per + np.arange(per)).ravel() if per > 1 else idx
        saved.append((owner, name, rows, getattr(owner, name)[rows].copy()))
    states = [(i, {k: g.bit_generator.state for k, g in rngs[i].items()}) for i in idx]
    objs = [
        (objects, name, [getattr(objects[i], name) for i in idx]) for objects, name in attributes
    ]
    try:
        yield
    finally:
        for owner, name, rows, values in saved:
            getattr(owner, name)[rows] = values
        for i, state in states:
            for k, g in rngs[i].items():
                g.bit_generator.state = state[k]
        for objects, name, values in objs:
            for i, v in zip(idx, values):
                setattr(objects[i], name, v)
