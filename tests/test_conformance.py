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
