"""Speed benchmarks: ``python -m eval.perf NAME [NAME ...]`` prints figures (one core).

Names: ``dynamics`` (vehicle-RK4-steps/s of the numba kernel and its NumPy twin for N = 1, 10,
100 in Dryden gusts; fleet env-steps/s for N = 10 in both modes); ``target_detection``
(env-steps/s through the PettingZoo parallel API with random actions, kinematic and quadrotor
mode; the numba ADI step against a ``scipy.linalg.solve_banded`` version of the same scheme);
``gp_coverage`` (one ``GPMap`` step against a full NumPy/SciPy recompute at the largest window
of the default scenario, and env-steps/s; the end-of-episode space-time error of the soak's
largest window, ``windowed_errors`` against per-slice recomputes); ``proximity``
(``proximity_flight_v0`` with three lower vehicles and one upper one, estimators included);
``vector`` (the batched envs of ``marl_sampling.make_vec`` against the single envs,
``eval.perf.vector``); ``train`` (only when named: each trainer's agent-steps/s on
``target_detection_v0`` with N = 10, collection and updates apart, ``eval.perf.train``);
``vmas`` (only when named: decisions/s of the benchmark's MAPPO cell against BenchMARL's MAPPO
on VMAS navigation under the same ExperimentConfig, ``eval.perf.vmas``); ``sandbox`` (only when
named: seconds per episode of ``eval.leaderboard.run`` with and without the sandbox on
``td-smoke``, wall time, ``eval.perf.sandbox``).
Run from a checkout: the NumPy twins live in ``tests/twins``. Each figure is the best of three
timed runs of at least ``--seconds`` of this process's CPU time each (``rate``; wall time for the
figures on several threads), after a warm-up call (numba compile excluded); ratios are from one
run.

``--record FILE`` also writes the figures as JSON (``record``): each figure measured replaces
the one of the same benchmark and label (with the commit, hardware, versions and the command),
the others stay. The README's Speed table is drawn from ``docs/speed.json`` that way
(``marl-sampling readme-tables``).
"""

from __future__ import annotations

import eval.perf.threads  # noqa: F401  (first: one thread before numpy loads)

# isort: split

import argparse
import platform
import sys

import numpy as np

import marl_sampling
from eval.perf import proximity, vector, vmas
from eval.perf import sandbox as sandbox_speed
from eval.perf import train as train_speed
from eval.perf.adi import perf_adi
from eval.perf.gp import perf_gpmap, perf_sliding, perf_windowed
from eval.perf.timing import rate, record
from marl_sampling.dynamics.quadrotor import QuadrotorParams, hover_state, rk4_step
from marl_sampling.envs.gp_coverage import GPCoverageConfig
from marl_sampling.fleet import Fleet, FleetConfig
from marl_sampling.wind.turbulence import DrydenGusts
from marl_sampling.wind.uniform import UniformWind


def perf_dynamics(seconds: float) -> list[tuple[str, float]]:
    from tests.twins import quadrotor as twin
    from tests.twins import turbulence as twin_wind

    params = QuadrotorParams()
    gusts = DrydenGusts()

    def twin_gusts(points, t):
        return twin_wind.dryden_velocity(points, t)

    rows = []
    rng = np.random.default_rng(0)
    for n in (1, 10, 100):
        state = np.tile(hover_state((0.0, 0.0, 1.0)), (n, 1))
        state[:, 3:6] = rng.normal(scale=0.5, size=(n, 3))
        forces = np.full((n, 4), params.hover_force)
        fast = rate(lambda s=state, f=forces: rk4_step(s, f, gusts, 0.3, 0.005, params), n, seconds)
        slow = rate(
            lambda s=state, f=forces: twin.rk4(s, f, twin_gusts, 0.3, 0.005, params), n, seconds
        )
        rows.append((f"rk4_step numba, N={n:3d} (vehicle-RK4-steps/s)", fast))
        rows.append((f"rk4 NumPy twin, N={n:3d} (vehicle-RK4-steps/s)", slow))
        rows.append((f"ratio numba / NumPy, N={n:3d}", fast / slow))
    for mode in ("kinematic", "quadrotor"):
        cfg = FleetConfig(n_vehicles=10, dynamics=mode, wind=UniformWind(2.0, 0.3) + gusts)
        fleet = Fleet(cfg)
        fleet.reset(rng.uniform(-5, 5, (10, 2)))
        cmds = rng.uniform(-0.3, 0.3, (10, 2))
        rows.append(
            (
                f"fleet {mode}, N=10, dt=0.03 s (env-steps/s)",
                rate(lambda f=fleet, c=cmds: f.advance(c, 0.03), 1, seconds),
            )
        )
    return rows


def perf_target_detection(seconds: float) -> list[tuple[str, float]]:
    rows = []
    for label, cfg in (
        ("kinematic", {}),
        ("quadrotor", {"dynamics": "quadrotor", "wind": UniformWind(2.0, 0.3) + DrydenGusts()}),
    ):
        env = marl_sampling.make("target_detection_v0", horizon=10**9, **cfg)
        env.reset(seed=0)
        space = env.action_space(env.agents[0])
        space.seed(0)
        actions = [{a: space.sample() for a in env.agents} for _ in range(256)]
        ticks = iter(range(10**12))
        rows.append(
            (
                f"target_detection_v0 {label}, N=10, n=50, random actions (env-steps/s)",
                rate(lambda e=env, a=actions, c=ticks: e.step(a[next(c) % 256]), 1, seconds),
            )
        )
    return rows + perf_adi(seconds)


def perf_gp_coverage(seconds: float) -> list[tuple[str, float]]:
    defaults = GPCoverageConfig()
    env = marl_sampling.make("gp_coverage_v0", horizon=8000)  # 2000 h, past any timed run
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [{a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents} for _ in range(64)]
    for k in range(200):  # fill the map's window (the largest the default scenario reaches)
        env.step(actions[k % 64])
    ticks = iter(range(10**12))
    steps = rate(lambda c=ticks: env.step(actions[next(c) % 64]), 1, seconds)
    at_env = perf_gpmap(seconds, defaults.grid_n, defaults.correlation_threshold)
    return (
        at_env
        + perf_gpmap(seconds)
        + [(f"gp_coverage_v0 default, window {len(env._map)} measurements (env-steps/s)", steps)]
        + perf_windowed(seconds)
        + perf_sliding(seconds)
    )


def perf_proximity(seconds: float) -> list[tuple[str, float]]:
    return proximity.perf_proximity(seconds)


def perf_vector(seconds: float) -> list[tuple[str, float]]:
    return vector.perf_vector(seconds)


def perf_train(seconds: float) -> list[tuple[str, float]]:
    return train_speed.perf_train(seconds)


def perf_vmas(seconds: float) -> list[tuple[str, float]]:
    return vmas.perf_vmas()


def perf_sandbox(seconds: float) -> list[tuple[str, float]]:
    return sandbox_speed.perf_sandbox(seconds)


BENCHMARKS = {
    "train": perf_train,
    "vmas": perf_vmas,
    "sandbox": perf_sandbox,
    "vector": perf_vector,
    "proximity": perf_proximity,
    "dynamics": perf_dynamics,
    "target_detection": perf_target_detection,
    "gp_coverage": perf_gp_coverage,
}


OPT_IN = {"train", "vmas", "sandbox"}  # minutes, torch or worker processes: only when named


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eval.perf", description=__doc__)
    parser.add_argument(
        "names",
        nargs="*",
        help=f"benchmarks (default all of {sorted(set(BENCHMARKS) - OPT_IN)}; {sorted(OPT_IN)} "
        "only when named)",
    )
    parser.add_argument("--seconds", type=float, default=1.0, help="minimum time per timed run")
    parser.add_argument(
        "--record",
        metavar="FILE",
        default=None,
        help="also write the figures to the JSON speed record FILE (each figure replaces the one "
        "of the same benchmark and label; the README's Speed table comes from docs/speed.json)",
    )
    args = parser.parse_args(argv)
    names = args.names or sorted(set(BENCHMARKS) - OPT_IN)
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        print(
            f"error: unknown benchmark(s) {unknown}; known: {sorted(BENCHMARKS)}", file=sys.stderr
        )
        return 2
    print(
        f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, one thread"
    )
    for name in names:
        rows = BENCHMARKS[name](args.seconds)
        for label, value in rows:
            print(f"{name:10s} {label:55s} {value:12,.1f}")
        if args.record:
            command = " ".join(["python -m eval.perf", name, f"--seconds {args.seconds:g}"])
            record(args.record, name, rows, args.seconds, command)
    return 0


if __name__ == "__main__":
    sys.exit(main())
