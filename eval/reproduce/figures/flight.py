"""Figures of the flight experiments of chapter 3."""

from __future__ import annotations

import functools
import pathlib

import numpy as np

from baselines.potential_field import potential_field_velocity
from eval.reproduce.experiments.flight import (
    AVOIDANCE_STARTS,
    downwash_avoidance,
    proximity_flight,
    ship_landing,
    waypoint_hold_in_wind,
)
from marl_sampling.wind.airwake import ShipAirwake


def fig3_4(out_dir: pathlib.Path) -> dict:
    """Fig. 3.4: waypoint holding with (solid) and without (dashed) the aerodynamic model."""
    import matplotlib.pyplot as plt

    record, merits = waypoint_hold_in_wind()
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for j, style in enumerate(("-", "--")):
        for a, (ax, name) in enumerate(zip(axes, ("x (m)", "y (m)", "z (m)"))):
            ax.plot(
                record.t,
                record.states[:, j, a],
                style,
                color=f"C{a}",
                label=record.labels[j] if a == 0 else None,
            )
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Waypoint holding in the wind u = v = 2, w = -2(1 - cos x) m/s")
    fig.tight_layout()
    fig.savefig(pathlib.Path(out_dir) / "fig3_4.png", dpi=120)
    plt.close(fig)
    return merits


def _marginal_panel(ax, t, grid, marginal, truth, ylabel, title):
    """An estimator's marginal (T, G) against time as a colormap, the truth dashed."""
    im = ax.imshow(marginal.T, origin="lower", aspect="auto", cmap="jet",
                   extent=(t[0], t[-1], grid[0], grid[-1]))  # fmt: skip
    ax.axhline(truth, color="w", ls="--", lw=1)
    ax.figure.colorbar(im, ax=ax, label="probability")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)


def _finish(fig, out_dir, name: str, title: str, merits: dict) -> dict:
    """Title, lay out, write ``out_dir / name.png`` and close ``fig``; returns ``merits``."""
    import matplotlib.pyplot as plt

    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(pathlib.Path(out_dir) / f"{name}.png", dpi=120)
    plt.close(fig)
    return merits


def fig3_5(out_dir: pathlib.Path) -> dict:
    """Fig. 3.5: the ship landing, (a) the path over the air wake, (b) the trajectories against
    time, (c) the marginal of the prevailing-speed estimate against time."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    record, merits = ship_landing()
    wake = ShipAirwake()
    h = wake.step_height
    x = np.linspace(-1.5, 5.0, 131)
    z = np.linspace(0.0, 2.6, 53)
    gx, gz = np.meshgrid(x, z)
    v = wake.velocity(np.column_stack((gx.ravel(), np.zeros(gx.size), gz.ravel())))
    inside = (gx < 0.0) & (gz < h)
    u = np.ma.array(v[:, 0].reshape(gx.shape), mask=inside)
    w = np.ma.array(v[:, 2].reshape(gx.shape), mask=inside)

    fig = plt.figure(figsize=(13, 4.2))
    ax = fig.add_subplot(1, 3, 1)
    ax.streamplot(x, z, u, w, color="0.6", density=1.3, linewidth=0.7, arrowsize=0.7)
    ax.add_patch(Rectangle((x[0], -0.2), -x[0], h + 0.2, color="0.45"))
    ax.add_patch(Rectangle((0.0, -0.2), x[-1], 0.2, color="0.45"))
    s = record.states[:, 0]
    ax.plot(s[:, 0], s[:, 2], "C3", lw=2, label="vehicle")
    ax.plot(*s[0, [0, 2]], "go", label="start")
    ax.plot(2.0, 0.0, "rx", ms=10, mew=2, label="pad")
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(-0.2, z[-1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title("(a) path over the air wake (y = 0)")
    ax.legend(loc="upper right", fontsize=8)

    ax = fig.add_subplot(1, 3, 2)
    for a, name in enumerate(("x", "y", "z")):
        ax.plot(record.t, s[:, a], color=f"C{a}", label=name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("position (m)")
    ax.set_title("(b) trajectories")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)

    est = record.estimates
    _marginal_panel(fig.add_subplot(1, 3, 3), est["t"], est["speeds"], est["speed_marginal"],
                    merits["true_speed_m_s"], "prevailing speed (m/s)",
                    "(c) speed marginal")  # fmt: skip
    title = (
        f"Ship landing in the air wake and gusts: touchdown {merits['landing_error_m'] * 100:.1f}"
        f" cm from the pad at t = {merits['touchdown_time_s']:.2f} s"
    )
    return _finish(fig, out_dir, "fig3_5", title, merits)


def fig3_6(out_dir: pathlib.Path) -> dict:
    """Fig. 3.6: proximity flight, (a) the paths in the x-z plane, (b) the trajectories against
    time (solid compensated, dashed nominal), (c) the induced-velocity marginal."""
    import matplotlib.pyplot as plt

    record, merits = proximity_flight()
    s = record.states
    fig = plt.figure(figsize=(13, 4.2))
    ax = fig.add_subplot(1, 3, 1)
    styles = (("k", "-"), ("C0", "-"), ("C0", "--"))
    for j, (color, ls) in enumerate(styles):
        ax.plot(s[:, j, 0], s[:, j, 2], color=color, ls=ls, lw=2, label=record.labels[j])
    ax.plot(0.0, 1.0, "ks", ms=8)
    ax.plot(0.0, 0.0, "rx", ms=10, mew=2)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title("(a) paths (y = 0)")
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(alpha=0.3)

    ax = fig.add_subplot(1, 3, 2)
    for j, ls in ((1, "-"), (2, "--")):
        for a, name in ((0, "x"), (2, "z")):
            ax.plot(record.t, s[:, j, a], color=f"C{a}", ls=ls, label=name if j == 1 else None)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("position (m)")
    ax.set_title("(b) trajectories (dashed: nominal model)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)

    est = record.estimates
    _marginal_panel(fig.add_subplot(1, 3, 3), est["t"], est["induced_velocities"],
                    est["vi_marginal"], merits["vi_true_m_s"], "induced velocity (m/s)",
                    "(c) induced-velocity marginal")  # fmt: skip
    title = (
        f"Flight beneath a hovering quadrotor: drop {merits['compensated_drop_m']:.2f} m "
        f"compensated, {merits['nominal_drop_m']:.2f} m nominal"
    )
    return _finish(fig, out_dir, "fig3_6", title, merits)


def fig3_10(out_dir: pathlib.Path) -> dict:
    """Fig. 3.10: downwash avoidance, the posterior over the hovering vehicle's position at
    three times of one run with its path, and every run's path with the significant region."""

    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    record, merits = downwash_avoidance(functools.partial(potential_field_velocity), duration=20.0,
                                        snapshots=(1.0, 3.0, 5.0))  # fmt: skip
    est = record.estimates
    grid = est["grid"]
    run = 2
    ext = (grid[0], grid[-1], grid[0], grid[-1])
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.3))
    for ax, (time, post) in zip(axes[:3], sorted(est["posteriors"].items())):
        k = int(round(time / (record.t[1] - record.t[0])))
        ax.imshow(post[run].T, origin="lower", extent=ext, cmap="jet")
        ax.plot(record.states[: k + 1, run, 0], record.states[: k + 1, run, 1], "w-", lw=1.5)
        ax.plot(0.0, 0.0, "ko", ms=7)
        ax.plot(*record.states[k, run, :2], "go", ms=7)
        ax.plot(*est["map"][k, run], "mo", ms=5)
        ax.plot(2.0, 0.0, "rx", ms=9, mew=2)
        ax.set_title(f"t = {time:g} s")
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    ax = axes[3]
    ax.add_patch(Circle((0.0, 0.0), merits["significant_radius_m"], fill=False, ls="--"))
    for r, start in enumerate(AVOIDANCE_STARTS):
        ax.plot(*np.transpose([start, (2.0, 0.0)]), color="C3", ls=":", lw=1)
        ax.plot(record.states[:, r, 0], record.states[:, r, 1], lw=1.5)
    ax.plot(0.0, 0.0, "kx", ms=9, mew=2)
    ax.plot(2.0, 0.0, "gx", ms=9, mew=2)
    ax.set_aspect("equal")
    ax.set_xlim(-2.3, 2.3)
    ax.set_ylim(-1.5, 1.5)
    ax.set_title("all runs (dotted: straight lines)")
    ax.set_xlabel("x (m)")
    title = "Downwash avoidance with the potential field (3.53)-(3.57)"
    return _finish(fig, out_dir, "fig3_10", title, merits)
