"""Plain NumPy twin of ``dryden_add``: the frozen Dryden gust rebuilt from its configuration."""

from __future__ import annotations

import numpy as np


def dryden_modes(sigma, time_scale, n_modes, band, seed):
    """Frequencies (N,), amplitudes (3, N) = sqrt(2 d_omega Phi) and phases (3, N)."""
    sigma = np.broadcast_to(np.asarray(sigma, dtype=np.float64), (3,))
    lo, hi = band
    d_omega = (hi - lo) / n_modes
    omega = lo + (np.arange(n_modes) + 0.5) * d_omega
    phi = sigma[:, None] ** 2 * (2 * time_scale / np.pi) / (1 + (time_scale * omega[None]) ** 2)
    amp = np.sqrt(2 * d_omega * phi)
    phases = np.random.default_rng(seed).uniform(0, 2 * np.pi, size=(3, n_modes))
    return omega, amp, phases


def dryden_series(times, sigma=0.5, time_scale=0.5, n_modes=50, band=(1.0, 10.0), seed=0):
    """The gust (K, 3), m/s, at the times (K,), s."""
    omega, amp, phases = dryden_modes(sigma, time_scale, n_modes, band, seed)
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    arg = t[:, None, None] * omega[None, None, :] + phases[None]  # (K, 3, N)
    return np.sum(amp[None] * np.sin(arg), axis=2)


def dryden_velocity(points, t, **config):
    """The gust at every one of the (n, 3) points at time ``t`` (the same row everywhere)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return np.broadcast_to(dryden_series([t], **config), points.shape).copy()
