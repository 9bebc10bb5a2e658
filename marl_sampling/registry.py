"""The environment registry: ``make(env_id, **config)``, ``registered_envs()`` and ``spec(env_id)``,
each env's record (``EnvSpec``: module, kind, metrics, primary metric, curves, short episode).

Every environment module follows PettingZoo's convention: ``parallel_env(**config)`` (the
``ParallelEnv``), ``env(**config)`` (the AEC wrapper) and ``raw_env`` (the class); a single-agent
Gymnasium module provides ``raw_env`` and ``env`` and is also registered with Gymnasium under
``marl_sampling/<Name>-v<k>``. Ids carry a version (``target_detection_v0``); a change that
alters episodes bumps it. ``tests/envs/test_conformance.py`` runs the PettingZoo / Gymnasium /
stable-baselines3 checkers on every id registered here.
"""

from __future__ import annotations

import functools
import importlib
import math
import re
from dataclasses import dataclass

KINDS = ("parallel", "gymnasium")
_ID = re.compile(r"^[a-z][a-z0-9_]*_v\d+$")


@dataclass(frozen=True)
class Metric:
    """One per-episode figure of merit, under the name result files store it.

    higher_is_better : its direction (rankings, normalised scores, the best baseline);
    low, high : what a stored value can be (``eval.leaderboard.results.validate_result`` refuses a
    value outside: fractions in [0, 1], errors and rates non-negative); unit : what a value counts,
    shown beside it on the board ("m", "rad", "captures / 1000 steps", "fraction, 0-1")."""

    name: str
    higher_is_better: bool
    low: float = -math.inf
    high: float = math.inf
    unit: str = ""


@dataclass(frozen=True)
class EnvSpec:
    """The record of one env: every fact about it that the layers above read.

    env_id : versioned id; module : import path of the env module (``raw_env``, ``parallel_env``
    / ``env``; ``raw_env.config_class`` is its config dataclass); kind : ``"parallel"`` or
    ``"gymnasium"``; gymnasium_id, vector_entry_point, max_episode_steps : the Gymnasium
    registration (Gymnasium envs only; see ``register``).

    metrics : its ``Metric`` records (computed per episode by ``eval.metrics``, keyed by env id);
    primary : the one the leaderboard ranks and normalises by; curves : the info keys a result
    file keeps as curves (subsampled); short : config overrides that shorten an episode to a
    few dozen or a hundred steps through its length field alone (``horizon``),
    for quick whole-episode checks (``tests/envs/test_determinism.py``).

    previous : the id of the version this one replaces (``gp_coverage_v1``'s is
    ``gp_coverage_v0``), or None. The versions of one env are a *family* (``family``, the id
    without its ``_vK``): they share the record's metrics, curves and short episode (``register``
    takes them from ``previous``), the metric functions of ``eval.metrics`` (keyed by family),
    the baselines that declare the family and the tests' small configs; a version changes what
    an episode is (agent names, observations), not what is scored. ``current_envs()`` lists the
    newest version of each family, the one the suites and the soak run; the older ones stay
    registered, unchanged, so stored results and shipped policies keep working.

    The baselines that support an env declare it themselves (``envs`` of a ``baselines.Policy``;
    ``baselines.supporting(env_id)``), and the soak settings of an env are in
    ``eval/perf/soak.toml``: this layer imports nothing from the layers above it."""

    env_id: str
    module: str
    kind: str = "parallel"
    gymnasium_id: str | None = None
    vector_entry_point: str | None = None
    max_episode_steps: int | None = None
    metrics: tuple[Metric, ...] = ()
    primary: str | None = None
    curves: tuple[str, ...] = ()
    short: tuple[tuple[str, object], ...] = ()
    previous: str | None = None

    @property
    def family(self) -> str:
        """The id without its version: ``"gp_coverage"`` for ``gp_coverage_v1``."""
        return self.env_id.rsplit("_v", 1)[0]

    @property
    def version(self) -> int:
        """The id's version number K of ``_vK``."""
        return int(self.env_id.rsplit("_v", 1)[1])

    def load(self):
        return importlib.import_module(self.module)

    def make(self, **config):
        """The env with config overrides ``config`` (``marl_sampling.make``)."""
        module = self.load()
        return module.parallel_env(**config) if self.kind == "parallel" else module.env(**config)

    def config_class(self):
        """The env's config dataclass (``raw_env.config_class`` of its module)."""
        return self.load().raw_env.config_class

    def metric(self, name: str) -> Metric:
        """The ``Metric`` record ``name`` of this env; ``ValueError`` if it has none."""
        for m in self.metrics:
            if m.name == name:
                return m
        known = ", ".join(m.name for m in self.metrics) or "none"
        raise ValueError(f"env {self.env_id} has no metric {name!r}; its metrics: {known}")

    @property
    def metric_names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.metrics)

    @property
    def short_config(self) -> dict:
        """``short`` as config overrides."""
        return dict(self.short)


_REGISTRY: dict[str, EnvSpec] = {}


def register(
    env_id: str,
    module: str,
    kind: str = "parallel",
    gymnasium_id: str | None = None,
    vector_entry_point: str | None = None,
    max_episode_steps: int | None = None,
    metrics=(),
    primary: str | None = None,
    curves=(),
    short: dict | None = None,
    previous: str | None = None,
):
    """Add an env's record (``EnvSpec``, whose docstring says what each field means) to the
    registry, and a Gymnasium env to Gymnasium's registry.

    vector_entry_point : the name in ``module`` of a Gymnasium ``VectorEnv`` class (Gymnasium
    envs only), registered so that ``gymnasium.make_vec(gymnasium_id, num_envs=B,
    vectorization_mode="vector_entry_point", **config)`` builds it.
    max_episode_steps : the Gymnasium spec's ``max_episode_steps`` (the env's default
    ``horizon``): ``gymnasium.make`` then adds its ``TimeLimit`` (pass ``max_episode_steps``
    with a longer ``horizon``); the vector env truncates at ``horizon``
    (``gymnasium_vector_env``).
    previous : the registered id of the version this one replaces (same family, a lower
    version): the metrics, primary metric, curves and short episode not given here are its."""
    if not _ID.match(env_id):
        raise ValueError(f"env_id {env_id!r} must look like 'name_v0' (lower case, versioned)")
    if previous is not None:
        old = spec(previous)
        family, version = env_id.rsplit("_v", 1)
        if old.family != family or old.version >= int(version):
            raise ValueError(
                f"env {env_id}: previous {previous!r} must be a lower version of {family!r}"
            )
        if old.kind != kind:
            raise ValueError(f"env {env_id}: kind {kind!r}, its previous version's {old.kind!r}")
        metrics = metrics or old.metrics
        primary = primary or old.primary
        curves = curves or old.curves
        short = dict(old.short) if short is None else short
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    metrics = tuple(metrics)
    names = [m.name for m in metrics]
    if len(set(names)) != len(names):
        raise ValueError(f"env {env_id}: metric names {names} repeat")
    if metrics and primary not in names:
        raise ValueError(f"env {env_id}: primary {primary!r} is not one of its metrics {names}")
    new = EnvSpec(
        env_id,
        module,
        kind,
        gymnasium_id,
        vector_entry_point,
        max_episode_steps,
        metrics,
        primary,
        tuple(curves),
        tuple((short or {}).items()),
        previous,
    )
    if env_id in _REGISTRY and _REGISTRY[env_id] != new:
        raise ValueError(f"env_id {env_id!r} is already registered to {_REGISTRY[env_id].module}")
    _REGISTRY[env_id] = new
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
    return new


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


def current_envs() -> list[str]:
    """The newest registered version of each family, sorted (what the suites and the soak run;
    ``EnvSpec.previous``)."""
    newest: dict[str, EnvSpec] = {}
    for s in _REGISTRY.values():
        if s.family not in newest or s.version > newest[s.family].version:
            newest[s.family] = s
    return sorted(s.env_id for s in newest.values())


def lineage(env_id: str) -> list[str]:
    """``env_id`` and the versions it replaces (``EnvSpec.previous``), newest first."""
    out = [spec(env_id).env_id]
    while _REGISTRY[out[-1]].previous is not None:
        out.append(_REGISTRY[out[-1]].previous)
    return out


def inherited(table, env_id: str):
    """The key of ``table`` (a mapping or a collection keyed by env id) that serves
    ``env_id``: ``env_id`` itself or else the newest version it replaces (``lineage``); None if
    none does. So ``eval.metrics.FUNCTIONS``, a baseline's ``envs`` and the tests' per-env
    configs serve a new version through its record, without an entry of its own."""
    return next((e for e in lineage(env_id) if e in table), None)


def per_version(table: dict) -> dict:
    """``table`` (keyed by env id) extended to every registered id that it serves through
    ``inherited``: ``{"gp_coverage_v0": x}`` becomes ``{"gp_coverage_v0": x, "gp_coverage_v1":
    x}``. Keys that are not registered ids are dropped."""
    out = {}
    for e in registered_envs():
        key = inherited(table, e)
        if key is not None:
            out[e] = table[key]
    return out


def versions(family: str) -> list[str]:
    """The registered ids of ``family`` (``"gp_coverage"``), oldest first."""
    return sorted((s.env_id for s in _REGISTRY.values() if s.family == family),
                  key=lambda e: _REGISTRY[e].version)  # fmt: skip


def spec(env_id: str) -> EnvSpec:
    """The record of ``env_id``; ``ValueError`` naming the registered ids if there is none."""
    if env_id not in _REGISTRY:
        known = ", ".join(registered_envs()) or "none yet"
        raise ValueError(f"unknown env_id {env_id!r}; registered: {known}")
    return _REGISTRY[env_id]


def make(env_id: str, **config):
    """Build a registered environment: the ``ParallelEnv`` of a multi-agent id (PettingZoo
    parallel API) or the ``gymnasium.Env`` of a single-agent id. ``config`` overrides the env's
    config dataclass; an unknown key raises ``ValueError``."""
    return spec(env_id).make(**config)
