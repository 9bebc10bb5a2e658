"""Figure of the pitch-stand experiment of section 3.2."""

from __future__ import annotations

import math
import pathlib

import numpy as np

from eval.reproduce.experiments.pitch import closed_loop_tracking, open_loop_settling


def fig3_8(out_dir: pathlib.Path) -> dict:
    """Fig. 3.8: (a) open loop settles at pi/2; (b) (3.43) + PID holds pi/4 with noisy
    measurements; (c) the recursive Bayesian estimate of the wind speed (posterior vs time)."""
    import matplotlib.pyplot as plt

    open_rec, open_m = open_loop_settling()
    closed_rec, closed_m = closed_loop_tracking()
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    ax = axes[0]
    ax.plot(open_rec.t, open_rec.states[:, 0], color="C0", label=r"$\theta$")
    ax.axhline(0.5 * math.pi, ls="--", color="k", lw=0.8, label=r"$\pi/2$")
    ax.set_ylabel(r"$\theta$ (rad)")
    ax.set_title(f"(a) open loop, $\\Omega_1 = \\Omega_2$, wind {open_rec.wind_speed:g} m/s")
    ax.legend(loc="lower right")
    ax = axes[1]
    ax.plot(closed_rec.t, closed_rec.states[:, 0], color="C1", label=r"$\theta$")
    ax.axhline(closed_rec.target, ls="--", color="k", lw=0.8, label=r"$\theta_d = \pi/4$")
    ax.set_ylabel(r"$\theta$ (rad)")
    ax.set_title("(b) feedback linearization (3.43) + PID, estimated wind")
    ax.legend(loc="lower right")
    ax = axes[2]
    grid = closed_rec.grid
    post = closed_rec.posterior
    dv = grid[1] - grid[0]
    extent = (closed_rec.t[0], closed_rec.t[-1], grid[0] - 0.5 * dv, grid[-1] + 0.5 * dv)
    ax.imshow(
        np.log10(np.maximum(post.T, 1e-12)),
        origin="lower",
        aspect="auto",
        extent=extent,
        cmap="viridis",
        vmin=-6,
        vmax=0,
    )
    ax.plot(closed_rec.t, closed_rec.wind_estimate, color="w", ls="--", lw=1, label="estimate")
    ax.axhline(closed_rec.wind_speed, color="r", lw=0.8, label="true")
    ax.set_ylabel(r"$v_\infty$ (m/s)")
    ax.set_xlabel("t (s)")
    ax.set_title("(c) wind-speed posterior (log10 probability)")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(pathlib.Path(out_dir) / "fig3_8.png", dpi=120)
    plt.close(fig)
    merits = {f"open_{k}": v for k, v in open_m.items()}
    merits.update({f"closed_{k}": v for k, v in closed_m.items()})
    return merits
