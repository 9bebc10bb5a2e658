"""Plain NumPy twin of ``estimation.lrt.footprint_update`` (whole-grid masks, no cell loops)."""

import numpy as np


def footprint_update(
    P, x0, y0, dx, centres, radii, det_xy, det_owner, z_det, z_miss, m, scale, rho_target
):
    n0, n1 = P.shape
    X, Y = np.meshgrid(
        x0 + (np.arange(n0) + 0.5) * dx, y0 + (np.arange(n1) + 0.5) * dx, indexing="ij"
    )
    out = P.copy()
    for j in range(len(centres)):
        inside = (X - centres[j, 0]) ** 2 + (Y - centres[j, 1]) ** 2 <= radii[j] ** 2
        taken = np.zeros_like(inside)
        upd = np.zeros_like(P)
        for d in np.nonzero(det_owner == j)[0]:
            disc = ((X - det_xy[d, 0]) ** 2 + (Y - det_xy[d, 1]) ** 2 <= rho_target**2) & ~taken
            upd[disc] = scale * m * (z_det[d] - m / 2)
            taken |= disc
        rest = inside & ~taken
        upd[rest] = scale * m * (z_miss[j] - m / 2)
        out += upd
    return out
