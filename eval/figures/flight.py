"""Figures of the flight experiments of chapter 3."""

from __future__ import annotations

import pathlib


def fig3_4(out_dir: pathlib.Path) -> dict:
    """Fig. 3.4: waypoint holding with (solid) and without (dashed) the aerodynamic model."""
    import matplotlib.pyplot as plt

    from marl_sampling.scenarios import waypoint_hold_in_wind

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
