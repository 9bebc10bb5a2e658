"""``make demo``: the smoke leaderboard, then the flight demos, with their figures.

1. ``python -m eval.leaderboard --suite smoke`` with every baseline and every shipped learned
   policy (``policies/*/manifest.json``, ``eval.leaderboard.policies.shipped_policies_dir``),
   printing the table; files in ``out/leaderboard``.
2. The waypoint-holding experiment of Fig. 3.4, and a fleet of ten 6-DOF quadrotors, each flown
   by the feedback-linearization controller, nine circling in a rotating ring at 2 m and one
   sweeping across it at 3 m, in a 3 m/s wind with Dryden gusts and each other's downwash.
3. fig2_1, fig2_2 and fig3_4 in ``out/figures``.
"""

from __future__ import annotations

import marl_sampling  # noqa: F401  (first: the numerics mode, before numpy loads)

# isort: split

import argparse
import pathlib
import sys
import time

import numpy as np

import baselines
from eval.leaderboard.board import build, markdown
from eval.leaderboard.policies import shipped_policies_dir
from eval.reproduce.experiments.flight import waypoint_hold_in_wind
from eval.reproduce.figures import get
from marl_sampling.fleet import Fleet, FleetConfig
from marl_sampling.wind.turbulence import DrydenGusts
from marl_sampling.wind.uniform import UniformWind


def fleet_ring(seconds: float = 30.0, dt: float = 0.05) -> dict:
    """Nine vehicles circle in a rotating ring at 2 m; a tenth crosses over them at 3 m."""

    n, radius, omega = 10, 3.0, 0.2
    wind = UniformWind(3.0, 0.5) + DrydenGusts(sigma=(0.8, 0.8, 0.4), seed=7)
    fleet = Fleet(FleetConfig(n_vehicles=n, dynamics="quadrotor", max_speed=1.5, wind=wind))
    phase = np.linspace(0, 2 * np.pi, n - 1, endpoint=False)
    altitude = np.full(n, 2.0)
    altitude[0] = 3.0

    def reference(t):
        pos = np.zeros((n, 2))
        vel = np.zeros((n, 2))
        a = phase + omega * t
        pos[1:] = radius * np.stack([np.cos(a), np.sin(a)], axis=1)
        vel[1:] = radius * omega * np.stack([-np.sin(a), np.cos(a)], axis=1)
        pos[0, 0] = radius * np.sin(0.25 * t)  # the crossing vehicle sweeps the diameter
        vel[0, 0] = 0.25 * radius * np.cos(0.25 * t)
        return pos, vel

    fleet.reset(np.column_stack([reference(0.0)[0], altitude]))
    steps = int(seconds / dt)
    errors, closest = [], np.inf
    t0 = time.perf_counter()
    for k in range(steps):
        pos, vel = reference(k * dt)
        fleet.advance(vel + 1.0 * (pos - fleet.xy), dt, altitude=altitude)
        errors.append(np.linalg.norm(fleet.xy - reference((k + 1) * dt)[0], axis=1))
        d = np.linalg.norm(fleet.positions[:, None] - fleet.positions[None], axis=-1)
        closest = min(closest, float((d + 1e9 * np.eye(n)).min()))
    wall = time.perf_counter() - t0
    errors = np.array(errors[steps // 3 :])
    return {
        "vehicles": n,
        "crashed": int(fleet.crashed.sum()),
        "mean_tracking_error_m": float(errors.mean()),
        "max_tracking_error_m": float(errors.max()),
        "max_tilt_deg": float(np.degrees(np.abs(fleet.attitudes[:, :2]).max())),
        "closest_approach_m": closest,
        "sim_seconds_per_wall_second": seconds / wall,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="marl-sampling demo",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")

    folder = shipped_policies_dir()
    shipped = sorted(str(p.parent) for p in folder.glob("*/manifest.json")) if folder else []
    policies = baselines.available() + [f"policy:{p}" for p in shipped]
    print(f"== smoke leaderboard: {', '.join(policies)}")
    # out/leaderboard is the demo's cache: result files an older runner wrote are run again
    board = build("smoke", policies, "out/leaderboard", progress=False, rerun_invalid=True)
    print(markdown(board["rows"], board["header"]))
    print("== leaderboard files in out/leaderboard/ (LEADERBOARD.md, leaderboard.json, plots)")
    out = pathlib.Path("out/figures")
    out.mkdir(parents=True, exist_ok=True)
    print("== Fig. 3.4: waypoint holding in wind, with and without the aerodynamic model")
    for k, v in waypoint_hold_in_wind()[1].items():
        print(f"   {k:28s} {v:8.4f}")
    print("== Ten quadrotors in a rotating ring, 3 m/s wind + Dryden gusts + mutual downwash")
    for k, v in fleet_ring().items():
        print(f"   {k:28s} {v:8.3f}" if isinstance(v, float) else f"   {k:28s} {v:8d}")
    for name in ("fig2_1", "fig2_2", "fig3_4"):
        get(name)(out)
    print(f"== figures written to {out}/ (fig2_1.png, fig2_2.png, fig3_4.png)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
