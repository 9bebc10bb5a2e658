"""The environment registry: ``make(env_id, **config)`` and ``registered_envs()``.

Every environment module follows PettingZoo's convention: ``parallel_env(**config)`` (the
``ParallelEnv``), ``env(**config)`` (the AEC wrapper) and ``raw_env`` (the class); a single-agent
Gymnasium module provides ``raw_env`` and ``env`` and is also registered with Gymnasium under
``marl_sampling/<Name>-v<k>``. Ids carry a version (``target_detection_v0``); a change that
alters episodes bumps it. ``tests/test_conformance.py`` runs the PettingZoo / Gymnasium /
stable-baselines3 checkers on every id registered here.
"""

from __future__ import annotations

import functools
import importlib
import re
from dataclasses import dataclass

KINDS = ("parallel", "gymnasium")
_ID = re.compile(r"^[a-z][a-z0-9_]*_v\d+$")


@dataclass(frozen=True)
class EnvSpec:
    """env_id : versioned id; module : import path of the env module; kind : ``"parallel"`` or
    ``"gymnasium"``; gymnasium_id : the Gymnasium registration (Gymnasium envs only)."""

    env_id: str
    module: str
    kind: str = "parallel"
    gymnasium_id: str | None = None

    def load(self):
        return importlib.import_module(self.module)


_REGISTRY: dict[str, EnvSpec] = {}


def register(
    env_id: str,
    module: str,
    kind: str = "parallel",
    gymnasium_id: str | None = None,
    vector_entry_point: str | None = None,
    max_episode_steps: int | None = None,
):
    """Add an environment module to the registry (and to Gymnasium's, for Gymnasium envs).

    vector_entry_point : the name in ``module`` of a Gymnasium ``VectorEnv`` class (Gymnasium
    envs only), registered so that ``gymnasium.make_vec(gymnasium_id, num_envs=B,
    vectorization_mode="vector_entry_point", **config)`` builds it.
    max_episode_steps : the Gymnasium spec's ``max_episode_steps`` (the env's default
    ``horizon``): ``gymnasium.make`` then adds its ``TimeLimit`` (pass ``max_episode_steps``
    with a longer ``horizon``); the vector env truncates at ``horizon``
    (``gymnasium_vector_env``)."""
    if not _ID.match(env_id):
        raise ValueError(f"env_id {env_id!r} must look like 'name_v0' (lower case, versioned)")
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    if env_id in _REGISTRY and _REGISTRY[env_id] != EnvSpec(env_id, module, kind, gymnasium_id):
        raise ValueError(f"env_id {env_id!r} is already registered to {_REGISTRY[env_id].module}")
    spec = EnvSpec(env_id, module, kind, gymnasium_id)
    _REGISTRY[env_id] = spec
    if kind == "gymnasium" and gymnasium_id is not None:
        import gymnasium

        if gymnasium_id not in gymnasium.registry:
            vector = None
            if vector_entry_point is not None:
                vector = functools.partial(gymnasium_vector_env, f"{module}:{vector_entry_point}")
            gymnasium.register(
                id=gymnasium_id,
                entry_point=f"{module}:raw_env",
                vector_entry_point=vector,
                max_episode_steps=max_episode_steps,
            )
    return spec


def gymnasium_vector_env(target: str, num_envs: int, max_episode_steps=None, **config):
    """The vector env ``target`` (``"module:Class"``) as ``gymnasium.make_vec`` builds it.

    Gymnasium passes the spec's ``max_episode_steps`` to a vector entry point; the envs truncate
    at their ``horizon`` instead, so it sets ``horizon`` only where ``config`` has none (a
    ``horizon`` given wins)."""
    module, _, name = target.partition(":")
    if max_episode_steps is not None and "horizon" not in config:
        config["horizon"] = max_episode_steps
    return getattr(importlib.import_module(module), name)(num_envs, **config)


def unregister(env_id: str) -> None:
    """Remove an id (for tests that register throw-away envs)."""
    _REGISTRY.pop(env_id, None)


def registered_envs() -> list[str]:
    """The registered env ids, sorted."""
    return sorted(_REGISTRY)


def spec(env_id: str) -> EnvSpec:
    if env_id not in _REGISTRY:
        known = ", ".join(registered_envs()) or "none yet"
        raise ValueError(f"unknown env_id {env_id!r}; registered: {known}")
    return _REGISTRY[env_id]


def make(env_id: str, **config):
    """Build a registered environment: the ``ParallelEnv`` of a multi-agent id (PettingZoo
    parallel API) or the ``gymnasium.Env`` of a single-agent id. ``config`` overrides the env's
    config dataclass; an unknown key raises ``ValueError``."""
    s = spec(env_id)
    module = s.load()
    if s.kind == "parallel":
        return module.parallel_env(**config)
    return module.env(**config)
