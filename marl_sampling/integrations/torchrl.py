"""TorchRL adapter: ``make_env(env_id, num_envs)`` is a TorchRL ``EnvBase`` over ``make_vec``.

The layout is TorchRL's multi-agent one (as its own ``VmasEnv`` wrapper builds it), with a single
agent group ``"agents"`` holding the env's ``possible_agents`` in order. With B = ``num_envs``
copies of N agents (batch size ``(B,)``):

| key                               | shape, dtype      | meaning                               |
|-----------------------------------|-------------------|---------------------------------------|
| ``("agents", "observation")``     | (B, N, D) float32 | each agent's observation              |
| ``("agents", "action")``          | (B, N, A) float32 | bounded in [-1, 1] (the env's Box)    |
| ``("agents", "reward")``          | (B, N, 1) float32 | the env's reward (float64 -> 32)      |
| ``("agents", "done")``,           | (B, N, 1) bool    | the agent's flags: an agent that left |
| ``"terminated"``, ``"truncated"`` |                   | stays terminated (black death)        |
| ``("agents", "mask")``            | (B, N) bool       | the agents still acting (``active``)  |
| ``("agents", "info", key)``       | (B, N, 1) float32 | numeric per-agent infos               |
| ``"state"``                       | (B, S) float32    | the global state (central critics)    |
| ``"done"``, ``"terminated"``,     | (B, 1) bool       | the copy's episode has ended (every   |
| ``"truncated"``                   |                   | agent done): ``terminated`` when all  |
|                                   |                   | agents terminated, else ``truncated`` |

An agent that has left its copy's episode (``proximity_flight_v0``) keeps its slot: zeros
observation, reward 0, ``terminated`` True and ``mask`` False until the copy resets; its action
is ignored.

Resets. The vector env runs with ``autoreset_mode="disabled"``; ``_reset`` resets the copies
whose root ``"_reset"`` entry is True (``reset_mask``), all of them when none is given. TorchRL
asks for a reset whenever any done entry is True, so while an agent that left sits in a running
copy, each step is followed by a ``_reset`` call with no copy to reset: it returns the last
step's data and resets nothing (TorchRL keeps its input for those copies anyway).

Decision interval. The env's own ``action_repeat=k`` config field (``marl_sampling.envs.task``)
holds each action for k env steps: one TorchRL step is one decision (rewards summed over the
held steps, the last step's observation, flags, infos and state; a copy whose episode ends
inside the hold is not stepped further while the others finish theirs). It is passed with the
other config fields (``make_env(env_id, B, action_repeat=k)``); the adapter has no frame skip
of its own, so a policy trained through it is evaluated at the same k (its manifest records
it, ``eval.leaderboard.run`` builds the env with it).

Temperature reward (``target_detection_v0``). ``temperature_reward=w`` (default 0) adds
``-w T / abs(T_0)`` of the agent's cell (the centre of its observed crop) to its reward after
every decision: a dense, per-agent term that pays for standing on cold cells, where evidence of a
target accumulates, which is what Algorithm 1 descends (the map is normalised to mean 0, so
explored, hot ground costs). It is a training aid of the adapter; the env's reward is unchanged.

Seeds. ``seed=`` (or ``env.set_seed(s)``) applies to the next reset: copy i is seeded with
``s + i``, so copy i replays ``marl_sampling.make(env_id, **config)`` reset with seed ``s + i``
under the same actions (observations exactly, rewards to float32). Later resets continue each
copy's generators. ``set_seed`` returns ``s + B``, the first seed of a next, disjoint batch.
"""

from __future__ import annotations

import numpy as np

from marl_sampling._extras import needs_extra

with needs_extra("marl_sampling.integrations.torchrl", "marl"):
    import torch
    from tensordict import TensorDict, TensorDictBase
    from torchrl.data import Bounded, Categorical, Composite, Unbounded
    from torchrl.envs import EnvBase

from marl_sampling.integrations import autoreset_name, team_vec

GROUP = "agents"


class TeamTorchRLEnv(EnvBase):
    """B copies of a team env as one TorchRL env (see the module docstring)."""

    batch_locked = True

    def __init__(self, vec, device="cpu", seed=None, temperature_reward: float = 0.0):
        w = float(temperature_reward)
        if not np.isfinite(w):
            raise ValueError(f"temperature_reward must be finite, got {temperature_reward!r}")
        self.temperature_reward = w
        self._centre = None
        if w != 0.0:
            crop = vec.observation_layout.get("crop")
            if crop is None:
                raise ValueError("temperature_reward needs an observation with a 'crop' slice")
            self._centre = crop.start + (crop.stop - crop.start) // 2  # the agent's own cell
        if autoreset_name(vec) != "disabled":
            raise ValueError(
                f"the vector env must have autoreset_mode='disabled', got {autoreset_name(vec)!r}"
            )
        super().__init__(device=device, batch_size=torch.Size([vec.num_envs]))
        self.vec = vec
        self.agent_names = list(vec.possible_agents)
        self.group_map = {GROUP: list(self.agent_names)}
        self.n_agents = len(self.agent_names)
        self._pending_seed = None
        self._last = None
        # one reset to learn the info keys (the next reset draws the episodes that count)
        _, info = vec.reset(seed=seed)
        self.info_keys = sorted(k for k in info if k != "active")
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    @property
    def cfg(self):
        return self.vec.cfg

    def _make_specs(self) -> None:
        B, N = self.vec.num_envs, self.n_agents
        D = self.vec.single_observation_space.shape[0]
        A = self.vec.single_action_space.shape[0]
        S = self.vec.single_state_space.shape[0]
        dev = self.device
        group_obs = {
            "observation": Unbounded((B, N, D), dtype=torch.float32, device=dev),
            "mask": Categorical(2, (B, N), dtype=torch.bool, device=dev),
        }
        if self.info_keys:
            group_obs["info"] = Composite(
                {k: Unbounded((B, N, 1), dtype=torch.float32, device=dev) for k in self.info_keys},
                shape=(B, N),
                device=dev,
            )
        self.observation_spec = Composite(
            {
                GROUP: Composite(group_obs, shape=(B, N), device=dev),
                "state": Unbounded((B, S), dtype=torch.float32, device=dev),
            },
            shape=(B,),
            device=dev,
        )
        self.action_spec = Composite(
            {
                GROUP: Composite(
                    {"action": Bounded(-1.0, 1.0, (B, N, A), dtype=torch.float32, device=dev)},
                    shape=(B, N),
                    device=dev,
                )
            },
            shape=(B,),
            device=dev,
        )
        self.reward_spec = Composite(
            {
                GROUP: Composite(
                    {"reward": Unbounded((B, N, 1), dtype=torch.float32, device=dev)},
                    shape=(B, N),
                    device=dev,
                )
            },
            shape=(B,),
            device=dev,
        )

        def flags(shape):
            return {k: Categorical(2, shape, dtype=torch.bool, device=dev) for k in _FLAGS}

        self.done_spec = Composite(
            {**flags((B, 1)), GROUP: Composite(flags((B, N, 1)), shape=(B, N), device=dev)},
            shape=(B,),
            device=dev,
        )

    # data ------------------------------------------------------------------------------------

    def _arrays(self, obs, info, rewards, terminated, truncated) -> dict:
        """The numpy arrays of one output (kept for the copies a partial reset leaves alone)."""
        active = info["active"]
        ended = ~active.any(axis=1)
        all_term = terminated.all(axis=1)
        return {
            "obs": obs,
            "mask": active,
            "info": {k: info[k] for k in self.info_keys if k in info},
            "state": self.vec.state(),
            "reward": rewards.astype(np.float32),
            "terminated": terminated,
            "truncated": truncated & ~terminated,
            "root_terminated": ended & all_term,
            "root_truncated": ended & ~all_term,
        }

    def _to_td(self, a: dict, with_reward: bool) -> TensorDictBase:
        B, N = self.vec.num_envs, self.n_agents
        dev = self.device

        def t(x):
            return torch.as_tensor(np.ascontiguousarray(x), device=dev)

        term, trunc = a["terminated"][..., None], a["truncated"][..., None]
        group = {
            "observation": t(a["obs"]),
            "mask": t(a["mask"]),
            "terminated": t(term),
            "truncated": t(trunc),
            "done": t(term | trunc),
        }
        if with_reward:
            group["reward"] = t(a["reward"][..., None])
        if self.info_keys:
            zeros = np.zeros((B, N), np.float32)
            group["info"] = TensorDict(
                {
                    k: t(np.asarray(a["info"].get(k, zeros), np.float32)[..., None])
                    for k in self.info_keys
                },
                batch_size=(B, N),
                device=dev,
            )
        rt, rr = a["root_terminated"][:, None], a["root_truncated"][:, None]
        return TensorDict(
            {
                GROUP: TensorDict(group, batch_size=(B, N), device=dev),
                "state": t(a["state"]),
                "terminated": t(rt),
                "truncated": t(rr),
                "done": t(rt | rr),
            },
            batch_size=(B,),
            device=dev,
        )

    # EnvBase ---------------------------------------------------------------------------------

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        B, N = self.vec.num_envs, self.n_agents
        mask = np.ones(B, np.bool_)
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(B).cpu().numpy().astype(np.bool_)
        if not mask.any() and self._last is not None:
            return self._to_td(self._last, with_reward=False)
        seed, self._pending_seed = self._pending_seed, None
        options = None if mask.all() else {"reset_mask": mask}
        obs, info = self.vec.reset(seed=seed, options=options)
        zeros = np.zeros((B, N), np.bool_)
        fresh = self._arrays(obs, info, np.zeros((B, N)), zeros, zeros)
        if self._last is not None and not mask.all():
            keep = ~mask
            for k, v in fresh.items():
                if k == "info":
                    for key, arr in v.items():
                        old = self._last["info"].get(key)
                        if old is not None:
                            arr[keep] = old[keep]
                elif k not in ("obs", "state", "mask"):  # those come from the env for all
                    v[keep] = self._last[k][keep]
        self._last = fresh
        return self._to_td(fresh, with_reward=False)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get((GROUP, "action")).detach().cpu().numpy()
        obs, rewards, terminated, truncated, info = self.vec.step(action)
        if self._centre is not None:  # -w T / |T_0| of each agent's cell; 0 for agents gone
            rewards = rewards - self.temperature_reward * obs[..., self._centre] * info["active"]
        self._last = self._arrays(obs, info, rewards, terminated, truncated)
        return self._to_td(self._last, with_reward=True)

    def _set_seed(self, seed: int | None):
        self._pending_seed = None if seed is None else int(seed)

    def set_seed(self, seed: int | None = None, static_seed: bool = False):
        """Seed the next reset (copy i with ``seed + i``); returns ``seed + num_envs``."""
        self._set_seed(seed)
        return None if seed is None else int(seed) + self.vec.num_envs

    def close(self, *, raise_if_closed: bool = True):
        self.vec.close()
        super().close(raise_if_closed=raise_if_closed)


_FLAGS = ("done", "terminated", "truncated")


def make_env(
    env_id: str,
    num_envs: int,
    device="cpu",
    seed=None,
    temperature_reward: float = 0.0,
    **config,
) -> TeamTorchRLEnv:
    """A TorchRL env of ``num_envs`` copies of the team env ``env_id`` (``config`` overrides its
    config fields as in ``marl_sampling.make``, ``action_repeat`` the decision interval;
    ``temperature_reward`` the adapter's reward term); see the module docstring."""
    vec = team_vec(env_id, num_envs, "disabled", **config)
    return TeamTorchRLEnv(vec, device=device, seed=seed, temperature_reward=temperature_reward)
