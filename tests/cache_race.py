"""First use on an empty numba cache by several processes at once: none may fail.

Each round starts ``processes`` interpreters together on one fresh cache folder
(``NUMBA_CACHE_DIR``); each makes every env named and steps a short episode of it (its
registry record's ``short`` config, random actions), which compiles its kernels and writes them
to the shared cache while the others do the same. A round passes when every process exits 0.

    python -m tests.cache_race --processes 4 --rounds 5           # every registered env
    python -m tests.cache_race --envs pitch_stand_v0 --rounds 2

``tests/core/test_cache_race.py`` runs a small round of it; the whole race is this script's.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

CHILD = """
import sys
import numpy as np
import marl_sampling
from marl_sampling.registry import spec

for env_id in sys.argv[1:]:
    env = marl_sampling.make(env_id, **spec(env_id).short_config)
    rng = np.random.default_rng(0)
    if hasattr(env, "possible_agents"):
        env.reset(seed=0)
        for _ in range(5):
            if not env.agents:
                break
            env.step({a: rng.uniform(-1, 1, env.action_space(a).shape) for a in env.agents})
    else:
        env.reset(seed=0)
        for _ in range(5):
            env.step(rng.uniform(-1, 1, env.action_space.shape))
    env.close()
print("ok")
"""


def run_round(env_ids: list[str], processes: int, cache: pathlib.Path) -> list[tuple[int, str]]:
    """Start ``processes`` children together on ``cache``; their (exit code, stderr tail)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "MARL_SAMPLING_QUIET": "1"}
    children = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD, *env_ids],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(processes)
    ]
    results = []
    for child in children:
        out, err = child.communicate(timeout=1800)
        ok = child.returncode == 0 and out.strip().endswith("ok")
        results.append((0 if ok else child.returncode or 1, err[-2000:]))
    return results


def main(argv=None) -> int:
    from marl_sampling.registry import registered_envs

    parser = argparse.ArgumentParser(prog="python -m tests.cache_race", description=__doc__)
    parser.add_argument("--envs", nargs="*", default=None, help="env ids (default: every one)")
    parser.add_argument("--processes", type=int, default=4)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args(argv)
    env_ids = args.envs or list(registered_envs())
    failures = 0
    for r in range(args.rounds):
        with tempfile.TemporaryDirectory(prefix="numba-race-") as cache:
            start = time.perf_counter()
            results = run_round(env_ids, args.processes, pathlib.Path(cache))
            bad = [(code, err) for code, err in results if code != 0]
            failures += len(bad)
            print(
                f"round {r + 1}/{args.rounds}: {args.processes - len(bad)}/{args.processes} ok "
                f"in {time.perf_counter() - start:.0f} s",
                flush=True,
            )
            for code, err in bad:
                print(f"  exit {code}:\n{err}", flush=True)
    print(f"{failures} failed of {args.rounds * args.processes} processes")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
