"""Soak test: every env for many steps in its harshest documented setting, checked at every step.

    python -m eval.perf.soak [--steps N | --steps-per-env N] [--envs ID ...] [--policies NAME ...]
                        [--settings NAME ...] [--workers K] [--seed S] [--out FILE]
                        [--chunk-steps N] [--resume] [--no-progress]
    python -m eval.perf.soak --summary REPORT [REPORT ...]    (the README's table of reports)

The full soak of the README: ``python -m eval.perf.soak --steps-per-env 1000000 --workers 2``. The
report is rewritten after every run, and ``--resume`` keeps the finished runs of an earlier
report at ``--out``, so a soak of many hours can be stopped and continued. ``--chunk-steps N``
splits every run into chunks of N steps, each a fresh env saved on its own (``split_chunks``):
a soak that takes more than one sitting (``gp_coverage_v0``'s million steps) then loses at most
the chunks in flight when it is stopped. Every run records the git commit it ran at, the
report the commit, hardware and versions (``eval.provenance``).

Each *setting* of ``eval/perf/soak.toml`` (``SETTINGS``, read from it; each entry says which hazards
it switches on) is one env id with config overrides that switch on the hazards its module
documents; each is run for ``N`` steps (default 20,000) under every *policy* that applies:
``random`` (uniform actions in the action space, ``baselines.make("random", env)``), every
baseline of ``baselines.supporting(env_id)`` that accepts the setting's config, and the
setting's soak-only scripted ``policies`` (``SCRIPTED``: ``descent``, a scripted vertical
descent for the quadrotor's attitude mode, below). Episodes are reset when they end
(``reset(seed=seed + episode)``; the policy is reset with the same seed), so a problem can be
replayed from its episode and step.

Settings (env: the hazards switched on; the file has the numbers):

* ``td-quadrotor-airwake`` (``target_detection_v0``): the 6-DOF fleet crowded into a small
  domain (mutual downwash), a ship airwake with Dryden gusts, targets rolling into obstacles.
* ``gp-largest-window`` (``gp_coverage_v1``): the largest GP window, scales unknown.
* ``gp-quadrotor-airwake`` (``gp_coverage_v1``): the 6-DOF fleet in that airwake and those gusts.
* ``proximity-gusts`` (``proximity_flight_v0``): lower vehicles through the upper ones' rotor
  wakes with no wind compensation, Dryden gusts.
* ``pitch-strong-wind`` (``pitch_stand_v0``): wind up to the top of the filter's grid.
* ``qw-ship-airwake``, ``qw-proximity-downwash``, ``qw-vrs-descent`` (``quadrotor_wind_v0``):
  ship landing in a strong airwake; hover under strong downwash; a descent through the
  vortex-ring region until the vehicle strikes the ground.

Checks after every ``reset`` and ``step``, each failure a *problem* (counted, the first few kept
with their episode, seed and step):

* no exception (an exception is recorded and the env reset);
* every observation finite and inside its space (``observation_space.contains``);
* every reward finite; terminations and truncations booleans;
* ``state()`` (PettingZoo) finite and inside ``state_space``; the ``state`` property of a
  Gymnasium env finite;
* every numeric info value (arrays and nested dicts included) finite;
* memory: peak resident set size (``resource.getrusage(RUSAGE_SELF).ru_maxrss``) after a warm-up
  (``WARMUP_STEPS`` = 1,000 steps, or a tenth of the run if that is less, and the first episode,
  or half the run if that is less: numba's compiled code, the GP window, the end-of-episode
  figures of ``gp_coverage_v0`` have all been allocated once by then) and at the end of the run.
  Growth beyond ``RSS_TOLERANCE_MB`` (64 MB) plus ``RSS_TOLERANCE_FRACTION`` (10 %) of the start
  is a problem.
  The peak never falls, so a run after a larger one can only show growth above that peak; the
  current RSS (``/proc/self/statm``, where it exists) is reported beside it in the JSON;
* the env is freed: once the run is over and the env closed, nothing may still reference it
  (``env_not_freed``; found by the chunked soak: a class-level cache of the spaces kept every
  env alive, about 20 MB each in ``gp_coverage_v0``'s largest window).

It prints one table row per (setting, policy): env, policy, steps, steps/s, peak RSS at the start
and the end (MB), problems; writes the JSON report to ``--out`` (default ``soak.json``) and exits
with status 1 if any run had a problem. ``run_soak`` is the same in-process
(``tests/eval/test_soak.py`` runs a short version under ``make test``).
"""

from __future__ import annotations

import marl_sampling  # noqa: F401  (first: the numerics mode, before numpy loads)

# isort: split

import argparse
import concurrent.futures as cf
import datetime
import gc
import json
import math
import multiprocessing
import os
import pathlib
import resource
import sys
import time
import tomllib
import traceback
import weakref
from typing import NamedTuple

import numpy as np
from tqdm import tqdm

import baselines
from eval.provenance import git_commit, provenance, write_atomic
from marl_sampling import registry

DEFAULT_STEPS = 20_000
WARMUP_STEPS = 1_000
RSS_TOLERANCE_MB = 64.0
RSS_TOLERANCE_FRACTION = 0.10
MAX_EXAMPLES = 5  # problems kept per run (all are counted)
MAX_EXCEPTIONS = 20  # a run stops after this many exceptions

SETTINGS_FILE = pathlib.Path(__file__).resolve().parent / "soak.toml"


class Setting(NamedTuple):
    """One soak setting: env id, config overrides, the soak-only scripted policies it adds."""

    env: str
    config: dict
    scripted: tuple


def load_settings(path=SETTINGS_FILE) -> dict[str, Setting]:
    """The settings of ``path`` (``eval/perf/soak.toml``) by id, in the file's order."""
    out = {}
    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"the soak settings {path} do not exist: this installation lacks its package data; "
            "reinstall marl_sampling from a wheel or a checkout (pip install .)"
        )
    for raw in tomllib.loads(path.read_text()).get("settings", []):
        missing = {"id", "env", "config"} - set(raw)
        if missing:
            raise ValueError(f"{path}: setting {raw.get('id', '?')} lacks {sorted(missing)}")
        if raw["id"] in out:
            raise ValueError(f"{path}: setting {raw['id']} appears twice")
        out[raw["id"]] = Setting(raw["env"], dict(raw["config"]), tuple(raw.get("policies", ())))
    return out


SETTINGS = load_settings()


class DescentPolicy:
    """Scripted descent for ``quadrotor_wind_v0`` in attitude mode: level attitude, no yaw rate,
    a collective thrust of 40-70 % of hover (drawn per episode) plus 5 % noise per step."""

    name = "descent"
    privileged = False

    def __init__(self, env):
        cfg = env.cfg
        if cfg.action_mode != "attitude":
            raise ValueError("descent needs action_mode='attitude'")
        q = cfg.quadrotor
        self._span = q.force_max - q.force_min
        self._fmin = q.force_min
        self._hover = q.hover_force
        self.reset()

    def reset(self, seed=None) -> None:
        self._rng = np.random.default_rng(seed)
        self._fraction = self._rng.uniform(0.4, 0.7)

    def act(self, obs):
        force = self._hover * (self._fraction + self._rng.uniform(-0.05, 0.05))
        a3 = 2.0 * (force - self._fmin) / self._span - 1.0
        return np.array([0.0, 0.0, 0.0, a3], np.float32)


SCRIPTED = {"descent": DescentPolicy}


# ----------------------------------------------------------------------------- memory


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far, MB (``ru_maxrss``: KiB on Linux, bytes on
    macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1024.0**2 if sys.platform == "darwin" else peak / 1024.0


def current_rss_mb() -> float | None:
    """Resident set size now, MB, from ``/proc/self/statm`` (None where there is none)."""
    try:
        pages = int(pathlib.Path("/proc/self/statm").read_text().split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return pages * resource.getpagesize() / 1024.0**2


def memory_grew(start_mb: float, end_mb: float) -> bool:
    return end_mb - start_mb > RSS_TOLERANCE_MB + RSS_TOLERANCE_FRACTION * start_mb


# ----------------------------------------------------------------------------- checks


def _non_finite(value, path: str = "") -> str | None:
    """Path of the first non-finite number in a (nested) value, or None."""
    if isinstance(value, dict):
        for k, v in value.items():
            bad = _non_finite(v, f"{path}[{k!r}]")
            if bad is not None:
                return bad
        return None
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            bad = _non_finite(v, f"{path}[{i}]")
            if bad is not None:
                return bad
        return None
    if isinstance(value, (bool, np.bool_, str)) or value is None:
        return None
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "fc" and not np.all(np.isfinite(value)):
            return f"{path} (array)"
        return None
    if isinstance(value, (int, float, np.integer, np.floating)):
        return None if math.isfinite(float(value)) else f"{path} = {value!r}"
    return None


class _Checker:
    """Runs the per-step checks on one env; collects problems."""

    def __init__(self, env, parallel: bool):
        self.env = env
        self.parallel = parallel
        self.count = 0
        self.kinds: dict[str, int] = {}
        self.examples: list[dict] = []
        self.where: dict = {}

    def problem(self, kind: str, detail: str) -> None:
        self.count += 1
        self.kinds[kind] = self.kinds.get(kind, 0) + 1
        if len(self.examples) < MAX_EXAMPLES:
            self.examples.append({"kind": kind, "detail": detail[:2000], **self.where})

    def observations(self, obs) -> None:
        env = self.env
        items = obs.items() if self.parallel else [("obs", obs)]
        for agent, o in items:
            space = env.observation_space(agent) if self.parallel else env.observation_space
            arr = np.asarray(o)
            if arr.dtype.kind in "fc" and not np.all(np.isfinite(arr)):
                self.problem("non_finite_observation", f"{agent}: {arr!r}")
            elif not space.contains(o):
                self.problem("observation_outside_space", f"{agent}: {arr!r} not in {space}")

    def rewards(self, rewards) -> None:
        items = rewards.items() if self.parallel else [("reward", rewards)]
        for agent, r in items:
            if not isinstance(r, (int, float, np.integer, np.floating)) or not math.isfinite(r):
                self.problem("non_finite_reward", f"{agent}: {r!r}")

    def flags(self, terms, truncs) -> None:
        for name, flags in (("termination", terms), ("truncation", truncs)):
            values = flags.values() if self.parallel else [flags]
            if not all(isinstance(v, (bool, np.bool_)) for v in values):
                self.problem(f"non_bool_{name}", repr(flags))

    def infos(self, infos) -> None:
        bad = _non_finite(infos)
        if bad is not None:
            self.problem("non_finite_info", bad)

    def state(self) -> None:
        env = self.env
        s = getattr(env, "state", None)
        if s is None:
            return
        arr = np.asarray(s() if callable(s) else s)
        if not np.all(np.isfinite(arr)):
            self.problem("non_finite_state", repr(arr))
            return
        space = getattr(env, "state_space", None)
        if space is not None and not space.contains(arr):
            self.problem("state_outside_space", f"{arr!r} not in {space}")


# ----------------------------------------------------------------------------- one run


def _policy(name: str, env):
    if name in SCRIPTED:
        return SCRIPTED[name](env)

    return baselines.make(name, env)


def policies_for(setting: str, requested=None) -> list[str]:
    """The policies that apply to ``setting``: random, the supporting baselines, its scripted
    ones (filtered by ``requested`` when given)."""

    env_id, _, scripted = SETTINGS[setting]
    names = ["random", *baselines.supporting(env_id, analytic_only=True), *scripted]
    if requested:
        names = [n for n in names if n in requested]
    return names


def _declines(setting: str, policy_name: str) -> str | None:
    """Why ``policy_name`` declines ``setting``'s config (its constructor's ``ValueError``), or
    None if it accepts it."""

    env_id, config, _ = SETTINGS[setting]
    env = marl_sampling.make(env_id, **config)
    try:
        _policy(policy_name, env)
    except ValueError as err:
        return str(err)
    finally:
        env.close()
    return None


def soak_run(setting: str, policy_name: str, steps: int, seed: int = 0, progress=None) -> dict:
    """``steps`` checked steps of ``setting`` under ``policy_name``; a report dict.

    Returns ``{"skipped": reason}`` in the report if the policy does not accept the setting's
    config (a ``ValueError`` from its constructor). After the run, with the env closed and every
    local of the run gone, the env object must be garbage (problem ``env_not_freed`` if not:
    something else keeps it, and all of its arrays, alive, e.g. a class-level cache keyed by the
    env; a process that makes envs one after another, as the chunks of a soak or an evaluation
    harness do, would grow by an env each time).
    """
    alive: list = []
    report = _soak_run(setting, policy_name, steps, seed, progress, alive)
    gc.collect()
    if alive and alive[0]() is not None:
        report["problems"] += 1
        report["problem_kinds"]["env_not_freed"] = 1
        if len(report["problem_examples"]) < MAX_EXAMPLES:
            report["problem_examples"].append(
                {"kind": "env_not_freed", "detail": f"{report['env']} referenced after close()"}
            )
    return report


def _soak_run(setting, policy_name, steps, seed, progress, alive) -> dict:
    """The run of ``soak_run``; appends a weak reference to its env to ``alive`` at the end."""

    env_id, config, _ = SETTINGS[setting]
    env = marl_sampling.make(env_id, **config)
    parallel = registry.spec(env_id).kind == "parallel"
    report = {"setting": setting, "env": env_id, "policy": policy_name, "config": config}
    try:
        policy = _policy(policy_name, env)
    except ValueError as err:
        env.close()
        return {**report, "skipped": str(err)}
    check = _Checker(env, parallel)
    episode, exceptions = 0, 0
    warmup = min(WARMUP_STEPS, max(1, steps // 10))
    rss_start = now_start = None

    def reset():
        ep_seed = seed + episode
        check.where = {"episode": episode, "seed": ep_seed, "step": 0}
        obs, infos = env.reset(seed=ep_seed)
        policy.reset(ep_seed)
        check.observations(obs)
        check.infos(infos)
        check.state()
        return obs

    start = time.perf_counter()
    obs = reset()
    done_steps, in_episode = 0, 0
    for k in range(steps):
        # the memory baseline: after the warm-up and the first episode (or half the run)
        if rss_start is None and k >= warmup and (episode >= 1 or k >= steps // 2):
            rss_start, now_start = peak_rss_mb(), current_rss_mb()
        in_episode += 1
        check.where = {"episode": episode, "seed": seed + episode, "step": in_episode}
        try:
            action = policy.act(obs)
            obs, rewards, terms, truncs, infos = env.step(action)
            check.observations(obs)
            check.rewards(rewards)
            check.flags(terms, truncs)
            check.infos(infos)
            check.state()
            done = (not env.agents) if parallel else bool(terms or truncs)
        except Exception as err:  # noqa: BLE001 - every exception is a finding
            exceptions += 1
            tb = traceback.format_exc(limit=-4)
            check.problem("exception", f"{type(err).__name__}: {err}\n{tb}")
            done = True
        done_steps += 1
        if progress is not None and done_steps % 50 == 0:
            progress.update(50)
        if exceptions >= MAX_EXCEPTIONS:
            check.problem("aborted", f"stopped after {exceptions} exceptions")
            break
        if done:
            episode += 1
            in_episode = 0
            try:
                obs = reset()
            except Exception as err:  # noqa: BLE001
                check.problem("exception", f"reset: {type(err).__name__}: {err}")
                break
    elapsed = time.perf_counter() - start
    if progress is not None:
        progress.update(done_steps % 50)
    if rss_start is None:
        rss_start, now_start = peak_rss_mb(), current_rss_mb()
    rss_end, now_end = peak_rss_mb(), current_rss_mb()
    if memory_grew(rss_start, rss_end):
        check.where = {"episode": episode, "step": in_episode}
        check.problem(
            "memory_growth",
            f"peak RSS grew from {rss_start:.1f} MB to {rss_end:.1f} MB over {done_steps} steps",
        )
    env.close()
    alive.append(weakref.ref(getattr(env, "unwrapped", env)))
    return {
        **report,
        "steps": done_steps,
        "episodes": episode,
        "seconds": round(elapsed, 3),
        "steps_per_s": round(done_steps / elapsed, 1) if elapsed > 0 else None,
        "rss_start_mb": round(rss_start, 1),
        "rss_end_mb": round(rss_end, 1),
        "rss_now_start_mb": None if now_start is None else round(now_start, 1),
        "rss_now_end_mb": None if now_end is None else round(now_end, 1),
        "problems": check.count,
        "problem_kinds": check.kinds,
        "problem_examples": check.examples,
    }


# ----------------------------------------------------------------------------- many runs


def select_settings(envs=None, settings=None) -> list[str]:
    """Settings filtered by env ids and by names; ``ValueError`` for unknown ones."""

    known_envs = set(marl_sampling.registered_envs())
    for e in envs or ():
        if e not in known_envs:
            raise ValueError(f"unknown env {e!r}; registered: {sorted(known_envs)}")
    for s in settings or ():
        if s not in SETTINGS:
            raise ValueError(f"unknown setting {s!r}; known: {sorted(SETTINGS)}")
    return [
        name
        for name, (env_id, _, _) in SETTINGS.items()
        if (not envs or env_id in envs) and (not settings or name in settings)
    ]


def plan_runs(steps=DEFAULT_STEPS, envs=None, settings=None, policies=None, steps_per_env=None):
    """The (setting, policy, steps) runs of a soak.

    steps : steps per run, an int or a mapping setting -> int (settings missing from it are
    skipped). steps_per_env : if given, overrides ``steps``: each env's total, shared evenly
    (rounded up) over all of that env's (setting, policy) runs.
    """
    names = select_settings(envs, settings)
    if steps_per_env is None and isinstance(steps, dict):
        names = [n for n in names if n in steps]
    pairs = [(n, p) for n in names for p in policies_for(n, policies)]
    if steps_per_env is not None:
        # share the budget over the runs that will run: a policy that declines the setting's
        # config would otherwise take its share with it
        pairs = [(n, p) for n, p in pairs if _declines(n, p) is None]
        per_env: dict[str, int] = {}
        for n, _ in pairs:
            per_env[SETTINGS[n][0]] = per_env.get(SETTINGS[n][0], 0) + 1
        return [(n, p, -(-int(steps_per_env) // per_env[SETTINGS[n][0]])) for n, p in pairs]
    return [(n, p, int(steps[n] if isinstance(steps, dict) else steps)) for n, p in pairs]


def split_chunks(plan, chunk_steps=None) -> list[tuple]:
    """The jobs of a plan: (setting, policy, planned steps, chunk, chunks, steps of the chunk).

    Without ``chunk_steps`` each run is one job. With it, a run of n steps becomes ceil(n /
    chunk_steps) jobs, each a fresh env and policy for ``chunk_steps`` steps (the last for the
    rest), whose episodes take seeds from ``seed + chunk * chunk_steps`` on (so no two chunks
    share an episode seed: an episode is at least one step); chunk 0 is the unchunked run's
    start. A stopped soak then loses at most the chunks in flight (``--resume``).
    """
    jobs = []
    for name, policy, n in plan:
        size = n if chunk_steps is None else int(chunk_steps)
        chunks = -(-n // size)
        for c in range(chunks):
            jobs.append((name, policy, n, c, chunks, min(size, n - c * size)))
    return jobs


def _job_key(job) -> tuple:
    return job[:5]


def _key(run: dict) -> tuple:
    return (
        run["setting"],
        run["policy"],
        run.get("planned_steps"),
        run.get("chunk", 0),
        run.get("chunks", 1),
    )


def _soak_job(args, progress=None) -> dict:
    job, seed, chunk_steps = args
    name, policy, planned, chunk, chunks, n = job
    run = soak_run(name, policy, n, seed=seed + chunk * (chunk_steps or 0), progress=progress)
    out = {**run, "planned_steps": planned, "git_commit": git_commit(), "pid": os.getpid()}
    if chunks > 1:
        out.update(chunk=chunk, chunks=chunks, chunk_steps=chunk_steps)
    return out


def _finished_runs(out, seed: int) -> dict:
    """Runs (or chunks) of an earlier report at ``out`` that completed, keyed by ``_key``."""
    try:
        old = json.loads(pathlib.Path(out).read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    if old.get("seed") != seed:
        return {}
    return {_key(r): r for r in old.get("runs", []) if "planned_steps" in r and "skipped" not in r}


def run_soak(
    steps=DEFAULT_STEPS,
    envs=None,
    settings=None,
    policies=None,
    seed: int = 0,
    progress=True,
    steps_per_env=None,
    workers: int = 1,
    out=None,
    resume: bool = False,
    chunk_steps=None,
) -> dict:
    """Soak every selected (setting, policy); the JSON-ready report.

    steps, steps_per_env : see ``plan_runs``. envs, settings, policies : optional filters (env
    ids, setting names, policy names). workers : runs in parallel, each in its own process (its
    RSS figures are then that process's own); 1 runs them one after another in this process.
    out : if given, the report is (re)written there atomically after every run, so a long soak
    that is stopped keeps what it finished. resume : keep the finished runs of the report at
    ``out`` (same seed, same setting, policy, steps and chunking) and run only the others.
    chunk_steps : if given, each run is split into chunks of that many steps (``split_chunks``),
    each reported and kept by ``resume`` on its own.
    """
    if chunk_steps is not None and int(chunk_steps) < 1:
        raise ValueError(f"chunk_steps must be positive, got {chunk_steps!r}")
    jobs = split_chunks(plan_runs(steps, envs, settings, policies, steps_per_env), chunk_steps)
    kept = _finished_runs(out, seed) if (resume and out is not None) else {}
    order = {_job_key(job): i for i, job in enumerate(jobs)}
    runs = [kept[key] for key in order if key in kept]
    resumed = len(runs)  # the earlier report's runs that this plan still has
    jobs = [job for job in jobs if _job_key(job) not in kept]
    started = datetime.datetime.now().astimezone().isoformat(timespec="seconds")

    def report():
        done = sorted(runs, key=lambda r: order.get(_key(r), 1 << 30))
        return {
            "date": started,
            **provenance(),  # git_commit, hardware, versions (eval.provenance)
            "seed": seed,
            "workers": workers,
            "steps_per_env": steps_per_env,
            "chunk_steps": chunk_steps,
            "rss_tolerance_mb": RSS_TOLERANCE_MB,
            "rss_tolerance_fraction": RSS_TOLERANCE_FRACTION,
            "resumed_runs": resumed,
            "runs": done,
            "problems": sum(r.get("problems", 0) for r in done),
        }

    def finished(run):
        runs.append(run)
        if out is not None:
            write_atomic(out, report(), default=str)

    bar = None
    if progress:
        bar = tqdm(total=sum(job[5] for job in jobs), unit="step", dynamic_ncols=True)
    try:
        if workers > 1:
            ctx = multiprocessing.get_context("spawn")  # no forked numba / BLAS state
            with cf.ProcessPoolExecutor(workers, mp_context=ctx) as pool:
                futures = {pool.submit(_soak_job, (job, seed, chunk_steps)): job for job in jobs}
                for fut in cf.as_completed(futures):
                    finished(fut.result())
                    if bar is not None:
                        bar.update(futures[fut][5])
        else:
            for job in jobs:
                if bar is not None:
                    bar.set_description(f"{job[0]} / {job[1]}")
                finished(_soak_job((job, seed, chunk_steps), progress=bar))
    finally:
        if bar is not None:
            bar.close()
    return report()


def merged_runs(report: dict) -> list[dict]:
    """The report's runs with the chunks of one (setting, policy) run merged: steps, episodes,
    seconds and problems summed, the lowest start and the highest end RSS, ``chunks_done`` of
    ``chunks``; in the order of their first chunk."""
    merged: dict[tuple, dict] = {}
    for r in report["runs"]:
        key = (r["setting"], r["policy"])
        if key not in merged:
            merged[key] = {**r, "problem_kinds": dict(r.get("problem_kinds", {}))}
            merged[key]["chunks_done"] = 1
            merged[key].setdefault("chunks", 1)
            continue
        m = merged[key]
        if "skipped" in r or "skipped" in m:
            continue
        for field in ("steps", "episodes", "seconds", "problems"):
            m[field] += r[field]
        m["rss_start_mb"] = min(m["rss_start_mb"], r["rss_start_mb"])
        m["rss_end_mb"] = max(m["rss_end_mb"], r["rss_end_mb"])
        for kind, count in r["problem_kinds"].items():
            m["problem_kinds"][kind] = m["problem_kinds"].get(kind, 0) + count
        m["chunks_done"] += 1
    for m in merged.values():
        if "skipped" not in m:
            m["steps_per_s"] = m["steps"] / m["seconds"] if m["seconds"] > 0 else 0.0
    return list(merged.values())


def format_table(report: dict) -> str:
    """The summary table: one row per (setting, policy), its chunks merged (``merged_runs``);
    a column ``chunks`` (done / planned) where the soak was chunked."""
    runs = merged_runs(report)
    chunked = any(r.get("chunks", 1) > 1 for r in runs)
    head = ("setting", "env", "policy", "steps", "steps/s", "RSS start MB", "RSS end MB")
    head += ("chunks",) * chunked + ("problems",)
    rows = []
    for r in runs:
        if "skipped" in r:
            cells = (r["setting"], r["env"], r["policy"], "-", "-", "-", "-")
            rows.append(cells + ("-",) * chunked + ("skipped",))
            continue
        kinds = ", ".join(f"{k} x{v}" for k, v in r["problem_kinds"].items())
        cells = (
            r["setting"],
            r["env"],
            r["policy"],
            f"{r['steps']:,}",
            f"{r['steps_per_s']:,.0f}",
            f"{r['rss_start_mb']:.0f}",
            f"{r['rss_end_mb']:.0f}",
        )
        cells += (f"{r['chunks_done']}/{r['chunks']}",) * chunked
        rows.append(cells + (f"{r['problems']}" + (f" ({kinds})" if kinds else ""),))
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    lines = [" | ".join(str(x).ljust(w) for x, w in zip(head, widths))]
    lines.append("-+-".join("-" * w for w in widths))
    lines += [" | ".join(str(x).ljust(w) for x, w in zip(row, widths)) for row in rows]
    return "\n".join(lines)


def markdown_summary(reports) -> str:
    """The README's soak table from one or more reports: a row per setting (steps and episodes
    summed over its policies and chunks, problems, each policy's steps/s), then one line of
    totals: steps per env, problems, the range of peak RSS and the largest growth of the peak
    and of the current RSS within a run (a chunk is a run)."""
    runs = [r for rep in reports for r in rep["runs"] if "skipped" not in r]
    rows = ["| setting | env | steps (episodes) | problems | policies (steps/s) |"]
    rows.append("|---|---|---|---|---|")
    by_setting: dict[str, list[dict]] = {}
    for m in merged_runs({"runs": runs}):
        by_setting.setdefault(m["setting"], []).append(m)
    per_env: dict[str, int] = {}
    for setting, ms in by_setting.items():
        env_id = ms[0]["env"]
        steps = sum(m["steps"] for m in ms)
        per_env[env_id] = per_env.get(env_id, 0) + steps
        episodes = sum(m["episodes"] for m in ms)
        problems = sum(m["problems"] for m in ms)
        rates = ", ".join(f"{m['policy']} {m['steps_per_s']:,.0f}" for m in ms)
        rows.append(f"| {setting} | {env_id} | {steps:,} ({episodes:,}) | {problems} | {rates} |")
    if not runs:
        return "\n".join(rows)
    peaks = [x for r in runs for x in (r["rss_start_mb"], r["rss_end_mb"])]
    growth = max(r["rss_end_mb"] - r["rss_start_mb"] for r in runs)
    now = [
        r["rss_now_end_mb"] - r["rss_now_start_mb"]
        for r in runs
        if r.get("rss_now_end_mb") is not None and r.get("rss_now_start_mb") is not None
    ]
    totals = ", ".join(f"{e} {n:,}" for e, n in per_env.items())
    line = (
        f"Steps: {totals}. Problems: {sum(r['problems'] for r in runs)}. "
        f"Peak RSS {min(peaks):.0f}-{max(peaks):.0f} MB; largest growth within a run: "
        f"peak {growth:.1f} MB"
    )
    line += f", current {max(now):.1f} MB." if now else "."
    # "commit": the key of reports written before eval.provenance was shared
    commits = sorted({c for r in runs if (c := r.get("git_commit", r.get("commit")))})
    if commits:
        line += f" Commits: {', '.join(commits)}."
    return "\n".join(rows + ["", line])


def _split(values):
    out = []
    for v in values or ():
        out += [x for x in v.split(",") if x]
    return out or None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m eval.perf.soak", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--steps", type=int, default=DEFAULT_STEPS, help="steps per (setting, policy)")
    ap.add_argument(
        "--steps-per-env",
        type=int,
        help="steps per env, shared evenly over its (setting, policy) runs (overrides --steps)",
    )
    ap.add_argument("--workers", type=int, default=1, help="runs in parallel processes (default 1)")
    ap.add_argument("--envs", nargs="*", help="env ids (default: all)")
    ap.add_argument("--settings", nargs="*", help=f"setting names, of {', '.join(SETTINGS)}")
    ap.add_argument("--policies", nargs="*", help="policy names (default: all that apply)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="soak.json", help="JSON report (default soak.json)")
    ap.add_argument(
        "--resume",
        action="store_true",
        help="keep the finished runs of the report at --out and run only the others",
    )
    ap.add_argument(
        "--chunk-steps",
        type=int,
        help="split each run into chunks of this many steps, each saved on its own (with "
        "--resume a stopped soak loses only the chunks in flight)",
    )
    ap.add_argument(
        "--summary",
        nargs="+",
        metavar="REPORT",
        help="print the Markdown table of these JSON reports (as in the README) and exit",
    )
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.summary:
        try:
            reports = [json.loads(pathlib.Path(f).read_text()) for f in args.summary]
        except (OSError, json.JSONDecodeError) as err:
            ap.error(f"cannot read a report: {err}")
        print(markdown_summary(reports))
        return 0
    if args.steps < 1:
        ap.error("--steps must be positive")
    if args.steps_per_env is not None and args.steps_per_env < 1:
        ap.error("--steps-per-env must be positive")
    if args.workers < 1:
        ap.error("--workers must be positive")
    if args.chunk_steps is not None and args.chunk_steps < 1:
        ap.error("--chunk-steps must be positive")
    out = pathlib.Path(args.out)
    try:
        report = run_soak(
            args.steps,
            envs=_split(args.envs),
            settings=_split(args.settings),
            policies=_split(args.policies),
            seed=args.seed,
            progress=not args.no_progress,
            steps_per_env=args.steps_per_env,
            workers=args.workers,
            out=out,
            resume=args.resume,
            chunk_steps=args.chunk_steps,
        )
    except ValueError as err:
        ap.error(str(err))
    print(format_table(report))
    write_atomic(out, report, default=str)
    print(f"\n{report['problems']} problem(s); report written to {out}")
    for r in report["runs"]:
        for ex in r.get("problem_examples", []):
            print(f"- {r['setting']} / {r['policy']}: {ex['kind']} at {ex}")
    return 1 if report["problems"] else 0


if __name__ == "__main__":
    sys.exit(main())
