"""Plain NumPy twin of ``marl_sampling.wind.airwake`` (vectorised, no numba).

It shares the maths but not the code: the inverse of the map (2.13) is a vectorised projected
Newton iteration started from the nearest point of a table of the map (a KD tree, no per-region
guesses), and the velocity uses (2.16) literally, with ``sqrt(Z + 1) sqrt(Z - 1)`` as principal
roots rather than ``sinh(W)``.
"""

from __future__ import annotations

import numpy as np


def strip_to_zeta(w):
    """``zeta = pi z / h = sinh(W) + W``: the map (2.13) after ``Z = cosh(W)``."""
    return np.sinh(w) + w


def forward_map(z_domain, h):
    """Physical ``x + i z_up`` (m) of Z-domain points by (2.13), principal branches."""
    z_domain = np.asarray(z_domain, np.complex128)
    root = np.sqrt(z_domain - 1.0) * np.sqrt(z_domain + 1.0)
    return h / np.pi * (root + np.log(z_domain + root))


def _table():
    """Tabulated ``(zeta, W)`` pairs over the half strip, dense near its corners."""
    re_w = np.concatenate([np.linspace(0.0, 4.0, 401), np.linspace(4.0, 40.0, 721)[1:]])
    im_w = np.linspace(0.0, np.pi, 315)
    grid = (re_w[:, None] + 1j * im_w[None, :]).ravel()
    # polar patches at the corner W = i pi and the foot W = 0 (radii 1e-5 .. 1)
    r = np.geomspace(1e-5, 1.0, 200)[:, None]
    ang = np.linspace(0.0, np.pi / 2, 91)[None, :]
    corner = (1j * np.pi + r * np.exp(-1j * ang)).ravel()
    foot = (r * np.exp(1j * ang)).ravel()
    w = np.concatenate([grid, corner, foot])
    return strip_to_zeta(w), w


def inverse_strip(zeta, iters=100):
    """``W`` in ``{Re >= 0, 0 <= Im <= pi}`` with ``sinh(W) + W = zeta`` (vectorised).

    Starts each point from the nearest tabulated ``zeta`` (a KD tree over a grid of the strip),
    then runs projected Newton steps.
    """
    from scipy.spatial import cKDTree

    zeta = np.asarray(zeta, np.complex128)
    table_zeta, table_w = _table()
    tree = cKDTree(np.column_stack([table_zeta.real, table_zeta.imag]))
    _, idx = tree.query(np.column_stack([zeta.real, zeta.imag]))
    w = table_w[idx]
    for _ in range(iters):
        f = strip_to_zeta(w) - zeta
        if np.all(np.abs(f) <= 1e-14 * (1.0 + np.abs(zeta))):
            break
        fp = np.cosh(w) + 1.0
        step = np.where(np.abs(fp) > 0, f / np.where(np.abs(fp) > 0, fp, 1.0), 0.0)
        w = w - step
        w = np.clip(w.real, 0.0, None) + 1j * np.clip(w.imag, 0.0, np.pi)
    return w


def complex_velocity_z(z_domain, p, s):
    """``(u - i w)/U_inf`` at Z-domain points, (2.16) normalised to unit far-field speed."""
    z_domain = np.asarray(z_domain, np.complex128)
    root = np.sqrt(z_domain + 1.0) * np.sqrt(z_domain - 1.0)
    return (z_domain - 2 * p - 1) * root / ((z_domain - p + 1j * s) * (z_domain - p - 1j * s))


def potential_z(z_domain, speed, h, p, s):
    """``2h Omega(Z)`` of (2.12) (m^2/s): the velocity potential + i stream function in metres."""
    z_domain = np.asarray(z_domain, np.complex128)
    k = ((p + 1) ** 2 + s**2) / (2 * s)
    log = np.log(z_domain - p + 1j * s) - np.log(z_domain - p - 1j * s)
    return speed * h / np.pi * (z_domain - p - 1j * k * log)


def velocity(points, speed=3.0, h=1.0, p=1.5, s=1.0, origin=(0.0, 0.0, 0.0), heading=0.0, core=0.0):
    """Inertial wind (n, 3) of ``ShipAirwake`` at inertial ``points`` (n, 3)."""
    pts = np.asarray(points, np.float64) - np.asarray(origin, np.float64)
    c, sn = np.cos(heading), np.sin(heading)
    x = pts[:, 0] * c + pts[:, 1] * sn
    zu = pts[:, 2]
    air = ~((zu < 0) | ((x < 0) & (zu < h)))
    out = np.zeros_like(pts)
    w = inverse_strip(np.pi * (x[air] + 1j * zu[air]) / h)
    z_domain = np.cosh(w)
    v = complex_velocity_z(z_domain, p, s)
    if core > 0:
        r2 = np.abs(z_domain - p - 1j * s) ** 2
        v = v * r2 / (r2 + core**2)
    u = speed * v.real
    out[air, 0] = u * c
    out[air, 1] = u * sn
    out[air, 2] = -speed * v.imag
    return out
