"""Compile the numba kernels of envs ahead of their first use.

    marl-sampling warmup                          # every env the suites run
    marl-sampling warmup target_detection_v0 pitch_stand_v0

The first use of an env compiles its kernels (numba, cached on disk by
``marl_sampling/_numba_cache.py``; later runs load them). This plays, for each env, a short
episode (the record's ``short`` config) of each config the suites run it with and of its default
config, under every baseline that supports it (which calls kernels of its own), and steps two
copies of its batched form (``make_vec``), so that a later ``run``, ``record`` or training starts
without compiling. Each env is one compile group of the notice; a line per env gives the time
it took and how many kernels compiled (0 when the cache held them all).
"""

from __future__ import annotations

import marl_sampling  # noqa: F401  (first: the numerics mode, before numpy loads)

# isort: split

import argparse
import sys
import time

import numpy as np

import baselines
from eval.leaderboard.suites import all_scenarios
from eval.rollout import rollout
from marl_sampling import _numba_cache, registry


def configs(env_id: str) -> list[dict]:
    """The default config and those of the suites' scenarios on ``env_id`` (each once), each
    shortened by the env record's short episode."""

    found = [{}]
    try:
        scenarios = all_scenarios().values()
    except ModuleNotFoundError:  # the suites' seed checks need the eval extra (pydantic)
        scenarios = ()
    for sc in scenarios:
        if sc.env == env_id and dict(sc.config) not in found:
            found.append(dict(sc.config))
    short = registry.spec(env_id).short_config
    return [{**config, **short} for config in found]


def warm(env_id: str) -> tuple[int, int]:
    """Play ``env_id``'s warm-up episodes (module docstring); (episodes played, policies)."""

    names = baselines.supporting(env_id)
    episodes = 0
    for config in configs(env_id):
        env = marl_sampling.make(env_id, **config)
        for name in names:
            try:
                policy = baselines.make(name, env)
            except ValueError:  # a baseline that cannot run this config (its constructor says)
                continue
            rollout(env, policy, seed=0)
            episodes += 1
        env.close()
    vec = marl_sampling.make_vec(env_id, 2, **configs(env_id)[0])
    vec.reset(seed=0)
    vec.action_space.seed(0)
    for _ in range(3):
        vec.step(np.asarray(vec.action_space.sample()))
    vec.close()
    return episodes, len(names)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="marl-sampling warmup",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "envs",
        nargs="*",
        metavar="ENV",
        help="env ids (default: the newest version of each env, what the suites run)",
    )
    args = parser.parse_args(argv)
    envs = args.envs or registry.current_envs()
    unknown = [e for e in envs if e not in registry.registered_envs()]
    if unknown:
        print(
            f"error: unknown env {', '.join(unknown)}; known: "
            f"{', '.join(registry.registered_envs())}",
            file=sys.stderr,
        )
        return 2
    notice = _numba_cache.NOTICE_LISTENER
    for env_id in envs:
        before = notice.kernels if notice is not None else 0
        start = time.perf_counter()
        with _numba_cache.compile_label(env_id):
            episodes, policies = warm(env_id)
        took = time.perf_counter() - start
        compiled = "" if notice is None else f", {notice.kernels - before} kernels compiled"
        print(f"{env_id}: {episodes} episodes ({policies} policies) in {took:.1f} s{compiled}")
    print(f"numba cache: {_numba_cache.CACHE_DIR}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
