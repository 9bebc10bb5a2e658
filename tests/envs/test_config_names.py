"""One name for one idea across the envs' configs: every field documented, the old names
refused, and nothing the project ships still using them."""

from __future__ import annotations

import dataclasses
import pathlib
import re
import tomllib

import pytest

import marl_sampling
from marl_sampling import registry
from marl_sampling._validation import field_docs
from marl_sampling.fleet import FleetConfig

ROOT = pathlib.Path(__file__).resolve().parents[2]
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
# (env, a field's old name, a value): the names went in 0.2.0 (docs/changelog.md)
OLD_NAMES = [
    ("quadrotor_wind_v0", "control_dt", 0.01),
    ("gp_coverage_v0", "duration", 6.0),
    ("gp_coverage_v1", "duration", 6.0),
    ("proximity_flight_v0", "gust_sigma", 0.3),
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


@pytest.mark.parametrize("env_id, old, value", OLD_NAMES)
def test_an_old_name_is_refused_naming_it(env_id, old, value):
    with pytest.raises(ValueError, match=old):
        marl_sampling.make(env_id, **SMALL[env_id], **{old: value})
    with pytest.raises(TypeError, match=old):
        CONFIGS[env_id](**{old: value})
    assert f"{old} ->" not in CONFIGS[env_id].__doc__


def test_the_fleet_refuses_the_old_safety_distance_name():
    with pytest.raises(TypeError, match="collision_distance"):
        FleetConfig(collision_distance=0.2)
    overrides = {"fleet_overrides": {"collision_distance": 0.2}}
    with pytest.raises(
        ValueError, match=r"unknown FleetConfig field\(s\) \['collision_distance'\]"
    ):
        marl_sampling.make("target_detection_v0", **SMALL["target_detection_v0"], **overrides)


def test_nothing_the_project_ships_uses_an_old_name():
    old = {name for _, name, _ in OLD_NAMES}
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
        if path.name in ("leaderboard-log.md", "speed-log.md", "ARCHITECTURE.md", "changelog.md"):
            continue  # dated logs keep their words; ARCHITECTURE and the changelog name the removed
        hits = [m.group(0) for m in pattern.finditer(path.read_text())]
        assert hits == [], (path.name, hits)


def test_the_shipped_policys_manifest_names_the_current_fields():
    """gp_ppo_small's manifest records the 48-step horizon it was trained with (written as
    ``duration = 12`` h before the old name went), which its scenario's config matches."""
    from eval.leaderboard.policies import config_differences, read_manifest

    manifest = read_manifest(ROOT / "policies" / "gp_ppo_small")
    assert manifest.config == {"horizon": 48}
    diff = config_differences("policy:policies/gp_ppo_small", "gp_coverage_v0", {"horizon": 48})
    assert diff == {}
