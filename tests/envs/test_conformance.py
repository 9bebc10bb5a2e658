"""Every registered environment passes the PettingZoo (or Gymnasium and stable-baselines3) checkers.

The suite is parametrised over ``marl_sampling.registered_envs()``: registering an env enrolls it.
A probe env (``tests/probe_env.py``) runs through the same checks so that the suite itself is
tested, and broken variants of the probe must fail them.
"""

from __future__ import annotations

import importlib
import warnings

import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test, render_test

import marl_sampling
from marl_sampling import registry

PROBE = "tests.probe_env"
CYCLES = 60


def check_parallel_module(module, **config) -> None:
    """PettingZoo's parallel API, seed and render tests on ``module``'s env."""
    for name in ("env", "parallel_env", "raw_env"):
        assert hasattr(module, name), f"{module.__name__} lacks {name} (PettingZoo convention)"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # PettingZoo warns about things the checkers then test
        parallel_api_test(module.parallel_env(**config), num_cycles=CYCLES)
        parallel_seed_test(lambda: module.parallel_env(**config), num_cycles=CYCLES)
        render_test(lambda render_mode=None: module.env(render_mode=render_mode, **config))


def check_gymnasium_module(module, gymnasium_id: str | None = None, **config) -> None:
    """Gymnasium's and stable-baselines3's env checkers on ``module``'s env; with its Gymnasium
    registration, on the env ``gymnasium.make`` builds (whose spec lets the checker rebuild it
    in every render mode)."""
    import gymnasium
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    for name in ("env", "raw_env"):
        assert hasattr(module, name), f"{module.__name__} lacks {name}"
    if gymnasium_id is None:
        gym_check(module.raw_env(**config), skip_render_check=False)
    else:
        made = gymnasium.make(gymnasium_id, **config)
        assert isinstance(made.unwrapped, module.raw_env)
        gym_check(made.unwrapped, skip_render_check=False)
    sb3_check(module.raw_env(**config), warn=True)


@pytest.mark.parametrize("env_id", [*registry.registered_envs(), "probe"])
def test_env_conforms(env_id):
    if env_id == "probe":
        check_parallel_module(importlib.import_module(PROBE))
        return
    spec = registry.spec(env_id)
    if spec.kind == "gymnasium":
        check_gymnasium_module(spec.load(), spec.gymnasium_id)
    else:
        check_parallel_module(spec.load())


def test_a_space_rebuilt_every_call_fails_the_suite():
    with pytest.raises(AssertionError):
        check_parallel_module(importlib.import_module(PROBE), fresh_spaces=True)


def test_make_builds_and_rejects(monkeypatch):
    registry.register("probe_v0", PROBE)
    try:
        env = marl_sampling.make("probe_v0", n_agents=3)
        assert env.possible_agents == ["quad_0", "quad_1", "quad_2"]
        assert "probe_v0" in marl_sampling.registered_envs()
    finally:
        registry.unregister("probe_v0")
    with pytest.raises(ValueError, match="unknown env_id"):
        marl_sampling.make("probe_v0")
    with pytest.raises(ValueError, match="versioned"):
        registry.register("Probe", PROBE)
    with pytest.raises(ValueError, match="kind"):
        registry.register("probe_v1", PROBE, kind="aec")


@pytest.mark.parametrize("env_id", registry.registered_envs())
def test_the_env_record_is_complete(env_id):
    """Everything the layers above read from an env's record (``registry.EnvSpec``) holds: its
    config class is the env's, its metrics are computed (``eval.metrics``) under the names and
    within the ranges it declares, its curves are infos of the env, its short episode ends
    early; a suite scenario, a soak setting and a baseline cover it."""
    import dataclasses

    import baselines
    from eval.leaderboard.suites import all_scenarios
    from eval.metrics import episode_metrics
    from eval.perf import soak
    from eval.rollout import rollout

    record = registry.spec(env_id)
    assert dataclasses.is_dataclass(record.config_class())
    env = record.make(**record.short_config)
    assert isinstance(env.unwrapped.cfg, record.config_class())
    ep = rollout(env, baselines.make("random", env), seed=0)
    assert ep.steps < 1000, "the short episode is not short"
    metrics = episode_metrics(env_id, ep, record.short_config)
    assert record.primary in metrics
    for name, value in metrics.items():
        m = record.metric(name)
        assert m.low <= value <= m.high, (name, value)
    assert set(record.curves) <= set(ep.curves), "a curve is not an info key of the env"
    # the suites and the soak run each env's newest version; an older one (gp_coverage_v0) is
    # covered there through the newest of its family, and its episodes by tests/recorded.py
    newest = next(e for e in registry.current_envs() if registry.spec(e).family == record.family)
    assert any(sc.env == newest for sc in all_scenarios().values()), "no suite scenario"
    assert any(s.env == newest for s in soak.SETTINGS.values()), (
        "no soak setting (eval/perf/soak.toml)"
    )
    assert baselines.supporting(env_id, analytic_only=True), "no analytic baseline declares it"


def test_the_records_agree_with_what_they_name():
    """The baselines declare registered envs only; the tracker's declaration cap bounds the
    detection rates (``marl_sampling/envs/__init__.py`` writes it without importing the LRT)."""
    import baselines
    from eval.metrics import FUNCTIONS
    from marl_sampling.estimation.lrt import MAX_DECLARATIONS

    for name in baselines.available():
        envs = baselines.BASELINES[name].envs
        assert envs is None or set(envs) <= set(registry.registered_envs()), name
    assert set(FUNCTIONS) <= set(registry.registered_envs())
    for env_id in registry.registered_envs():  # a later version is served by its previous one's
        assert registry.inherited(FUNCTIONS, env_id) is not None, env_id
    td = registry.spec("target_detection_v0")
    assert td.metric("captures_per_1000_steps").high == 1000.0 * MAX_DECLARATIONS
    assert td.metric("false_declarations_per_1000_steps").high == 1000.0 * MAX_DECLARATIONS
    with pytest.raises(ValueError, match="primary"):
        registry.register("probe_v2", PROBE, metrics=(registry.Metric("m", True),), primary="x")
    assert "probe_v2" not in registry.registered_envs()


@pytest.mark.parametrize("env_id", marl_sampling.registered_envs())
def test_an_env_is_freed_once_dropped(env_id):
    """The chunked soak saw ~20 MB more resident memory per env a process had made: a
    ``functools.cache`` on ``observation_space`` / ``action_space`` (the class's cache, keyed by
    ``self``) kept every env that was asked for a space alive, GP window and all. After a reset,
    steps, both spaces and ``state()``, dropping the env must free it."""
    import gc
    import weakref

    from marl_sampling import registry

    env = marl_sampling.make(env_id)
    parallel = registry.spec(env_id).kind == "parallel"
    if parallel:
        env.reset(seed=0)
        for agent in env.possible_agents:
            assert env.observation_space(agent) is env.observation_space(agent)
            env.action_space(agent)
        env.step({a: env.action_space(a).sample() for a in env.agents})
        env.state()
        with pytest.raises(ValueError, match="unknown agent"):
            env.observation_space("nobody")
    else:
        env.reset(seed=0)
        env.step(env.action_space.sample())
    ref = weakref.ref(env.unwrapped if not parallel else env)
    env.close()
    del env
    gc.collect()
    assert ref() is None
