"""Scenario suites: ``eval/leaderboard/suites/*.toml``, each a list of scenarios others can script
 against.

A scenario names an env id, config overrides, an episode count and public dev seeds:

    [[scenarios]]
    id = "td-fig4-4"                 # the id the runner and the leaderboard use
    env = "target_detection_v0"
    episodes = 10
    seeds = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
    config = { horizon = 3000 }      # overrides of the env's config dataclass

A leaderboard host keeps its test seeds to itself with ``--seeds-file`` (a JSON list of ints, or
``{"scenario id": [seeds]}``).
"""

from __future__ import annotations

import pathlib
import tomllib
from dataclasses import dataclass, field

from eval.leaderboard.results import SEED_MAX, ResultFileError, read_json

SUITE_DIR = pathlib.Path(__file__).resolve().parent


@dataclass(frozen=True)
class Scenario:
    id: str
    env: str
    episodes: int
    seeds: tuple
    config: dict = field(default_factory=dict, hash=False, compare=False)
    suite: str = ""

    def with_seeds(self, seeds) -> Scenario:
        seeds = tuple(int(s) for s in seeds)
        return Scenario(self.id, self.env, len(seeds), seeds, self.config, self.suite)


class SuiteFolderError(ValueError):
    """The suite folder is missing or holds no suite: an installation without its package data
    (a ``ValueError``, so that every tool reports it as a message and exits 2)."""


def suite_names() -> list[str]:
    """The names of the suites in ``SUITE_DIR``; ``SuiteFolderError`` naming the folder when it
    is missing or holds none."""
    names = sorted(p.stem for p in SUITE_DIR.glob("*.toml"))
    if not names:
        state = "holds no suite (*.toml)" if SUITE_DIR.is_dir() else "does not exist"
        raise SuiteFolderError(
            f"the suite folder {SUITE_DIR} {state}: this installation lacks its package data; "
            "reinstall marl_sampling from a wheel or a checkout (pip install .)"
        )
    return names


def load_suite(name: str) -> list[Scenario]:
    """The scenarios of ``eval/leaderboard/suites/<name>.toml``; ``ValueError`` for an unknown
    suite."""
    path = SUITE_DIR / f"{name}.toml"
    if not path.exists():
        raise ValueError(f"unknown suite {name!r}; known: {', '.join(suite_names())}")
    data = tomllib.loads(path.read_text())
    out = []
    for raw in data.get("scenarios", []):
        missing = {"id", "env", "episodes", "seeds"} - set(raw)
        if missing:
            raise ValueError(f"suite {name}: scenario {raw.get('id', '?')} lacks {sorted(missing)}")
        seeds = check_seeds(raw["seeds"], f"suite {name}: scenario {raw['id']}: seeds")
        episodes = int(raw["episodes"])
        if episodes > len(seeds):
            raise ValueError(
                f"suite {name}: scenario {raw['id']} has {episodes} episodes but {len(seeds)} seeds"
            )
        out.append(
            Scenario(
                raw["id"], raw["env"], episodes, seeds[:episodes], dict(raw.get("config", {})), name
            )
        )
    return out


def all_scenarios() -> dict[str, Scenario]:
    found: dict[str, Scenario] = {}
    for name in suite_names():
        for sc in load_suite(name):
            if sc.id in found and found[sc.id].config != sc.config:
                raise ValueError(f"scenario id {sc.id!r} is defined differently in two suites")
            found.setdefault(sc.id, sc)
    return found


def get_scenario(scenario_id: str) -> Scenario:
    scenarios = all_scenarios()
    if scenario_id not in scenarios:
        raise ValueError(f"unknown scenario {scenario_id!r}; known: {', '.join(sorted(scenarios))}")
    return scenarios[scenario_id]


def check_seeds(seeds, where: str) -> tuple:
    """``seeds`` as a tuple of ints if it is a non-empty list of distinct integers in
    [0, 2**32 - 1] (Gymnasium refuses negative seeds; a repeated seed would count one episode
    twice); else ``ValueError`` naming ``where`` and the first bad entry."""

    if not isinstance(seeds, list) or not seeds:
        raise ValueError(f"{where} must hold a non-empty list of integers")
    seen = set()
    for i, s in enumerate(seeds):
        if isinstance(s, bool) or not isinstance(s, int):
            raise ValueError(f"{where}: entry {i} is {s!r}, not an integer")
        if not 0 <= s <= SEED_MAX:
            raise ValueError(f"{where}: entry {i} is {s}, outside [0, {SEED_MAX}]")
        if s in seen:
            raise ValueError(f"{where}: seed {s} appears twice")
        seen.add(s)
    return tuple(seeds)


def read_seeds_file(path, scenario_id: str) -> tuple:
    """Seeds for ``scenario_id`` from a JSON list or a ``{scenario: [seeds]}`` mapping (strict
    JSON, at most 1 MiB), checked by ``check_seeds``; every error names the file."""

    try:
        data = read_json(path, "seeds file", cap=1 << 20)
    except ResultFileError as err:
        raise ValueError(f"cannot read {err}") from None
    if isinstance(data, dict):
        if scenario_id not in data:
            raise ValueError(f"seeds file {path} has no seeds for scenario {scenario_id!r}")
        return check_seeds(data[scenario_id], f"seeds file {path}, scenario {scenario_id}")
    return check_seeds(data, f"seeds file {path}")
