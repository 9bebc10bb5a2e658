"""Figures of the wind estimator of 2.4, (2.26)-(2.27).

``fig2_3``: Fig. 2.3, the marginals of the uniform-wind estimate of one quadrotor in a 1 m/s wind
along +y (pi/2 rad) with pitot noise sigma = 0.1 m/s, against time; the dashed white line is the
MAP. The colour scale is logarithmic (from 1e-4): a single three-axis reading already pins a
uniform wind to about sigma, so on a linear scale the marginals are a line from the first
reading on. The run is ``eval.reproduce.experiments.wind_estimation.fig2_3_experiment`` (the 6-DOF
vehicle flying a slow circle under the layered controller, readings at 20 Hz; see there).
"""

from __future__ import annotations

import math
import pathlib

import numpy as np

from eval.reproduce.experiments.wind_estimation import fig2_3_experiment

SECONDS = 10.0
SEED = 0
FLOOR = 1e-4  # lower end of the logarithmic colour scale


def _edges(centres: np.ndarray) -> np.ndarray:
    mid = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate(([centres[0] - (mid[0] - centres[0])], mid,
                           [centres[-1] + (centres[-1] - mid[-1])]))  # fmt: skip


def fig2_3(out_dir: pathlib.Path) -> dict:
    """Fig. 2.3: estimation marginals of wind speed (left) and direction (right)."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    rec = fig2_3_experiment(seconds=SECONDS, rng=np.random.default_rng(SEED))
    t_edges = _edges(rec.t)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    panels = (
        (rec.speeds, rec.speed_marginal, rec.map[:, 0], "wind speed (m/s)", rec.truth[0]),
        (rec.directions, rec.direction_marginal, rec.map[:, 1], "wind direction (rad)",
         rec.truth[1]),
    )  # fmt: skip
    for ax, (grid, marginal, map_line, label, truth) in zip(axes, panels):
        mesh = ax.pcolormesh(
            t_edges, _edges(grid), np.maximum(marginal.T, FLOOR), cmap="jet", shading="flat",
            norm=LogNorm(vmin=FLOOR, vmax=1.0),
        )  # fmt: skip
        ax.plot(rec.t, map_line, "w--", lw=1.5, label="MAP estimate")
        ax.axhline(truth, color="0.8", lw=0.8, ls=":", label="truth")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(label)
        fig.colorbar(mesh, ax=ax, label="marginal probability (log scale)")
        ax.legend(loc="upper right", fontsize=8, facecolor="0.25", labelcolor="white")
    axes[1].set_yticks(np.arange(0, 2 * math.pi + 0.1, math.pi / 2))
    axes[1].set_yticklabels(["0", "π/2", "π", "3π/2", "2π"])
    fig.suptitle(
        "Estimation marginals of a uniform wind, 1 m/s along +y (π/2 rad), σ = 0.1 m/s, 20 Hz"
    )
    fig.tight_layout()
    fig.savefig(pathlib.Path(out_dir) / "fig2_3.png", dpi=120)
    plt.close(fig)

    err = rec.errors()
    p_s = rec.speed_marginal[-1]
    mean_s = float(p_s @ rec.speeds)
    return {
        "final_map_speed_m_s": float(rec.map[-1, 0]),
        "final_map_direction_rad": float(rec.map[-1, 1]),
        "final_speed_error_m_s": float(err[-1, 0]),
        "final_direction_error_rad": float(err[-1, 1]),
        "max_error_after_first_reading_speed_m_s": float(err[1:, 0].max()),
        "max_error_after_first_reading_direction_rad": float(err[1:, 1].max()),
        "converged_time_s": rec.converged_time(),
        "final_speed_std_m_s": float(math.sqrt(p_s @ (rec.speeds - mean_s) ** 2)),
    }
