"""Speed of ``proximity_flight_v0``: ``python -m eval.perf.proximity [--seconds S]`` (one core).

``perf_proximity(seconds)`` returns rows (label, value): env-steps/s through the PettingZoo
parallel API with random actions (three lower vehicles, one upper, 6-DOF at 200 Hz with mutual
downwash, probes and locators included; the target is 1,000), then its parts: the fleet's
advance, the locator bank's predict + update for the three agents, and the same three updates
through ``SourceLocator`` (the NumPy path) on the env's grid and on a 121^2 grid. Each figure
is ``eval.perf.timing.rate``'s best of three runs of at least ``seconds``, after a warm-up call.
"""

from __future__ import annotations

import eval.perf.threads  # noqa: F401  (first: one thread before numpy loads)

# isort: split

import argparse
import platform
import sys

import numpy as np

from eval.perf.timing import rate
from marl_sampling.envs.proximity_flight import parallel_env
from marl_sampling.estimation.source_locator import SourceLocator


def perf_proximity(seconds: float) -> list[tuple[str, float]]:
    env = parallel_env(horizon=10**6)  # longer than any timed run (the trail grows with it)
    env.reset(seed=0)
    c = env.cfg
    space = env.action_space("quad_0")
    space.seed(0)
    actions = [{a: space.sample() for a in env.possible_agents} for _ in range(256)]
    ticks = iter(range(10**12))

    def step():
        if not env.agents:
            env.reset()
        act = actions[next(ticks) % 256]
        env.step({a: act[a] for a in env.agents})

    rows = [(f"proximity_flight_v0, N={c.n_vehicles}, K={c.n_upper}, random (env-steps/s)",
             rate(step, 1, seconds))]  # fmt: skip

    fleet = env.fleet
    cmd = np.zeros((fleet.n, 2))
    alt = env._altitudes
    rows.append(("  fleet.advance alone (calls/s)",
                 rate(lambda: fleet.advance(cmd, c.dt, altitude=alt), 1, seconds)))  # fmt: skip

    bank = env.locators
    K = c.n_upper
    s = fleet.state
    probes = bank.probe_positions(s[K:, :3], s[K:, 6:9])
    z = np.random.default_rng(0).normal(-0.3, 0.5, (bank.n, bank.n_probes))

    def bank_step():
        bank.predict()
        bank.update(probes, z)

    rows.append((f"  locator bank predict+update, {bank.n} x {c.grid_n}^2 (calls/s)",
                 rate(bank_step, 1, seconds)))  # fmt: skip
    t = bank.template
    for n in (c.grid_n, 121):
        grid = np.linspace(-c.grid_half_width, c.grid_half_width, n)
        locs = [SourceLocator(grid, grid, t.source_altitude, t.probe_offsets, t.sigma, t.jet,
                              t.process_noise) for _ in range(bank.n)]  # fmt: skip

        def numpy_step(locs=locs):
            for b, loc in enumerate(locs):
                loc.predict()
                loc.update(probes[b], z[b])

        rows.append((f"  SourceLocator predict+update, {bank.n} x {n}^2 (calls/s)",
                     rate(numpy_step, 1, seconds)))  # fmt: skip
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eval.perf.proximity", description=__doc__)
    parser.add_argument("--seconds", type=float, default=1.0, help="minimum time per timed run")
    args = parser.parse_args(argv)
    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"numpy {np.__version__}, one thread")  # fmt: skip
    for label, value in perf_proximity(args.seconds):
        print(f"proximity {label:62s} {value:12,.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
