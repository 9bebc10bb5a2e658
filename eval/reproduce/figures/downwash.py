"""Fig. 2.2: the flow beneath a level quadrotor from the streamtube model (2.22)-(2.23).

One quadrotor at the origin (rotors 3 cm below the centre of mass), ``v_i`` = 4 m/s, the default
rotor radius 0.127 m and shaping ``k`` = 1, ``h`` = R. The vertical plane ``y = 0`` passes
through rotors 1 and 2; the quiver shows the velocity there, omitting vectors under 1% of the
peak (the text's "negligible or zero velocity vectors have been omitted").
"""

from __future__ import annotations

import pathlib

import numpy as np

from marl_sampling.wind.downwash import RotorDownwash

V_I = 4.0


def fig2_2(out_dir: pathlib.Path) -> dict:
    import matplotlib.pyplot as plt

    quad = RotorDownwash.quadrotor((0.0, 0.0, 0.0), induced_velocity=V_I)
    hubs = quad.hubs_array
    radius = quad.rotor_radius
    z_rotor = hubs[0, 2]

    # quiver grid in the plane y = 0
    x = np.linspace(-0.45, 0.45, 37)
    z = np.linspace(-1.2, 0.0, 25)
    xx, zz = np.meshgrid(x, z)
    pts = np.column_stack((xx.ravel(), np.zeros(xx.size), zz.ravel()))
    v = quad.velocity(pts)
    speed = np.linalg.norm(v, axis=1)
    keep = speed > 0.01 * speed.max()

    # figures of merit on a fine grid: the peak downwash and the wake radius 1 m below rotor 1
    fine = np.column_stack(
        (np.linspace(-0.45, 0.45, 1801), np.zeros(1801), np.full(1801, z_rotor - 1.2))
    )
    max_down = float(np.max(-quad.velocity(fine)[:, 2]))
    depth = 1.0
    xs = hubs[0, 0] + np.linspace(-1.5 * radius, 1.5 * radius, 30001)
    line = np.column_stack((xs, np.zeros_like(xs), np.full_like(xs, z_rotor - depth)))
    wet = xs[quad.velocity(line)[:, 2] < 0]
    wake_radius = float(0.5 * (wet.max() - wet.min()))

    fig, ax = plt.subplots(figsize=(6.0, 6.5))
    q = ax.quiver(
        pts[keep, 0], pts[keep, 2], v[keep, 0], v[keep, 2], speed[keep],
        cmap="viridis", angles="xy", scale_units="xy", scale=160.0, width=0.004,
    )  # fmt: skip
    fig.colorbar(q, ax=ax, label="downwash speed (m/s)")
    # analytic streamtube edges of the two rotors in the plane
    s = np.linspace(1e-3, z_rotor - z[0], 200)
    edge = quad.contracted_radius(s)
    for xr in (hubs[0, 0], hubs[1, 0]):
        for sign in (-1, 1):
            ax.plot(xr + sign * edge, z_rotor - s, "k--", lw=0.8)
        ax.plot([xr - radius, xr + radius], [z_rotor, z_rotor], color="tab:red", lw=4)
    ax.plot([hubs[1, 0], hubs[0, 0]], [0.0, 0.0], color="0.3", lw=2)
    for xr in (hubs[0, 0], hubs[1, 0]):
        ax.plot([xr, xr], [0.0, z_rotor], color="0.3", lw=2)
    ax.plot(0.0, 0.0, "ko", ms=6)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(f"Flow beneath a quadrotor, (2.23), $v_i$ = {V_I:g} m/s (plane y = 0)")
    ax.set_aspect("equal")
    ax.set_xlim(x[0] - 0.05, x[-1] + 0.05)
    ax.set_ylim(z[0] - 0.05, z[-1] + 0.1)
    fig.tight_layout()
    fig.savefig(out_dir / "fig2_2.png", dpi=120)
    plt.close(fig)
    return {
        "v_i": V_I,
        "max_downwash_m_s": max_down,
        "wake_radius_far_m": wake_radius,
    }
