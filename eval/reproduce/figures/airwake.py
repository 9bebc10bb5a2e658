"""Fig. 2.1: the ship air wake, separated flow over a backward step, in the ship's x-z plane."""

from __future__ import annotations

import pathlib

import numpy as np

from marl_sampling.wind.airwake import ShipAirwake, invert_step_map


def _stream_function(field: ShipAirwake, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``Im`` of the normalised potential ``2h Omega`` (2.12) at ship-frame air points (m^2/s)."""
    h, p, s = field.step_height, field.vortex_p, field.vortex_s
    big_z = np.cosh(invert_step_map(np.pi * (x + 1j * z).ravel() / h)).reshape(x.shape)
    k = ((p + 1) ** 2 + s**2) / (2 * s)
    ratio = np.abs(big_z - p + 1j * s) / np.maximum(np.abs(big_z - p - 1j * s), 1e-300)
    return field.speed * h / np.pi * (big_z.imag - k * np.log(ratio))


def fig2_1(out_dir: pathlib.Path) -> dict:
    """Streamlines of the default ``ShipAirwake`` over x in [-2h, 6h], z in [0, 3h]."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    field = ShipAirwake()
    h = field.step_height
    x = np.linspace(-2.0 * h, 6.0 * h, 321)
    z = np.linspace(0.0, 3.0 * h, 121)
    gx, gz = np.meshgrid(x, z)
    v = field.velocity(np.column_stack([gx.ravel(), np.zeros(gx.size), gz.ravel()]))
    u = v[:, 0].reshape(gx.shape)
    w = v[:, 2].reshape(gx.shape)
    solid = (gx < 0.0) & (gz < h)
    speed = np.hypot(u, w)
    u_m = np.ma.array(u, mask=solid)
    w_m = np.ma.array(w, mask=solid)

    psi = np.ma.array(np.zeros_like(gx), mask=solid)
    psi[~solid] = _stream_function(field, gx[~solid], gz[~solid])

    fig, ax = plt.subplots(figsize=(9.0, 3.9), constrained_layout=True)
    strm = ax.streamplot(
        x,
        z,
        u_m,
        w_m,
        color=np.ma.array(np.minimum(speed, 2.0 * field.speed), mask=solid),
        cmap="viridis",
        density=(2.6, 1.4),
        linewidth=0.8,
        arrowsize=0.8,
    )
    ax.contour(gx, gz, psi, levels=[0.0], colors="tab:red", linewidths=1.4)
    ship = Polygon(
        [
            (-2.0 * h, -0.2 * h),
            (-2.0 * h, h),
            (0.0, h),
            (0.0, 0.0),
            (6.0 * h, 0.0),
            (6.0 * h, -0.2 * h),
        ],
        closed=True,
        facecolor="0.6",
        edgecolor="k",
        linewidth=1.5,
        zorder=3,
    )
    ax.add_patch(ship)
    xv, zv = field.vortex_xz
    xr, _ = field.reattachment_xz
    ax.plot([xv], [zv], "o", color="tab:red", ms=6, zorder=4, label="vortex $p + is$")
    ax.plot([xr], [0.0], "v", color="tab:orange", ms=8, zorder=4, label="reattachment $Z = 2p + 1$")
    ax.plot([], [], color="tab:red", lw=1.4, label=r"dividing streamline $\psi = 0$")
    ax.set_xlim(-2.0 * h, 6.0 * h)
    ax.set_ylim(-0.2 * h, 3.0 * h)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(
        rf"Ship air wake over a backward step: $U_\infty$ = {field.speed:g} m/s, "
        rf"h = {h:g} m, p = {field.vortex_p:g}, s = {field.vortex_s:g}"
    )
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    fig.colorbar(strm.lines, ax=ax, label="speed (m/s)", shrink=0.8)
    fig.savefig(pathlib.Path(out_dir) / "fig2_1.png", dpi=150)
    plt.close(fig)

    far = field.velocity([[-100.0 * h, 0.0, 3.0 * h]])[0]
    return {
        "U_inf": float(field.speed),
        "reattachment_x_m": float(xr),
        "vortex_x_m": float(xv),
        "vortex_z_m": float(zv),
        "upstream_speed_100h": float(np.linalg.norm(far)),
        "max_reverse_deck_speed": float(-u[0, gx[0] > 0].min()),
    }
