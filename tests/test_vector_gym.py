"""Gymnasium ``VectorEnv``s of ``quadrotor_wind_v0`` and ``pitch_stand_v0``.

* The single envs' episodes are those of the code before the vector envs existed: ``DIGESTS``
  were recorded from it (sha256 of every observation, reward, flag and info of 400 steps from
  ``reset(seed)``, resets without a seed in between, ``horizon=150``).
"""

from __future__ import annotations

import hashlib
import struct

import numpy as np
import pytest

import marl_sampling

HORIZON = 150

# recorded from the code before the vector envs (commit be0cad1), see the module docstring
DIGESTS = {
    ("quadrotor_wind_v0", "action_mode=rotor,task=hover", 0): "458a040d4025b549",
    ("quadrotor_wind_v0", "action_mode=rotor,task=hover", 7): "500cb68f89bd69cb",
    ("quadrotor_wind_v0", "action_mode=attitude,task=hover", 0): "b63546e5aea1a741",
    ("quadrotor_wind_v0", "action_mode=attitude,task=hover", 7): "8d94ce64a15d5601",
    ("quadrotor_wind_v0", "action_mode=rotor,task=waypoint", 0): "19e996aeeb9f7ba9",
    ("quadrotor_wind_v0", "action_mode=rotor,task=waypoint", 7): "f1781ac9e8036df4",
    ("quadrotor_wind_v0", "action_mode=attitude,task=waypoint", 0): "373a7a0fb2a17e08",
    ("quadrotor_wind_v0", "action_mode=attitude,task=waypoint", 7): "367e6da22a105d2b",
    ("quadrotor_wind_v0", "action_mode=rotor,task=ship_landing", 0): "62e79dafffc5ba43",
    ("quadrotor_wind_v0", "action_mode=rotor,task=ship_landing", 7): "a6d63813be83ec59",
    ("quadrotor_wind_v0", "action_mode=attitude,task=ship_landing", 0): "e6daf8cd80ab18b6",
    ("quadrotor_wind_v0", "action_mode=attitude,task=ship_landing", 7): "7b1d7e79c6eef4cd",
    ("quadrotor_wind_v0", "action_mode=rotor,task=proximity", 0): "baffff909921446c",
    ("quadrotor_wind_v0", "action_mode=rotor,task=proximity", 7): "b5e0b2cf4b09f6a6",
    ("quadrotor_wind_v0", "action_mode=attitude,task=proximity", 0): "a63be9c03c8452ea",
    ("quadrotor_wind_v0", "action_mode=attitude,task=proximity", 7): "6fedf628479200bb",
    ("pitch_stand_v0", "wind_estimate=bayes", 0): "f158e13a02c34c94",
    ("pitch_stand_v0", "wind_estimate=bayes", 7): "cfce951735543fe1",
    ("pitch_stand_v0", "wind_estimate=true", 0): "79afdae5219396fe",
    ("pitch_stand_v0", "wind_estimate=true", 7): "df3e47442c0bddfd",
    ("pitch_stand_v0", "wind_estimate=none", 0): "b384db20a06fc617",
    ("pitch_stand_v0", "wind_estimate=none", 7): "ac4e02b24f104eab",
}


def _canon(x, h) -> None:
    """Feed a canonical byte form of ``x`` (floats bit for bit) to the hash ``h``."""
    if isinstance(x, dict):
        h.update(b"{")
        for k in sorted(x):
            h.update(str(k).encode())
            _canon(x[k], h)
        h.update(b"}")
    elif isinstance(x, (bool, np.bool_)):
        h.update(b"T" if x else b"F")
    elif isinstance(x, (int, np.integer)):
        h.update(b"i" + str(int(x)).encode())
    elif isinstance(x, (float, np.floating)):
        h.update(b"f" + struct.pack("<d", float(x)))
    elif isinstance(x, str):
        h.update(b"s" + x.encode())
    elif x is None:
        h.update(b"N")
    else:
        a = np.asarray(x)
        h.update(b"a" + a.dtype.str.encode() + str(a.shape).encode() + a.tobytes())


def _actions(cfg, rng, n: int) -> np.ndarray:
    """(n, dim) float32 actions: quadrotor_wind, about hover with one step in ten far from it
    (so that episodes both crash and run to the horizon); pitch_stand, uniform."""
    if hasattr(cfg, "quadrotor"):
        q = cfg.quadrotor
        hover = 2.0 * (q.hover_force - q.force_min) / (q.force_max - q.force_min) - 1.0
        centre = (
            np.array([0.0, 0.0, 0.0, hover]) if cfg.action_mode == "attitude" else np.full(4, hover)
        )
        scale = np.where(rng.uniform(size=(n, 1)) < 0.9, 0.05, 0.6)
        return np.clip(centre + scale * rng.uniform(-1, 1, (n, 4)), -1, 1).astype(np.float32)
    return rng.uniform(-1, 1, (n, 2)).astype(np.float32)


def _single_digest(env_id: str, config: dict, seed: int, n_steps: int = 400) -> str:
    env = marl_sampling.make(env_id, horizon=HORIZON, **config)
    acts = _actions(env.cfg, np.random.default_rng(1000 + seed), n_steps)
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    _canon(obs, h)
    _canon(info, h)
    for a in acts:
        obs, r, te, tr, info = env.step(a)
        for x in (obs, r, te, tr, info):
            _canon(x, h)
        if te or tr:
            obs, info = env.reset()
            _canon(obs, h)
            _canon(info, h)
    return h.hexdigest()[:16]


def _parse(key: str) -> dict:
    return dict(kv.split("=") for kv in key.split(","))


@pytest.mark.parametrize("env_id, key, seed", sorted(DIGESTS))
def test_single_env_episodes_unchanged(env_id, key, seed):
    assert _single_digest(env_id, _parse(key), seed) == DIGESTS[env_id, key, seed]
