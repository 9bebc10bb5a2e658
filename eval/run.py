"""Run a scenario's episodes under a policy and write a versioned result file.

    python -m eval.run --scenario td-fig4-4 --policy physics_inspired --out runs/pi.json
        [--episodes K] [--seeds-file F] [--workers W] [--backend local|ray] [--address HOST:PORT]

Episodes run in parallel on a local process pool (default; nothing to start) or as Ray tasks on
an existing cluster (``--backend ray --address ...``; ``pip install -e .[dist]``). The same seeds
give identical per-episode results on either backend: each episode is a pure function of
(scenario, policy, seed). The result file is rewritten atomically (temporary file and rename)
after every finished episode, so an interrupted run resumes and skips the seeds it has (an
episode stored without the env's primary metric, by an older runner, is run again).

Result file (``schema_version`` 1)::

    {schema_version, scenario, env, config, policy, privileged,
     episodes: [{seed, steps, metrics: {...}, curves: {name: [...], "step": [...]}}],
     summary: {metric: mean}, wall_time_s, hardware, versions, git_commit}

Bad input (unknown scenario, policy, env option or seeds file; a policy whose spaces do not match
the env; a result file from another schema version) prints one line naming the problem and
exits with code 2, writing nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

SCHEMA_VERSION = 1
MAX_CURVE_POINTS = 300


def subsample(curve: np.ndarray) -> tuple[list, list]:
    """At most ``MAX_CURVE_POINTS`` (step, value) pairs, always keeping the last step."""
    n = len(curve)
    idx = np.unique(np.linspace(0, n - 1, min(n, MAX_CURVE_POINTS)).round().astype(int))
    return (idx + 1).tolist(), np.asarray(curve)[idx].round(6).tolist()


def run_episode(scenario: dict, policy_spec: str, seed: int) -> dict:
    """One episode, as a plain dict (a pure function of its arguments; runs in a worker)."""
    import marl_sampling
    from eval.metrics import CURVES, episode_metrics
    from eval.policies import make_policy
    from eval.rollout import rollout

    env = marl_sampling.make(scenario["env"], **scenario["config"])
    policy = make_policy(policy_spec, env)
    ep = rollout(env, policy, seed)
    env.close()
    curves = {}
    for key in CURVES.get(scenario["env"], ()):
        if key in ep.curves:
            steps, values = subsample(ep.curves[key])
            curves[key] = values
            curves["step"] = steps
    return {
        "seed": int(seed),
        "steps": ep.steps,
        "metrics": episode_metrics(scenario["env"], ep),
        "curves": curves,
    }


def git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            cwd=pathlib.Path(__file__).resolve().parent,
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def hardware() -> str:
    """CPU model and core count (from /proc/cpuinfo where there is one)."""
    model = platform.processor() or platform.machine()
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores"


def versions() -> dict:
    import gymnasium
    import numba
    import pettingzoo

    import marl_sampling

    return {
        "marl_sampling": marl_sampling.__version__,
        "numpy": np.__version__,
        "numba": numba.__version__,
        "gymnasium": gymnasium.__version__,
        "pettingzoo": pettingzoo.__version__,
        "python": platform.python_version(),
    }


def write_atomic(path: pathlib.Path, data: dict, default=None) -> None:
    """``data`` as JSON at ``path``, through a temporary file and a rename (never half-written);
    ``default`` as in ``json.dump``."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, indent=1, default=default)
    os.replace(tmp, path)


def summarise(episodes: list) -> dict:
    keys = sorted({k for e in episodes for k in e["metrics"]})
    return {
        k: float(np.mean([e["metrics"][k] for e in episodes if k in e["metrics"]])) for k in keys
    }


def load_existing(path: pathlib.Path, scenario_id: str, policy: str) -> list:
    """Episodes already in ``path`` for this scenario and policy (resume)."""
    if not path.exists():
        return []
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path} is not a result file ({err})") from None
    if data.get("schema_version") != SCHEMA_VERSION:
        raise ValueError(
            f"{path} has schema version {data.get('schema_version')}, this runner "
            f"writes {SCHEMA_VERSION}"
        )
    if data.get("scenario") != scenario_id or data.get("policy") != policy:
        raise ValueError(
            f"{path} holds {data.get('scenario')} / {data.get('policy')}, not "
            f"{scenario_id} / {policy}"
        )
    return list(data.get("episodes", []))


def check_policy(scenario, policy_spec: str) -> bool:
    """Build env and policy once in this process (fails fast); returns the privileged flag."""
    import marl_sampling
    from eval.policies import make_policy

    env = marl_sampling.make(scenario.env, **scenario.config)
    policy = make_policy(policy_spec, env)
    obs, _ = env.reset(seed=0)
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
) -> dict:
    """Run (or resume) and return the result dict; see the module docstring."""
    from eval.suites import get_scenario, read_seeds_file

    scenario = get_scenario(scenario_id)
    if seeds_file is not None:
        scenario = scenario.with_seeds(read_seeds_file(seeds_file, scenario_id))
    seeds = list(scenario.seeds)
    if episodes is not None:
        if episodes < 1:
            raise ValueError(f"--episodes must be positive, got {episodes}")
        seeds = [seeds[i % len(seeds)] + (i // len(seeds)) * 1_000_003 for i in range(episodes)]
    out = pathlib.Path(out)
    from eval.metrics import PRIMARY

    # episodes stored by a runner that did not compute today's primary metric are run again
    primary = PRIMARY.get(scenario.env)
    done = [
        e for e in load_existing(out, scenario_id, policy_spec) if primary in e.get("metrics", {})
    ]
    have = {e["seed"] for e in done}
    todo = [s for s in seeds if s not in have]
    privileged = check_policy(scenario, policy_spec)
    payload = {"env": scenario.env, "config": scenario.config}
    result = {
        "schema_version": SCHEMA_VERSION,
        "scenario": scenario_id,
        "env": scenario.env,
        "config": scenario.config,
        "policy": policy_spec,
        "privileged": privileged,
        "episodes": done,
        "summary": summarise(done) if done else {},
        "hardware": f"{platform.machine()}, {os.cpu_count()} cores",
        "versions": versions(),
        "git_commit": git_commit(),
    }
    start = time.perf_counter()
    from tqdm import tqdm

    bar = tqdm(
        total=len(seeds),
        initial=len(seeds) - len(todo),
        disable=not progress,
        desc=f"{scenario_id} / {policy_spec}",
        unit="ep",
    )

    def finished(ep):
        done.append(ep)
        done.sort(key=lambda e: seeds.index(e["seed"]) if e["seed"] in seeds else 1 << 30)
        result["episodes"] = done
        result["summary"] = summarise(done)
        result["wall_time_s"] = round(time.perf_counter() - start, 3)
        write_atomic(out, result)
        bar.update(1)

    if backend == "ray":
        _run_ray(payload, policy_spec, todo, address, finished)
    elif backend == "local":
        _run_local(payload, policy_spec, todo, workers, finished)
    else:
        raise ValueError(f"--backend must be 'local' or 'ray', got {backend!r}")
    bar.close()
    result["wall_time_s"] = round(time.perf_counter() - start, 3)
    if not todo:
        write_atomic(out, result)
    return result


def _run_local(payload, policy_spec, seeds, workers, finished):
    if not seeds:
        return
    workers = workers or min(len(seeds), os.cpu_count() or 1)
    if workers == 1:
        for s in seeds:
            finished(run_episode(payload, policy_spec, s))
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_episode, payload, policy_spec, s) for s in seeds]
        for f in as_completed(futures):
            finished(f.result())


def _run_ray(payload, policy_spec, seeds, address, finished):
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs Ray: pip install -e '.[dist]'") from None
    if not ray.is_initialized():
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    remote = ray.remote(run_episode)
    pending = [remote.remote(payload, policy_spec, s) for s in seeds]
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        finished(ray.get(ready[0]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m eval.run",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--scenario", required=True, help="scenario id (see eval/suites/*.toml)")
    parser.add_argument(
        "--policy", required=True, help="baseline name, ppo:PATH or module:callable"
    )
    parser.add_argument("--out", required=True, help="result file (JSON); resumed if it exists")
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
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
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
        )
    except ValueError as err:  # includes PolicyLoadError
        print(f"error: {err}", file=sys.stderr)
        return 2
    summary = ", ".join(f"{k} = {v:.4g}" for k, v in result["summary"].items())
    print(f"{args.scenario} / {args.policy}: {len(result['episodes'])} episodes: {summary}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
