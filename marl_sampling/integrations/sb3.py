"""stable-baselines3 adapter: ``make_vec_env(env_id, num_envs)`` is an SB3 ``VecEnv`` with one
sub-env per (copy, agent), for one policy shared by every agent (parameter sharing).

Sub-env ``j = i * N + n`` is agent ``possible_agents[n]`` of copy i (B = ``num_envs`` copies of
N agents: ``B * N`` sub-envs). Observations float32 (B N, D), actions (B N, A) in [-1, 1],
rewards float32 (B N,), dones bool (B N,). The copies auto-reset in the step that ends them
(``make_vec``'s ``"same_step"``); every sub-env of such a copy reports ``done`` and returns the
new episode's first observation, with the ended one's last in ``infos[j]["terminal_observation"]``
and ``infos[j]["TimeLimit.truncated"]`` True when the agent was truncated (horizon) rather than
terminated.

Agents that leave before their copy's episode ends (``proximity_flight_v0``: goal reached or
crashed). What their sub-env reports, step by step:

1. the step in which the agent leaves: its reward, ``done`` True, ``terminal_observation`` its
   last real observation, ``TimeLimit.truncated`` False; the observation returned is zeros;
2. every later step of the copy's episode (padding): observation zeros, reward 0, ``done``
   False; its action is ignored;
3. the step that ends the copy's episode: ``done`` True once more, ``terminal_observation``
   zeros, ``TimeLimit.truncated`` False (the padding is terminal: nothing to bootstrap), and the
   new episode's first observation.

So each agent's own episode ends with exactly one ``done``, and a run of padding never flows into
the next episode without a ``done`` between them (no value bootstrapped across a reset).
``infos[j]["episode"]`` = ``{"r": return, "l": length, "t": seconds since creation}`` marks the
end of an agent's own episode (step 1, or the copy's end for an agent still flying), never the
end of a padding run, so SB3's ``ep_info_buffer`` holds agents' episodes only (a
``VecMonitor`` around this VecEnv would count the padding runs as episodes too). The other
entries of ``infos[j]`` are the env's numeric per-agent infos (the ended episode's last on a
copy's final step) and ``"agent"``.

Seeds: ``seed(s)`` (SB3 calls it with the model's seed) seeds the next ``reset()``: copy i with
``s + i``, so the sub-envs of copy i replay ``marl_sampling.make(env_id, **config)`` reset with
seed ``s + i``; it returns each sub-env's copy seed. ``reset`` options are not supported.

``get_attr(name)``: ``"agent"`` (the agent's name) and ``"copy"`` (its copy's index) per
sub-env; any other name is the attribute of the one ``TeamVectorEnv`` under all sub-envs
(``cfg``, ``possible_agents``, ``observation_layout``, ...), listed once per requested index.
``set_attr`` sets an attribute of that shared env, so only for all sub-envs at once
(``indices=None``); ``env_method`` calls a method of the shared env once and lists its result
once per requested index. ``env_is_wrapped`` is False for every sub-env (no Gymnasium wrapper).
"""

from __future__ import annotations

import time

import numpy as np
from gymnasium import spaces

from marl_sampling._extras import needs_extra

with needs_extra("marl_sampling.integrations.sb3", "train"):
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from marl_sampling.integrations import autoreset_name, team_vec


class TeamSB3VecEnv(VecEnv):
    """B copies of a team env as B * N SB3 sub-envs (see the module docstring)."""

    def __init__(self, vec):
        if autoreset_name(vec) != "same_step":
            raise ValueError(
                f"the vector env must have autoreset_mode='same_step', got {autoreset_name(vec)!r}"
            )
        self.vec = vec
        self.n_copies, self.n_agents = vec.num_envs, vec.n_agents
        self.agent_names = list(vec.possible_agents)
        n = self.n_copies * self.n_agents
        obs_space = spaces.Box(-np.inf, np.inf, vec.single_observation_space.shape, np.float32)
        act_space = spaces.Box(-1.0, 1.0, vec.single_action_space.shape, np.float32)
        super().__init__(n, obs_space, act_space)
        self._copy_seed = None
        self._actions = None
        self._live = np.zeros((self.n_copies, self.n_agents), np.bool_)
        self._return = np.zeros((self.n_copies, self.n_agents))
        self._length = np.zeros((self.n_copies, self.n_agents), np.int64)
        self._t0 = time.perf_counter()

    # helpers ---------------------------------------------------------------------------------

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, (int, np.integer)):
            indices = [int(indices)]
        out = [int(i) for i in indices]
        for i in out:
            if not 0 <= i < self.num_envs:
                raise IndexError(f"sub-env index {i} out of range [0, {self.num_envs})")
        return out

    def _flat(self, x):
        return x.reshape(self.num_envs, *x.shape[2:])

    def _info_dicts(self, info: dict) -> list[dict]:
        BN = (self.n_copies, self.n_agents)  # per-agent entries only (not final_obs, ...)
        keys = [k for k in info if k != "active" and getattr(info[k], "shape", None) == BN]
        keys = [k for k in keys if not k.startswith(("_", "final"))]
        cols = [self._flat(info[k]).tolist() for k in keys]
        agents = self.agent_names * self.n_copies
        return [
            {"agent": a, **dict(zip(keys, row))}
            for a, row in zip(agents, zip(*cols) if cols else [()] * self.num_envs)
        ]

    # VecEnv ----------------------------------------------------------------------------------

    def reset(self):
        if any(self._options):
            raise ValueError("reset options are not supported by this VecEnv")
        obs, info = self.vec.reset(seed=self._copy_seed)
        self._copy_seed = None
        self._reset_seeds()
        self._live = info["active"].copy()
        self._return[:] = 0.0
        self._length[:] = 0
        self.reset_infos = self._info_dicts(info)
        return self._flat(obs).astype(np.float32, copy=False)

    def step_async(self, actions) -> None:
        a = np.asarray(actions)
        A = self.action_space.shape[0]
        if a.shape not in ((self.num_envs, A), (self.num_envs * A,)):
            raise ValueError(f"actions must have shape ({self.num_envs}, {A}), got {a.shape}")
        self._actions = a.reshape(self.n_copies, self.n_agents, A)

    def step_wait(self):
        if self._actions is None:
            raise ValueError("step_wait() without step_async()")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, info = self.vec.step(actions)
        B, N = self.n_copies, self.n_agents
        was = self._live
        ended = info.get("_final_obs", np.zeros(B, np.bool_))
        now = info["active"]
        # agents whose own episode ends here: left mid-episode, or still flying at the copy's end
        leaving = was & (~now | ended[:, None])
        padding_end = ~was & ended[:, None]
        dones = leaving | padding_end
        rewards = np.where(was, rewards, 0.0)
        self._return += rewards
        self._length += was
        final = np.where(ended[:, None, None], info.get("final_obs", obs), obs)
        out_obs = np.where((was & ~now & ~ended[:, None])[:, :, None], 0.0, obs)
        if ended.any():  # the ended copies report their last step's infos
            fin = info["final_info"]
            info = {k: np.where(ended[:, None], fin[k], v) for k, v in info.items() if k in fin}
        infos = self._info_dicts(info)
        timeout = truncated & ~terminated
        t = round(time.perf_counter() - self._t0, 6)
        for i, n in zip(*np.nonzero(dones)):
            d = infos[i * N + n]
            if leaving[i, n]:
                d["terminal_observation"] = final[i, n].astype(np.float32)
                d["TimeLimit.truncated"] = bool(timeout[i, n])
                d["episode"] = {"r": float(self._return[i, n]), "l": int(self._length[i, n]),
                                "t": t}  # fmt: skip
            else:
                d["terminal_observation"] = np.zeros(obs.shape[2], np.float32)
                d["TimeLimit.truncated"] = False
        self._return[dones] = 0.0  # every sub-env of an ended copy is done
        self._length[dones] = 0
        self._live = now.copy()
        return (
            self._flat(out_obs).astype(np.float32),
            self._flat(rewards).astype(np.float32),
            self._flat(dones).copy(),
            infos,
        )

    def seed(self, seed: int | None = None):
        """Seed the next reset: copy i with ``seed + i``; returns each sub-env's copy seed."""
        if seed is None:
            seed = int(np.random.default_rng().integers(np.iinfo(np.uint32).max))
        self._copy_seed = int(seed)
        return [self._copy_seed + j // self.n_agents for j in range(self.num_envs)]

    def close(self) -> None:
        self.vec.close()

    def get_attr(self, attr_name: str, indices=None) -> list:
        idx = self._indices(indices)
        if attr_name == "agent":
            return [self.agent_names[j % self.n_agents] for j in idx]
        if attr_name == "copy":
            return [j // self.n_agents for j in idx]
        if attr_name == "render_mode":
            return [getattr(self.vec, "render_mode", None)] * len(idx)
        value = getattr(self.vec, attr_name)  # AttributeError when the env has none
        return [value] * len(idx)

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        if attr_name in ("agent", "copy"):
            raise ValueError(f"{attr_name!r} is fixed by the sub-env's place; it cannot be set")
        if self._indices(indices) != list(range(self.num_envs)):
            raise ValueError(
                f"the {self.num_envs} sub-envs share one team vector env: set {attr_name!r} for "
                "all of them (indices=None)"
            )
        setattr(self.vec, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        idx = self._indices(indices)
        result = getattr(self.vec, method_name)(*method_args, **method_kwargs)
        return [result] * len(idx)

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def get_images(self):
        return [None] * self.num_envs


def make_vec_env(
    env_id: str, num_envs: int, seed=None, torch_threads: int | None = 1, **config
) -> TeamSB3VecEnv:
    """An SB3 ``VecEnv`` of ``num_envs`` copies of the team env ``env_id`` (``num_envs * N``
    sub-envs); ``seed`` seeds the first reset (copy i with ``seed + i``); ``config`` overrides
    the env's config fields. See the module docstring.

    ``torch_threads``: ``torch.set_num_threads`` for the process (None: leave torch's setting).
    The default, one, is deliberate: SB3's small MLPs ran 5.5 times slower at torch's default
    (one thread per core) in a SuperSuit + SB3 loop on 2 shared cores, 94 against 521 steps/s."""
    if torch_threads is not None:
        if torch_threads < 1:
            raise ValueError(f"torch_threads must be positive or None, got {torch_threads}")
        import torch

        torch.set_num_threads(int(torch_threads))
    venv = TeamSB3VecEnv(team_vec(env_id, num_envs, "same_step", **config))
    if seed is not None:
        venv.seed(seed)
    return venv
