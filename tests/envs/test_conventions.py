"""The ecosystems' conventions: PettingZoo-style ``<id>`` modules with ``parallel_env`` and
``env`` (AEC), ``help(env)`` showing the env's tables, Gymnasium ids with ``max_episode_steps``
that ``gymnasium.make`` finds in a fresh interpreter, and the ``gymnasium.envs`` entry point."""

import importlib
import json
import pathlib
import pydoc
import subprocess
import sys
import tomllib

import gymnasium
import numpy as np
import pytest

import marl_sampling
from marl_sampling import registry

ROOT = pathlib.Path(__file__).resolve().parents[2]
SMALL = registry.per_version(
    {  # a later version takes its previous version's
        "target_detection_v0": {"n_vehicles": 2, "horizon": 5},
        "gp_coverage_v0": {"n_vehicles": 2, "horizon": 4, "grid_n": 8},
        "proximity_flight_v0": {"n_vehicles": 2, "horizon": 5},
        "quadrotor_wind_v0": {"horizon": 5},
        "pitch_stand_v0": {"horizon": 5},
    }
)


def test_every_id_has_a_small_config_here():
    assert set(SMALL) == set(marl_sampling.registered_envs())


@pytest.mark.parametrize("env_id", sorted(SMALL))
def test_versioned_module_builds_the_registered_env(env_id):
    alias = importlib.import_module(f"marl_sampling.envs.{env_id}")
    spec = registry.spec(env_id)
    assert alias.raw_env is spec.load().raw_env
    config = SMALL[env_id]
    if spec.kind == "parallel":
        a, b = alias.parallel_env(**config), marl_sampling.make(env_id, **config)
        obs_a, _ = a.reset(seed=3)
        obs_b, _ = b.reset(seed=3)
        assert obs_a.keys() == obs_b.keys()
        for agent in obs_a:
            np.testing.assert_array_equal(obs_a[agent], obs_b[agent])
        aec = alias.env(**config)  # PettingZoo's AEC API through its converter
        aec.reset(seed=3)
        assert aec.agent_selection == aec.possible_agents[0]
        np.testing.assert_array_equal(aec.observe(aec.agent_selection), obs_a[aec.agent_selection])
    else:
        a, b = alias.env(**config), marl_sampling.make(env_id, **config)
        np.testing.assert_array_equal(a.reset(seed=3)[0], b.reset(seed=3)[0])
    assert "Observation" in alias.__doc__


@pytest.mark.parametrize("env_id", sorted(SMALL))
def test_help_on_an_env_shows_its_tables(env_id):
    env = marl_sampling.make(env_id, **SMALL[env_id])
    text = pydoc.render_doc(env, renderer=pydoc.plaintext)
    module_doc = registry.spec(env_id).load().__doc__
    table_line = next(line for line in module_doc.splitlines() if "| Observation" in line)
    assert table_line.strip() in text
    assert "see the module docstring" not in text.replace(table_line, "") or table_line in text


@pytest.mark.parametrize("env_id", ["quadrotor_wind_v0", "pitch_stand_v0"])
def test_gymnasium_spec_sets_max_episode_steps_to_the_default_horizon(env_id):
    spec = registry.spec(env_id)
    gym_spec = gymnasium.spec(spec.gymnasium_id)
    assert gym_spec.max_episode_steps == spec.load().raw_env().cfg.horizon
    env = gymnasium.make(spec.gymnasium_id)
    assert env.spec.max_episode_steps == gym_spec.max_episode_steps


@pytest.mark.parametrize("horizon", [None, 7])
def test_gymnasium_make_vec_truncates_at_the_horizon(horizon):
    config = {} if horizon is None else {"horizon": horizon}
    venv = gymnasium.make_vec(
        "marl_sampling/PitchStand-v0", 2, vectorization_mode="vector_entry_point", **config
    )
    assert venv.unwrapped.cfg.horizon == (horizon or 500)
    venv.close()


def _fresh(code: str) -> str:
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_gymnasium_make_in_a_fresh_interpreter_with_the_module_prefix():
    out = _fresh(
        "import sys, gymnasium, json\n"
        "assert 'marl_sampling' not in sys.modules\n"
        "env = gymnasium.make('marl_sampling:marl_sampling/QuadrotorWind-v0', task='hover')\n"
        "print(json.dumps([env.spec.id, env.spec.max_episode_steps, env.unwrapped.cfg.task]))\n"
    )
    assert json.loads(out) == ["marl_sampling/QuadrotorWind-v0", 500, "hover"]


def test_the_gymnasium_entry_point_registers_the_ids():
    """pyproject's ``gymnasium.envs`` entry point names a function that, in a fresh interpreter,
    leaves every Gymnasium id of the registry registered (with its max_episode_steps)."""
    points = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]
    target = points["gymnasium.envs"]["marl_sampling"]
    module, _, function = target.partition(":")
    out = _fresh(
        "import importlib, json, gymnasium\n"
        f"ids = getattr(importlib.import_module({module!r}), {function!r})()\n"
        "print(json.dumps({i: gymnasium.spec(i).max_episode_steps for i in ids}))\n"
    )
    registered = json.loads(out)
    expected = {
        registry.spec(e).gymnasium_id
        for e in marl_sampling.registered_envs()
        if registry.spec(e).kind == "gymnasium"
    }
    assert set(registered) == expected
    assert all(steps == 500 for steps in registered.values())
