"""Speed of ``quadrotor_wind_v0``: ``python -m eval.perf.flight [--seconds S]`` (one core).

``perf_quadrotor_wind(seconds)`` gives env-steps/s for each task in rotor mode with the default
control and physics steps (0.02 s = 4 RK4 steps of 0.005 s), in each task's wind with Dryden
gusts, through the plain ``gymnasium.Env`` API: with uniform random actions (the vehicle crashes
within a few dozen steps, so resets are part of the figure) and with actions near hover (long
episodes: the physics and observation path alone). Each figure is the best of three timed runs
of at least ``seconds`` (``eval.perf.timing.rate``), after a warm-up (numba compile excluded).

``perf_vector(seconds)`` (``--vector``) gives env-steps/s of the Gymnasium vector env
(``quadrotor_wind_v0``'s ``vector_env``, hover, rotor mode, NEXT_STEP autoreset) at B = 1, 16,
64, 256, 1024 copies, next to the single env in the same run, all with near-hover actions: one
``step`` of the vector env is B env-steps. ``--vector-only`` skips the per-task figures;
``--threaded`` adds the same figures for ``vector_env(threaded=True)`` (numba ``prange`` over the
copies, on ``NUMBA_NUM_THREADS`` threads: one unless the variable is set, e.g.
``NUMBA_NUM_THREADS=2 python -m eval.perf.flight --vector-only --threaded``).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

from eval.perf.timing import rate, record  # pins the thread counts to one (before numpy)

# isort: split

import numba
import numpy as np

from marl_sampling.envs.quadrotor_wind import TASKS, raw_env, vector_env


def _stepper(env, actions):
    """A call that takes one env step (resetting at the end of an episode)."""
    ticks = iter(range(10**12))
    n = len(actions)

    def step():
        _, _, terminated, truncated, _ = env.step(actions[next(ticks) % n])
        if terminated or truncated:
            env.reset()

    return step


def perf_quadrotor_wind(seconds: float) -> list[tuple[str, float]]:
    rows = []
    for task in TASKS:
        env = raw_env(task=task, action_mode="rotor")
        env.reset(seed=0)
        env.action_space.seed(0)
        random = np.array([env.action_space.sample() for _ in range(1024)])
        p = env.cfg.quadrotor
        hover = 2.0 * (p.hover_force - p.force_min) / (p.force_max - p.force_min) - 1.0
        rng = np.random.default_rng(0)
        near = (hover + rng.uniform(-0.01, 0.01, (1024, 4))).astype(np.float32)
        for label, actions in (("random actions", random), ("near-hover actions", near)):
            env.reset(seed=0)
            rows.append(
                (
                    f"quadrotor_wind_v0 {task}, rotor, {label} (env-steps/s)",
                    rate(_stepper(env, actions), 1, seconds),
                )
            )
    return rows


def perf_vector(
    seconds: float, sizes=(1, 16, 64, 256, 1024), threaded: bool = False
) -> list[tuple[str, float]]:
    env = raw_env(task="hover", action_mode="rotor")
    p = env.cfg.quadrotor
    hover = 2.0 * (p.hover_force - p.force_min) / (p.force_max - p.force_min) - 1.0
    rng = np.random.default_rng(0)
    near = (hover + rng.uniform(-0.01, 0.01, (1024, 4))).astype(np.float32)
    env.reset(seed=0)
    rows = [
        ("quadrotor_wind_v0 hover, single env (env-steps/s)", rate(_stepper(env, near), 1, seconds))
    ]
    kinds = [(False, "")]
    if threaded:
        kinds.append((True, f", threaded ({numba.get_num_threads()} threads)"))
    for n, (threads, tag) in ((n, k) for k in kinds for n in sizes):
        venv = vector_env(n, task="hover", action_mode="rotor", threaded=threads)
        venv.reset(seed=0)
        actions = np.stack([np.roll(near, i, axis=0)[:n] for i in range(16)])
        ticks = iter(range(10**12))

        def step(venv=venv, actions=actions, ticks=ticks):
            venv.step(actions[next(ticks) % 16])

        clock = time.perf_counter if threads else time.process_time  # threads: wall time
        rows.append(
            (
                f"quadrotor_wind_v0 hover, vector env B = {n}{tag} (env-steps/s)",
                rate(step, n, seconds, clock),
            )
        )
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eval.perf.flight", description=__doc__)
    parser.add_argument("--seconds", type=float, default=1.0, help="minimum time per timed run")
    parser.add_argument("--vector", action="store_true", help="also the vector env at B = 1..1024")
    parser.add_argument("--vector-only", action="store_true", help="only the vector env figures")
    parser.add_argument("--threaded", action="store_true", help="vector figures with prange too")
    parser.add_argument(
        "--record",
        metavar="FILE",
        default=None,
        help="also write the figures to the JSON speed record FILE as benchmark "
        "quadrotor_wind_v0 (eval.perf.timing.record)",
    )
    args = parser.parse_args(argv)

    print(
        f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, one thread (numba: NUMBA_NUM_THREADS = "
        f"{os.environ['NUMBA_NUM_THREADS']})"
    )
    rows = [] if args.vector_only else perf_quadrotor_wind(args.seconds)
    if args.vector or args.vector_only:
        rows += perf_vector(args.seconds, threaded=args.threaded)
    for label, value in rows:
        print(f"{label:80s} {value:12,.1f}")
    if args.record:
        flags = [f"--seconds {args.seconds:g}"] + [
            f"--{flag.replace('_', '-')}"
            for flag in ("vector", "vector_only", "threaded")
            if getattr(args, flag)
        ]
        command = " ".join(["python -m eval.perf.flight", *flags])
        record(args.record, "quadrotor_wind_v0", rows, args.seconds, command)
    return 0


if __name__ == "__main__":
    sys.exit(main())
