"""One name for one idea across the envs' configs (issue 20): every field documented, the old
names deprecated for one version, and nothing the project ships still using them."""

from __future__ import annotations

import dataclasses
import pathlib
import re
import tomllib
import warnings

import pytest

import marl_sampling
from marl_sampling import registry
from marl_sampling._validation import field_docs
from marl_sampling.fleet import FleetConfig

ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIGS = {e: registry.spec(e).config_class() for e in marl_sampling.registered_envs()}
SMALL = registry.per_version(
    {  # a later version takes its previous version's
        "target_detection_v0": {"n_vehicles": 2, "grid_n": 8, "horizon": 5},
        "gp_coverage_v0": {"n_vehicles": 2, "grid_n": 6, "crop": 3},
        "proximity_flight_v0": {"n_vehicles": 2, "grid_n": 9, "crop": 5, "horizon": 5},
        "pitch_stand_v0": {"horizon": 5},
        "quadrotor_wind_v0": {"horizon": 5},
    }
)
# (env, old keyword, its value, new field, the value the new field then holds)
RENAMED = [
    ("quadrotor_wind_v0", "control_dt", 0.01, "dt", 0.01),
    ("gp_coverage_v0", "duration", 6.0, "horizon", 24),
    ("proximity_flight_v0", "gust_sigma", 0.3, "gust_sigma_range", (0.3, 0.3)),
]


@pytest.mark.parametrize("env_id", sorted(CONFIGS))
def test_every_config_field_has_its_own_docstring_that_help_shows(env_id):
    cls = CONFIGS[env_id]
    docs = field_docs(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    assert [n for n in names if not docs.get(n, "").strip()] == []
    section = cls.__doc__[cls.__doc__.index("Fields\n------") :]
    for name in names:
        assert re.search(rf"^{name} = ", section, re.M), name
        assert docs[name].splitlines()[0] in section, name


def test_one_name_for_each_idea_across_the_envs():
    fields = {e: {f.name for f in dataclasses.fields(c)} for e, c in CONFIGS.items()}
    for env_id, names in fields.items():
        assert "horizon" in names and "dt" in names, env_id  # the episode's steps, the step
        assert not names & {"control_dt", "duration", "gust_sigma", "collision_distance"}
    assert "safety_distance" in {f.name for f in dataclasses.fields(FleetConfig)}


@pytest.mark.parametrize("env_id, old, value, new, expected", RENAMED)
def test_the_old_names_keep_working_for_one_version(env_id, old, value, new, expected):
    with pytest.warns(DeprecationWarning, match=f"{old} is deprecated, use {new}"):
        env = marl_sampling.make(env_id, **SMALL[env_id], **{old: value})
    assert getattr(env.unwrapped.cfg if hasattr(env, "unwrapped") else env.cfg, new) == expected
    cls = CONFIGS[env_id]
    with pytest.warns(DeprecationWarning):
        cfg = cls(**{old: value})
    assert cfg == cls(**{new: expected})
    with pytest.raises(ValueError, match="not both"):
        cls(**{old: value, new: expected})
    assert f"{old} -> {new}" in cls.__doc__


def test_the_old_names_give_the_same_episodes():
    with pytest.warns(DeprecationWarning):
        old = marl_sampling.make("proximity_flight_v0", **SMALL["proximity_flight_v0"],
                                 gust_sigma=0.4)  # fmt: skip
    new = marl_sampling.make("proximity_flight_v0", **SMALL["proximity_flight_v0"],
                             gust_sigma_range=(0.4, 0.4))  # fmt: skip
    a, _ = old.reset(seed=4)
    b, _ = new.reset(seed=4)
    for agent in a:
        assert (a[agent] == b[agent]).all()


def test_a_plain_rename_keeps_the_old_attribute_with_a_warning():
    with pytest.warns(DeprecationWarning):
        cfg = CONFIGS["quadrotor_wind_v0"](control_dt=0.01)
    with pytest.warns(DeprecationWarning, match="control_dt is deprecated"):
        assert cfg.control_dt == 0.01
    with pytest.warns(DeprecationWarning, match="collision_distance is deprecated"):
        fleet = FleetConfig(collision_distance=0.2)
    assert fleet.safety_distance == 0.2
    overrides = {"fleet_overrides": {"collision_distance": 0.2}}  # the env sets it itself
    with pytest.raises(ValueError, match=r"may not set \['safety_distance'\]"):
        with pytest.warns(DeprecationWarning):
            marl_sampling.make("target_detection_v0", **SMALL["target_detection_v0"], **overrides)


def test_nothing_the_project_ships_uses_an_old_name():
    old = {o for cls in CONFIGS.values() for o in getattr(cls, "_renamed", {})}
    assert old == {"control_dt", "duration", "gust_sigma"}
    checked = 0
    for path in sorted((ROOT / "eval").glob("**/*.toml")):
        data = tomllib.loads(path.read_text())
        for entry in [*data.get("scenarios", []), *data.get("settings", [])]:
            assert not set(entry.get("config", {})) & old, (path.name, entry)
            checked += 1
    assert checked > 20
    pattern = re.compile(r"\b(control_dt|gust_sigma|collision_distance)\b|\bduration\s*=")
    for path in [ROOT / "README.md", *sorted((ROOT / "examples").glob("*.py")),
                 *sorted((ROOT / "docs").glob("*.md"))]:  # fmt: skip
        if path.name in ("leaderboard-log.md", "speed-log.md", "ARCHITECTURE.md"):
            continue  # dated logs keep their words; ARCHITECTURE lists the deprecated names
        hits = [m.group(0) for m in pattern.finditer(path.read_text())]
        assert hits == [], (path.name, hits)


def test_the_shipped_policys_manifest_still_resolves():
    """gp_ppo_small's manifest records ``duration = 12`` (its bytes are hashed): the
    deprecated name resolves to the 48 steps it was trained with."""
    from eval.leaderboard.policies import config_differences

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        diff = config_differences("policy:policies/gp_ppo_small", "gp_coverage_v0",
                                  {"horizon": 48})  # fmt: skip
    assert diff == {}
