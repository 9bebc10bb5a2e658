"""Result files of ``eval.leaderboard.run``: strict JSON I/O and the schema a file must pass to be
 trusted.

Every JSON file the leaderboard writes goes through ``eval.provenance.write_atomic`` (strict
JSON, a temporary file and a rename). ``read_json`` reads with a size cap and refuses ``NaN``,
``Infinity`` and nesting too deep, naming the file.

A result file (``schema_version`` 2) is trusted on resume or by the board only if
``validate_result`` accepts it against the run that wants it:

* the schema (``ResultFile``, ``EpisodeRecord``): strict types (a seed stored as ``"0"`` is
  refused), every metric a finite number, one of the env's metrics and within its range (the
  env's record, ``marl_sampling.registry.spec(env).metrics``), each curve as long as its
  ``step`` list;
* identity: the scenario, the env, the scenario's config (a forged config is refused, never
  rewritten), the policy and the *seed set* (``seeds``) are those of the run: a public run and a
  private-seed run cannot share a file;
* episodes: every seed in the seed set, none twice;
* provenance: the commit that produced each episode is recorded (``git_commit`` per episode);
  episodes from another commit than the running one are kept but flagged (``other_commits``).

A failed episode (the policy crashed, timed out or acted badly in the sandbox, or a metric was
not finite) is stored with ``failure`` (the reason) and no metrics; the board counts it.
"""

from __future__ import annotations

import hashlib
import json
import math
import pathlib

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from eval.leaderboard.policies import validation_message
from marl_sampling.registry import spec

SCHEMA_VERSION = 2
MAX_RESULT_BYTES = 64 << 20  # 64 MiB
SEED_MAX = 2**32 - 1  # Gymnasium's seeding refuses negative seeds; NumPy's SeedSequence takes any


class ResultFileError(ValueError):
    """A result file that cannot be trusted (the message names the file and the reason)."""


def _refuse_constant(name):
    raise ValueError(f"{name} is not JSON (strict JSON has no NaN or Infinity)")


def read_json(path, what: str = "file", cap: int = MAX_RESULT_BYTES):
    """Parse the strict JSON at ``path`` (a regular file of at most ``cap`` bytes)."""
    p = pathlib.Path(path)
    try:
        if not p.is_file():
            raise ResultFileError(f"{what} {p}: not a regular file")
        size = p.stat().st_size
        if size > cap:
            raise ResultFileError(f"{what} {p}: {size} bytes, more than the cap of {cap}")
        text = p.read_text()
    except OSError as err:
        raise ResultFileError(f"cannot read {what} {p}: {err.strerror}") from None
    except UnicodeDecodeError:
        raise ResultFileError(f"{what} {p}: not UTF-8 text") from None
    try:
        return json.loads(text, parse_constant=_refuse_constant)
    except RecursionError:
        raise ResultFileError(f"{what} {p}: nested too deeply") from None
    except ValueError as err:  # JSONDecodeError included
        raise ResultFileError(f"{what} {p} is not strict JSON ({err})") from None


class EpisodeRecord(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid")
    seed: int = Field(ge=0, le=SEED_MAX)
    steps: int = Field(ge=0)
    metrics: dict[str, float]
    curves: dict[str, list[float]]
    git_commit: str
    failure: str | None = None


class ResultFile(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid")
    schema_version: int
    scenario: str
    env: str
    config: dict
    policy: str
    privileged: bool
    seeds: list[int]
    episodes: list[EpisodeRecord]
    summary: dict[str, float]
    failures: int = Field(ge=0)
    hardware: str
    versions: dict[str, str]
    git_commit: str
    other_commits: list[str] = []
    wall_time_s: float | None = None


def _first_error(err: ValidationError, path) -> str:
    return validation_message(err, f"result file {path}")


def validate_result(data, path, scenario, policy: str, seeds) -> dict:
    """``data`` (parsed from ``path``) if it is a trustworthy result file for this run
    (``scenario``: an ``eval.leaderboard.suites.Scenario``; ``seeds``: the run's seed list); else
    ``ResultFileError`` with the reason. See the module docstring for what is checked."""
    if not isinstance(data, dict):
        raise ResultFileError(f"result file {path} holds {type(data).__name__}, not an object")
    if data.get("schema_version") != SCHEMA_VERSION:
        raise ResultFileError(
            f"{path} has schema version {data.get('schema_version')}, this runner writes "
            f"{SCHEMA_VERSION}"
        )
    if data.get("scenario") != scenario.id or data.get("policy") != policy:
        raise ResultFileError(
            f"{path} holds {data.get('scenario')} / {data.get('policy')}, not "
            f"{scenario.id} / {policy}"
        )
    try:
        ResultFile.model_validate(data)
    except ValidationError as err:
        raise ResultFileError(_first_error(err, path)) from None
    if data["env"] != scenario.env:
        raise ResultFileError(f"{path}: env {data['env']!r}, the scenario's is {scenario.env!r}")

    record = {m.name: m for m in spec(scenario.env).metrics}
    if data["config"] != scenario.config:
        raise ResultFileError(
            f"{path}: config {data['config']} differs from the scenario's {scenario.config}"
        )
    if data["seeds"] != list(seeds):
        raise ResultFileError(
            f"{path}: seed set {data['seeds']} differs from this run's {list(seeds)} (the seed "
            "set is part of a result file's identity: use another --out)"
        )
    wanted = set(seeds)
    seen = set()
    for i, ep in enumerate(data["episodes"]):
        where = f"{path}: episodes.{i}"
        if ep["seed"] not in wanted:
            raise ResultFileError(f"{where}: seed {ep['seed']} is not in the run's seed set")
        if ep["seed"] in seen:
            raise ResultFileError(f"{where}: seed {ep['seed']} appears twice")
        seen.add(ep["seed"])
        if ep["failure"] is not None and ep["metrics"]:
            raise ResultFileError(f"{where}: a failed episode with metrics")
        for name, value in ep["metrics"].items():
            if name not in record:
                raise ResultFileError(f"{where}.metrics.{name}: unknown metric")
            if not math.isfinite(value):
                raise ResultFileError(f"{where}.metrics.{name}: {value} is not finite")
            low, high = record[name].low, record[name].high
            if not low <= value <= high:
                raise ResultFileError(
                    f"{where}.metrics.{name}: {value} is outside its range [{low}, {high}]"
                )
        curves = ep["curves"]
        for name, values in curves.items():
            if not all(math.isfinite(v) for v in values):
                raise ResultFileError(f"{where}.curves.{name}: holds a non-finite value")
            if len(values) != len(curves.get("step", values)):
                raise ResultFileError(f"{where}.curves.{name}: not as long as curves.step")
    return data


def safe_name(text: str) -> str:
    """``text`` with every character but letters, digits and ``-_.`` written as ``_``."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)


def runs_file_name(scenario_id: str, policy: str, seeds) -> str:
    """The runs file of a (scenario, policy, seed set): readable, and collision-free through a
    hash of the exact policy SPEC and seeds."""
    key = json.dumps([scenario_id, policy, [int(s) for s in seeds]])
    digest = hashlib.sha256(key.encode()).hexdigest()[:12]
    return f"{safe_name(scenario_id)}__{safe_name(policy)[:80]}__{digest}.json"
