"""Plain NumPy twins of ``rotor_downwash_add`` and ``jet_add`` (vectorised over points, rotors)."""

from __future__ import annotations

import numpy as np


def rotor_downwash_velocity(
    points, hubs, axes, induced_velocity, rotor_owners, radius, k, h, point_owners=None
):
    """Sum over rotors of ``-v_i (1 + tanh(k s / h)) n`` inside the contracted streamtube."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    hubs = np.asarray(hubs, dtype=np.float64).reshape(-1, 3)
    axes = np.asarray(axes, dtype=np.float64).reshape(-1, 3)
    axes = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    vi = np.broadcast_to(np.asarray(induced_velocity, dtype=np.float64), (len(hubs),))
    rotor_owners = np.broadcast_to(np.asarray(rotor_owners, dtype=np.int64), (len(hubs),))
    if point_owners is None:
        point_owners = np.full(len(pts), -1, np.int64)
    d = hubs[None, :, :] - pts[:, None, :]  # (m, n, 3): hub minus point
    s = np.einsum("mnj,nj->mn", d, axes)  # distance below the rotor plane
    rho = np.linalg.norm(d - s[..., None] * axes[None], axis=2)
    f = 1.0 + np.tanh(k * np.maximum(s, 0.0) / h)
    inside = (s > 0) & (rho < radius / np.sqrt(f))
    own = (rotor_owners[None, :] >= 0) & (point_owners[:, None] == rotor_owners[None, :])
    w = np.where(inside & ~own, vi[None, :] * f, 0.0)  # (m, n) speed down each axis
    return -np.einsum("mn,nj->mj", w, axes)


def jet_velocity(points, source, W0, C, rho, mu):
    """(3.49) with zeta floored at C; zero at and above the source."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    src = np.asarray(source, dtype=np.float64)
    zeta_raw = src[2] - pts[:, 2]
    zeta = np.maximum(zeta_raw, C)
    r2 = np.sum((pts[:, :2] - src[:2]) ** 2, axis=1)
    w = C / zeta * W0 * np.exp(-W0 * r2 * rho / (4.0 * zeta * mu))
    out = np.zeros_like(pts)
    out[:, 2] = -np.where(zeta_raw > 0, w, 0.0)
    return out
