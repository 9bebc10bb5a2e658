"""Gymnasium ``VectorEnv`` plumbing over a batch of env copies (``quadrotor_wind``,
``pitch_stand``): per-copy seeds, the autoreset modes of ``gymnasium.vector.AutoresetMode``,
infos as dicts of arrays with ``_key`` masks (the layout of Gymnasium's ``SyncVectorEnv``), action
checks that name the copy. The copies' reset and step live in each env module's batch class.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from marl_sampling._validation import positive_int
from marl_sampling.envs._common import build_config


def check_actions(actions, n: int, dim: int) -> np.ndarray:
    """The (n, dim) float64 actions of n copies; ``ValueError`` naming the first bad copy (a
    wrong shape, a non-number, NaN or inf), before anything is stepped."""
    try:
        a = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"actions must be ({n}, {dim}) real numbers, got {actions!r}") from None
    if a.shape != (n, dim):
        raise ValueError(f"actions must have shape ({n}, {dim}), got {a.shape}")
    ok = np.isfinite(a).all(axis=1)
    if not ok.all():
        i = int(np.argmin(ok))
        raise ValueError(f"action of copy {i} must be finite, got {a[i]}")
    return a


def vector_seeds(seed, n: int) -> list:
    """Per-copy seeds of a vector ``reset``: ``None`` -> ``None`` each, an int s -> s + i for copy
    i (as Gymnasium's ``SyncVectorEnv``), a list of n ints (or ``None``) -> as given."""
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"seed must be an int or a list of {n} seeds, got {len(seeds)} seeds")
    return seeds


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


def _autoreset_mode(mode) -> AutoresetMode:
    try:
        return mode if isinstance(mode, AutoresetMode) else AutoresetMode(mode)
    except ValueError:
        known = [m.value for m in AutoresetMode]
        raise ValueError(f"autoreset_mode must be one of {known}, got {mode!r}") from None


class BatchVectorEnv(VectorEnv):
    """The Gymnasium ``VectorEnv`` plumbing over a batch of copies (``QuadrotorWindBatch`` or
    ``pitch_stand.PitchStandBatch``): seeds, autoreset modes, infos as arrays with masks.

    ``__init__(num_envs, config=None, autoreset_mode=NEXT_STEP, **overrides)``; a subclass
    gives ``config_class`` (the env's config dataclass), ``_make_batch(cfg, n, options)``
    (the batch, with ``reset_copy(i, seed)``, ``step(live, actions)``, ``obs``, ``reward``,
    ``terminated()``, ``truncated(terminated)``, ``infos(terminated)``; ``options`` the
    overrides that are not config fields, for it to take), ``_single_spaces()`` and
    ``_reset_values()`` (the extra info of a reset: a dict of arrays of B, read where the
    copies were reset).
    """

    config_class = None

    def __init__(self, num_envs: int = 1, config=None, autoreset_mode=AutoresetMode.NEXT_STEP,
                 **overrides):  # fmt: skip
        n = self.num_envs = positive_int(num_envs, "num_envs")
        names = {f.name for f in dataclasses.fields(self.config_class)}
        options = {k: overrides.pop(k) for k in list(overrides) if k not in names}
        self.cfg = build_config(self.config_class, config, **overrides)
        self._batch = self._make_batch(self.cfg, n, options)
        if options:
            raise ValueError(f"unknown {type(self).__module__}.vector_env option(s) {options}")
        single_obs, single_act = self._single_spaces()
        self.single_observation_space = single_obs
        self.single_action_space = single_act
        self.observation_space = batch_space(single_obs, n)
        self.action_space = batch_space(single_act, n)
        self.metadata = {**self.metadata, "autoreset_mode": _autoreset_mode(autoreset_mode)}
        self.render_mode = None
        self._ended = np.zeros(n, bool)  # copies whose episode ended at the last step
        self._started = False

    def reset(self, *, seed=None, options=None):
        n = self.num_envs
        seeds = vector_seeds(seed, n)
        mask = np.ones(n, bool)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] must be a ({n},) bool array with a True, got {mask!r}"
                )
        b = self._batch
        for i in np.flatnonzero(mask):
            b.reset_copy(int(i), seeds[i])
        self._ended[mask] = False
        self._started = True
        infos = b.infos(np.zeros(n, bool))
        infos = masked_info(infos, mask)
        masked_info(self._reset_values(), mask, infos)
        return b.obs.copy(), infos

    def step(self, actions):
        if not self._started:
            raise ValueError("step() called before reset()")
        n = self.num_envs
        b = self._batch
        a = check_actions(actions, n, self.single_action_space.shape[0])
        mode = self.metadata["autoreset_mode"]
        ended = self._ended
        if mode == AutoresetMode.DISABLED and ended.any():
            raise ValueError(
                f"copies {np.flatnonzero(ended).tolist()} have finished their episode: reset "
                "them (options={'reset_mask': ...}) before stepping (autoreset_mode DISABLED)"
            )
        if mode == AutoresetMode.NEXT_STEP and ended.any():
            for i in np.flatnonzero(ended):
                b.reset_copy(int(i))
            b.step(~ended, a)
            b.reward[ended] = 0.0
        else:
            b.step(np.ones(n, bool), a)
        terminated = b.terminated()
        truncated = b.truncated(terminated)
        done = terminated | truncated
        reward = b.reward.copy()
        infos = b.infos(terminated)
        if mode == AutoresetMode.NEXT_STEP:
            infos = masked_info(infos, np.ones(n, bool))
            if ended.any():
                masked_info(self._reset_values(), ended, infos)
        elif mode == AutoresetMode.SAME_STEP and done.any():
            final_obs = np.full(n, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = b.obs[i].copy()
            final = {"final_obs": final_obs, "_final_obs": done.copy()}
            final["final_info"] = masked_info(infos, done)
            final["_final_info"] = done.copy()
            for i in np.flatnonzero(done):
                b.reset_copy(int(i))
            infos = b.infos(terminated & ~done)
            infos = masked_info(infos, np.ones(n, bool))
            masked_info(self._reset_values(), done, infos)
            infos.update(final)
        else:
            infos = masked_info(infos, np.ones(n, bool))
        self._ended = done if mode != AutoresetMode.SAME_STEP else np.zeros(n, bool)
        return b.obs.copy(), reward, terminated, truncated, infos
