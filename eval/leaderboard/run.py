"""Run a scenario's episodes under a policy and write a versioned result file.

    python -m eval.leaderboard.run --scenario td-fig4-4 --policy physics_inspired --out runs/pi.json
        [--episodes K] [--seeds-file F] [--workers W] [--backend local|ray] [--address HOST:PORT]
        [--allow-code] [--sandbox] [--rerun-invalid] [--verify N] [--lock-timeout S]
    python -m eval.leaderboard.run --list

Episodes run in parallel on a local process pool (default; nothing to start) or as Ray tasks on
an existing cluster (``--backend ray --address ...``; ``pip install -e .[dist]``). The same seeds
give identical per-episode results on either backend: each episode is a pure function of
(scenario, policy, seed). The result file is rewritten atomically (temporary file and rename)
after every finished episode, so an interrupted run resumes and skips the seeds it has (an
episode stored without the env's primary metric, by an older runner, is run again).

Policies: a baseline name, ``policy:DIR`` (read defensively, see
``eval.leaderboard.policies``; a warning names the env config fields in which the config the
manifest records as its training config differs from the scenario's), or
``module:callable``, which IMPORTS AND RUNS ARBITRARY CODE and is refused unless
``--allow-code`` is given. ``--sandbox`` evaluates the policy (any kind) in a separate worker
process with limits on memory, CPU time and time per ``act`` (``eval.leaderboard.sandbox``): a
crash, a timeout or a bad action fails that episode with its category (``failure`` in the file: one
of ``eval.leaderboard.sandbox.CATEGORIES``) instead of the run, the detail appended to
``OUT.failures.log``. Inside bubblewrap, where it is installed, the worker is isolated (no network,
no files but the interpreter, the package and the submission); without it a warning says the
process sandbox is no boundary, and ``--require-isolation`` refuses to run. A sandboxed policy
directory plays up to ``SANDBOX_LANES`` episodes at once in one worker
(``run_sandboxed_episodes``: one round trip per step for all of them; the same episodes, bit for
bit, and the result file written when the group ends). ``--episodes`` is 1 to ``MAX_EPISODES``.

Resume trusts nothing: a result file at ``--out`` must pass
``eval.leaderboard.results.validate_result`` (schema, finite metrics, the scenario's config, the
run's seed set, no duplicate or foreign seeds); one that fails is refused (exit 2) with the reason,
or with ``--rerun-invalid`` discarded and run again. ``--verify N`` reruns the first N stored
episodes and refuses the file unless they come out identical (a forged metric within its range is
caught only this way). Episodes from another commit are kept and listed in ``other_commits``.

One runner per ``--out``: the runner holds ``OUT.lock`` (``filelock``) for the whole run; a
second one waits up to ``--lock-timeout`` seconds (default 0) and then refuses (exit 2).
Temporary files a killed runner left are removed when the next one takes the lock.

Result file (``schema_version`` 2)::

    {schema_version, scenario, env, config, policy, privileged, seeds,
     episodes: [{seed, steps, metrics: {...}, curves: {name: [...], "step": [...]},
                 git_commit, failure}],
     summary: {metric: mean over the episodes that did not fail}, failures, wall_time_s,
     hardware, versions, git_commit, other_commits}

Decision interval: a policy directory plays at the ``action_repeat`` it was trained at (its
manifest's; 1 where the manifest has none), the scenario's config otherwise unchanged; the
baselines and ``module:callable`` policies act at the scenario's (every step unless the
scenario's config sets ``action_repeat``). An episode's ``steps`` counts decisions; the metrics
are the task's, per env step where they are rates (``eval.metrics``).

Bad input (unknown scenario, policy, env option or seeds file; a policy whose spaces do not match
the env; a result file that fails validation) prints one line naming the problem and exits with
code 2, writing nothing.
"""

from __future__ import annotations

import marl_sampling  # noqa: F401  (first: the numerics mode, before numpy loads)

# isort: split

import argparse
import json
import math
import os
import pathlib
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np
from tqdm import tqdm

from eval.leaderboard.policies import (
    CODE_REFUSED,
    PolicyLoadError,
    config_differences,
    evaluation_config,
    is_code_spec,
    make_policy,
    policy_dir_of,
)
from eval.leaderboard.results import (
    SCHEMA_VERSION,
    SEED_MAX,
    ResultFileError,
    read_json,
    validate_result,
)
from eval.leaderboard.sandbox import (
    Limits,
    SandboxError,
    close_workers,
    isolation_mode,
    pool_process,
    sandboxed_policy,
)
from eval.leaderboard.stats import interval_estimates
from eval.leaderboard.suites import get_scenario, load_suite, read_seeds_file, suite_names
from eval.leaderboard.text import estimate_text
from eval.metrics import episode_metrics
from eval.metrics import primary as primary_metric
from eval.provenance import (
    git_commit,
    hardware,
    remove_stale_temporaries,
    versions,
    write_atomic,
)
from eval.rollout import rollout, rollout_lanes
from marl_sampling.registry import spec

__all__ = ["SCHEMA_VERSION", "git_commit", "hardware", "versions", "write_atomic", "run", "main"]
MAX_CURVE_POINTS = 300


def subsample(curve: np.ndarray) -> tuple[list, list]:
    """At most ``MAX_CURVE_POINTS`` (step, value) pairs, always keeping the last step."""
    n = len(curve)
    idx = np.unique(np.linspace(0, n - 1, min(n, MAX_CURVE_POINTS)).round().astype(int))
    return (idx + 1).tolist(), np.asarray(curve)[idx].round(6).tolist()


def failed_episode(seed: int, steps: int, reason: str, commit: str) -> dict:
    return {
        "seed": int(seed),
        "steps": int(steps),
        "metrics": {},
        "curves": {},
        "git_commit": commit,
        "failure": reason,
    }


def run_episode(
    scenario: dict, policy_spec: str, seed: int, allow_code: bool = False, sandbox=None
) -> dict:
    """One episode, as a plain dict (a pure function of its arguments; runs in a worker).
    ``sandbox``: ``eval.leaderboard.sandbox.Limits`` to run the policy in a limited child process
    (its failures become a failed episode), or None."""

    commit = scenario.get("git_commit", "unknown")
    config = evaluation_config(policy_spec, scenario["config"])  # a policy's own interval
    env = marl_sampling.make(scenario["env"], **config)
    if sandbox is None:
        policy = make_policy(policy_spec, env, allow_code=allow_code)
        ep = rollout(env, policy, seed)
    else:
        steps = []
        try:
            policy = sandboxed_policy(
                policy_spec, scenario["env"], scenario["config"], sandbox, allow_code, env
            )
            ep = rollout(env, policy, seed, callback=lambda _env, k: steps.append(k))
        except SandboxError as err:  # the category only: the detail may be the policy's words
            env.close()
            failed = failed_episode(seed, steps[-1] if steps else 0, err.category, commit)
            return {**failed, "failure_detail": err.detail}
    env.close()
    return episode_record(scenario, config, ep, commit)


SANDBOX_LANES = 8  # a sandboxed policy directory's episodes played at once by one worker
MIN_LANES = 4  # a worker's start (0.4 s CPU) is worth a pool process for this many episodes


def run_sandboxed_episodes(scenario: dict, policy_spec: str, seeds, allow_code, sandbox) -> list:
    """``run_episode`` of each of ``seeds`` in the sandbox ``sandbox``, as a list: a policy
    directory's episodes are played at once by one worker, in lockstep
    (``eval.rollout.rollout_lanes``: one round trip per step for all of them, each episode the
    same bit for bit); where that fails (``SandboxError``), each episode is played again alone,
    so that a failure is its own episode's. Other policies play one episode at a time (a
    ``module:callable`` or a baseline may share state between its copies)."""
    seeds = list(seeds)
    if len(seeds) == 1 or policy_dir_of(policy_spec) is None:
        return [run_episode(scenario, policy_spec, s, allow_code, sandbox) for s in seeds]
    commit = scenario.get("git_commit", "unknown")
    config = evaluation_config(policy_spec, scenario["config"])
    envs = [marl_sampling.make(scenario["env"], **config) for _ in seeds]
    try:
        policy = sandboxed_policy(policy_spec, scenario["env"], scenario["config"], sandbox,
                                  allow_code, envs[0], episodes=len(seeds))  # fmt: skip
        episodes = rollout_lanes(envs, policy, seeds)
    except SandboxError:
        episodes = None
    finally:
        for env in envs:
            env.close()
    if episodes is None:
        return [run_episode(scenario, policy_spec, s, allow_code, sandbox) for s in seeds]
    return [episode_record(scenario, config, ep, commit) for ep in episodes]


def episode_record(scenario: dict, config: dict, ep, commit: str) -> dict:
    """The stored dict of ``ep`` (an ``eval.rollout.Episode`` played under ``config``): its
    metrics and subsampled curves, or a failed episode where a metric is not finite."""
    seed = ep.seed
    metrics = episode_metrics(scenario["env"], ep, config)
    bad = sorted(k for k, v in metrics.items() if not math.isfinite(v))
    if bad:
        return failed_episode(seed, ep.steps, f"non-finite metrics {bad}", commit)
    curves = {}
    for key in spec(scenario["env"]).curves:
        if key in ep.curves:
            steps, values = subsample(ep.curves[key])
            if not all(math.isfinite(v) for v in values):
                continue  # strict JSON: a curve that leaves the reals is not stored
            curves[key] = values
            curves["step"] = steps
    return {
        "seed": int(seed),
        "steps": ep.steps,
        "metrics": metrics,
        "curves": curves,
        "git_commit": commit,
        "failure": None,
    }


def finite_mean(values) -> float:
    """The mean of finite ``values``, finite even where their sum overflows (then computed on
    the values divided by their largest magnitude, and scaled back)."""
    x = np.asarray(values, dtype=np.float64)
    with np.errstate(over="ignore"):
        mean = float(np.mean(x))
    if not math.isfinite(mean):
        scale = float(np.max(np.abs(x)))
        mean = scale * float(np.mean(x / scale))
    return mean


def summary_text(episodes: list) -> str:
    """Each metric's IQM over the episodes that did not fail, with its 95% interval, at 3
    significant digits (``eval.leaderboard.text.estimate_text``), one line each."""

    ok = [e for e in episodes if e.get("failure") is None]
    lines = []
    for key in sorted({k for e in ok for k in e["metrics"]}):
        est = interval_estimates([e["metrics"][key] for e in ok if key in e["metrics"]])
        text = estimate_text(est["iqm"], est["ci_low"], est["ci_high"])
        lines.append(f"  {key}: IQM {text} (95% CI)")
    return "\n".join(lines) or "  no episode finished"


def summarise(episodes: list) -> dict:
    ok = [e for e in episodes if e.get("failure") is None]
    keys = sorted({k for e in ok for k in e["metrics"]})
    return {k: finite_mean([e["metrics"][k] for e in ok if k in e["metrics"]]) for k in keys}


def load_existing(path: pathlib.Path, scenario, policy: str, seeds, rerun_invalid=False) -> list:
    """Episodes already in ``path`` for this run (resume), after ``validate_result``; an
    invalid file raises ``ResultFileError``, or with ``rerun_invalid`` is discarded."""
    if not path.exists() and not path.is_symlink():
        return []
    try:
        data = validate_result(read_json(path, "result file"), path, scenario, policy, seeds)
    except ResultFileError as err:
        if not rerun_invalid:
            raise ResultFileError(f"{err} (pass --rerun-invalid to discard it and rerun)") from None
        print(f"discarding {path}: {err}", file=sys.stderr)
        return []
    return list(data["episodes"])


def check_policy(scenario, policy_spec: str, allow_code=False, sandbox=None) -> bool:
    """Build env and policy once in this process (fails fast); returns the privileged flag.
    With ``sandbox``, the policy is only built in its sandbox (a load error is bad input): what
    goes wrong while it acts fails the episodes, not the run."""

    if sandbox is not None:
        try:  # the worker is kept for the episodes that this process plays
            policy = sandboxed_policy(
                policy_spec, scenario.env, scenario.config, sandbox, allow_code
            )
        except SandboxError as err:
            failure = PolicyLoadError(f"policy {policy_spec} failed in its sandbox: {err.category}")
            failure.detail = err.detail  # for the host's log, never a board
            raise failure from None
        return policy.privileged
    env = marl_sampling.make(scenario.env, **evaluation_config(policy_spec, scenario.config))
    obs, _ = env.reset(seed=0)
    policy = make_policy(policy_spec, env, allow_code=allow_code)
    policy.reset(0)
    actions = policy.act(obs)
    if hasattr(env, "possible_agents"):
        pairs = [(env.action_space(agent), a) for agent, a in actions.items()]
    else:
        pairs = [(env.action_space, actions)]
    for space, a in pairs:
        if space.shape != np.shape(a):
            raise ValueError(
                f"policy {policy_spec} gives actions of shape {np.shape(a)}, env "
                f"{scenario.env} needs {space.shape}"
            )
    env.close()
    return bool(getattr(policy, "privileged", False))


def config_mismatch(scenario, policy_spec: str) -> str:
    """A sentence naming the env config fields in which a policy directory's training config
    (its manifest's ``config``) differs from the scenario's, or ``""`` (also for a SPEC that is
    not a policy directory)."""

    diff = config_differences(policy_spec, scenario.env, scenario.config)
    if not diff:
        return ""
    trained = ", ".join(f"{k}={a!r}" for k, (a, _) in diff.items())
    target = ", ".join(f"{k}={b!r}" for k, (_, b) in diff.items())
    return (
        f"policy {policy_spec} was trained with {trained}; scenario {scenario.id} runs "
        f"{target} (fields {', '.join(diff)} differ)"
    )


MAX_EPISODES = 100_000


def run_seeds(scenario, episodes=None) -> list[int]:
    """The seeds a run plays: the scenario's, or ``episodes`` (1 to ``MAX_EPISODES``) of them,
    cycling with offsets of 1,000,003 per cycle, modulo 2**32
    (``eval.leaderboard.results.SEED_MAX``); ``ValueError`` if that repeats a seed."""

    seeds = list(scenario.seeds)
    if episodes is None:
        return seeds
    if isinstance(episodes, bool) or not isinstance(episodes, int):
        raise ValueError(f"--episodes must be an integer, got {episodes!r}")
    if not 1 <= episodes <= MAX_EPISODES:
        raise ValueError(f"--episodes must be 1 to {MAX_EPISODES}, got {episodes}")
    out = [
        (seeds[i % len(seeds)] + (i // len(seeds)) * 1_000_003) % (SEED_MAX + 1)
        for i in range(episodes)
    ]
    if len(set(out)) < len(out):
        raise ValueError(f"--episodes {episodes} repeats seeds of scenario {scenario.id}")
    return out


def run(
    scenario_id: str,
    policy_spec: str,
    out,
    episodes=None,
    seeds_file=None,
    workers=None,
    backend: str = "local",
    address=None,
    progress: bool = True,
    allow_code: bool = False,
    sandbox=None,
    rerun_invalid: bool = False,
    verify: int = 0,
    lock_timeout: float = 0.0,
    failure_log=None,
) -> dict:
    """Run (or resume) and return the result dict; see the module docstring.
    ``failure_log``: the file that the details of failed episodes are appended to (default
    ``OUT.failures.log``)."""
    from filelock import FileLock, Timeout

    if is_code_spec(policy_spec) and not allow_code:
        raise PolicyLoadError(CODE_REFUSED.format(spec=policy_spec))
    if backend not in ("local", "ray"):
        raise ValueError(f"--backend must be 'local' or 'ray', got {backend!r}")
    scenario = get_scenario(scenario_id)
    if seeds_file is not None:
        scenario = scenario.with_seeds(read_seeds_file(seeds_file, scenario_id))
    seeds = run_seeds(scenario, episodes)
    out = pathlib.Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(out) + ".lock", timeout=lock_timeout)
    try:
        lock.acquire()
    except Timeout:
        raise ValueError(
            f"another runner holds {out}.lock (waited {lock_timeout:g} s; --lock-timeout)"
        ) from None
    try:
        remove_stale_temporaries(out)
        log = pathlib.Path(failure_log or f"{out}.failures.log")
        return _run_locked(
            scenario,
            policy_spec,
            out,
            seeds,
            workers,
            backend,
            address,
            progress,
            allow_code,
            sandbox,
            rerun_invalid,
            verify,
            log,
        )
    finally:
        close_workers()
        lock.release()


def log_failure(log: pathlib.Path, scenario_id: str, policy: str, seed, detail: str) -> None:
    """Append one failure's detail (which may be the policy's own words) to the host's log."""

    log.parent.mkdir(parents=True, exist_ok=True)
    entry = {"time": time.time(), "scenario": scenario_id, "policy": policy, "seed": seed}
    with open(log, "a") as f:
        f.write(json.dumps({**entry, "detail": detail}) + "\n")


def _run_locked(
    scenario,
    policy_spec,
    out,
    seeds,
    workers,
    backend,
    address,
    progress,
    allow_code,
    sandbox,
    rerun_invalid,
    verify,
    log,
) -> dict:
    commit = git_commit()
    # episodes stored by a runner that did not compute today's primary metric are run again
    primary = primary_metric(scenario.env)
    done = [
        e
        for e in load_existing(out, scenario, policy_spec, seeds, rerun_invalid)
        if e["failure"] is not None or primary in e["metrics"]
    ]
    try:
        privileged = check_policy(scenario, policy_spec, allow_code, sandbox)
    except ValueError as err:
        if getattr(err, "detail", None):
            log_failure(log, scenario.id, policy_spec, None, err.detail)
        raise
    mismatch = config_mismatch(scenario, policy_spec)
    if mismatch:
        print(f"warning: {mismatch}", file=sys.stderr)
    payload = {"env": scenario.env, "config": scenario.config, "git_commit": commit}
    if verify:
        for stored in done[:verify]:
            again = run_episode(payload, policy_spec, stored["seed"], allow_code, sandbox)
            again.pop("failure_detail", None)
            keys = ("seed", "steps", "metrics", "curves", "failure")
            if any(again[k] != stored[k] for k in keys):
                raise ResultFileError(
                    f"{out}: episode of seed {stored['seed']} does not reproduce (stored "
                    f"{stored['metrics']}, rerun {again['metrics']})"
                )
    have = {e["seed"] for e in done}
    todo = [s for s in seeds if s not in have]
    result = {
        "schema_version": SCHEMA_VERSION,
        "scenario": scenario.id,
        "env": scenario.env,
        "config": scenario.config,
        "policy": policy_spec,
        "privileged": privileged,
        "seeds": seeds,
        "episodes": done,
        "summary": summarise(done),
        "failures": sum(e["failure"] is not None for e in done),
        "hardware": hardware(),
        "versions": versions(),
        "git_commit": commit,
        "other_commits": sorted({e["git_commit"] for e in done} - {commit}),
    }
    if result["other_commits"]:
        print(
            f"{out}: resuming episodes from other commits {result['other_commits']} at {commit}",
            file=sys.stderr,
        )
    start = time.perf_counter()

    bar = tqdm(
        total=len(seeds),
        initial=len(seeds) - len(todo),
        disable=not progress,
        desc=f"{scenario.id} / {policy_spec}",
        unit="ep",
    )
    order = {s: i for i, s in enumerate(seeds)}

    def finished(ep):
        detail = ep.pop("failure_detail", None)
        if detail is not None:
            log_failure(log, scenario.id, policy_spec, ep["seed"], detail)
        done.append(ep)
        done.sort(key=lambda e: order[e["seed"]])
        result["episodes"] = done
        result["summary"] = summarise(done)
        result["failures"] = sum(e["failure"] is not None for e in done)
        result["wall_time_s"] = round(time.perf_counter() - start, 3)
        write_atomic(out, result)
        bar.update(1)

    args = (payload, policy_spec, todo, allow_code, sandbox, finished)
    if backend == "ray":
        _run_ray(*args, address=address)
    else:
        _run_local(*args, workers=workers)
    bar.close()
    result["wall_time_s"] = round(time.perf_counter() - start, 3)
    if not todo:
        write_atomic(out, result)
    return result


def _run_local(payload, policy_spec, seeds, allow_code, sandbox, finished, workers=None):
    """Each of ``seeds``' episodes to ``finished``: in this process or on a pool of
    ``workers``; sandboxed, in groups of ``MIN_LANES`` to ``SANDBOX_LANES`` episodes per task
    (``run_sandboxed_episodes``; as many as there are, if fewer), one worker each, and without a
    pool for a single group (a submission's few episodes: one worker in all, the check's)."""
    if not seeds:
        return
    workers = workers or min(len(seeds), os.cpu_count() or 1)
    if sandbox is None:
        task, groups = run_episode, list(seeds)
    else:  # groups of SANDBOX_LANES at most and MIN_LANES at least, unless fewer are left
        count = max(
            math.ceil(len(seeds) / SANDBOX_LANES), min(workers, math.ceil(len(seeds) / MIN_LANES))
        )
        size = math.ceil(len(seeds) / count)
        task = run_sandboxed_episodes
        groups = [seeds[i : i + size] for i in range(0, len(seeds), size)]
        workers = min(workers, len(groups))  # one group: played here, by the check's worker

    def done(result):
        for ep in result if sandbox is not None else [result]:
            finished(ep)

    if workers == 1:
        for group in groups:
            done(task(payload, policy_spec, group, allow_code, sandbox))
        return

    close_workers()  # the check's worker: the pool's processes start their own
    pool = ProcessPoolExecutor(workers, initializer=pool_process, initargs=(os.getpid(),))
    with pool:
        futures = [
            pool.submit(task, payload, policy_spec, group, allow_code, sandbox) for group in groups
        ]
        for f in as_completed(futures):
            done(f.result())


def episode_alone(*args) -> dict:
    """``run_episode`` in a process that outlives the run (a Ray worker): its sandbox worker is
    closed after the episode."""

    try:
        return run_episode(*args)
    finally:
        close_workers()


def _run_ray(payload, policy_spec, seeds, allow_code, sandbox, finished, address=None):
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs Ray: pip install -e '.[dist]'") from None
    if not ray.is_initialized():
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    remote = ray.remote(episode_alone)
    pending = [remote.remote(payload, policy_spec, s, allow_code, sandbox) for s in seeds]
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        finished(ray.get(ready[0]))


def list_text() -> str:
    """The suites and their scenarios (``--list``)."""

    lines = []
    for name in suite_names():
        lines.append(f"suite {name}:")
        for sc in load_suite(name):
            lines.append(f"  {sc.id}  {sc.env}  {sc.episodes} seeds  {sc.config}")
    return "\n".join(lines)


def add_policy_arguments(parser, code: bool = True, sandbox_default: bool = False) -> None:
    """``--allow-code`` (with ``code``), ``--sandbox`` (``--no-sandbox`` where it is the
    default) and the sandbox's limits: shared by run, leaderboard and submit."""

    d = Limits()
    if code:
        parser.add_argument(
            "--allow-code",
            action="store_true",
            help="allow module:callable policies: this IMPORTS AND RUNS ARBITRARY CODE (the "
            "module and the callable) with your permissions; only for code you trust",
        )
    parser.add_argument(
        "--sandbox",
        action=argparse.BooleanOptionalAction,
        default=sandbox_default,
        help="evaluate the policy in a separate worker process with the limits below; its "
        "crashes, timeouts and bad actions fail its episodes, not the run (isolated inside "
        "bubblewrap where it is installed; otherwise not a security boundary)",
    )
    parser.add_argument(
        "--require-isolation",
        action="store_true",
        help="refuse to run unless the sandbox is bubblewrap (no network, no files but the "
        "interpreter, the package and the submission, its own PID namespace)",
    )
    parser.add_argument("--memory-mb", type=int, default=d.memory_mb, help="sandbox memory")
    parser.add_argument("--cpu-s", type=int, default=d.cpu_s, help="sandbox CPU s per episode")
    parser.add_argument("--act-s", type=float, default=d.act_s, help="sandbox seconds per act")
    parser.add_argument(
        "--startup-s", type=float, default=d.startup_s, help="sandbox seconds to build the policy"
    )


def sandbox_limits(args):
    """The ``Limits`` of parsed ``add_policy_arguments`` options, or None without --sandbox."""

    if not args.sandbox:
        if args.require_isolation:
            raise ValueError("--require-isolation needs the sandbox (drop --no-sandbox)")
        return None
    isolation = "bwrap" if args.require_isolation else "auto"
    limits = Limits(args.memory_mb, args.cpu_s, args.startup_s, args.act_s, isolation)
    isolation_mode(limits)  # refuses, or warns that the process sandbox is no boundary, now
    return limits


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m eval.leaderboard.run",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--list", action="store_true", help="list the suites and scenarios")
    parser.add_argument("--scenario", help="scenario id (see --list)")
    parser.add_argument("--policy", help="baseline name, policy:PATH or module:callable")
    parser.add_argument("--out", help="result file (JSON); resumed if it exists")
    parser.add_argument(
        "--episodes", type=int, default=None, help="episodes (default: the suite's)"
    )
    parser.add_argument(
        "--seeds-file", default=None, help="JSON list of seeds (private test seeds)"
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="local processes (default: cores)"
    )
    parser.add_argument("--backend", default="local", choices=("local", "ray"))
    parser.add_argument("--address", default=None, help="Ray cluster address HOST:PORT")
    add_policy_arguments(parser)
    parser.add_argument(
        "--rerun-invalid", action="store_true", help="discard an invalid result file and rerun"
    )
    parser.add_argument(
        "--verify", type=int, default=0, help="rerun N stored episodes, refuse unless identical"
    )
    parser.add_argument(
        "--lock-timeout", type=float, default=0.0, help="seconds to wait for --out's lock"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.list:
        print(list_text())
        return 0
    missing = [f"--{k}" for k in ("scenario", "policy", "out") if getattr(args, k) is None]
    if missing:
        print(f"error: {', '.join(missing)} required (or --list)", file=sys.stderr)
        return 2
    try:
        result = run(
            args.scenario,
            args.policy,
            args.out,
            args.episodes,
            args.seeds_file,
            args.workers,
            args.backend,
            args.address,
            progress=not args.quiet,
            allow_code=args.allow_code,
            sandbox=sandbox_limits(args),
            rerun_invalid=args.rerun_invalid,
            verify=args.verify,
            lock_timeout=args.lock_timeout,
        )
    except ValueError as err:  # includes PolicyLoadError and ResultFileError
        print(f"error: {err}", file=sys.stderr)
        return 2
    failed = f" ({result['failures']} failed)" if result["failures"] else ""
    n = len(result["episodes"])
    print(f"{args.scenario} / {args.policy}: {n} episode{'s' * (n != 1)}{failed}")
    print(summary_text(result["episodes"]))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
