"""Speed of ``quadrotor_wind_v0``: ``python -m eval.perf_flight [--seconds S]`` (one core).

``perf_quadrotor_wind(seconds)`` gives env-steps/s for each task in rotor mode with the default
control and physics steps (0.02 s = 4 RK4 steps of 0.005 s), in each task's wind with Dryden
gusts, through the plain ``gymnasium.Env`` API: with uniform random actions (the vehicle crashes
within a few dozen steps, so resets are part of the figure) and with actions near hover (long
episodes: the physics and observation path alone). Each figure is the best of three timed runs
of at least ``seconds`` (``eval.perf.rate``), after a warm-up (numba compile excluded).
"""

from __future__ import annotations

import argparse
import platform
import sys

from eval.perf import rate  # pins the thread counts to one; numpy is imported after it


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
    import numpy as np

    from marl_sampling.envs.quadrotor_wind import TASKS, raw_env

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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eval.perf_flight", description=__doc__)
    parser.add_argument("--seconds", type=float, default=1.0, help="minimum time per timed run")
    args = parser.parse_args(argv)
    import numpy as np

    print(
        f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, one thread"
    )
    for label, value in perf_quadrotor_wind(args.seconds):
        print(f"{label:70s} {value:12,.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
