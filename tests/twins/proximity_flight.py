"""Plain NumPy twin of ``envs.proximity_flight.build_observations`` (one agent at a time)."""

from __future__ import annotations

import numpy as np


def observations(low, goals, readings, prob, maps, gx, gy, layout, cfg, crashed, time_frac):
    n = len(low)
    nx, ny = len(gx), len(gy)
    P = prob.reshape(n, nx, ny)
    half = cfg.crop // 2
    pad = np.zeros((n, nx + 2 * half, ny + 2 * half))
    pad[:, half : half + nx, half : half + ny] = P
    M = cfg.n_neighbours
    out = np.zeros((n, layout["time"].stop))
    for i in range(n):
        o = out[i]
        o[layout["position"]] = low[i, :2] / cfg.half_width
        o[layout["velocity"]] = low[i, 3:5] / cfg.max_speed
        o[layout["altitude"]] = low[i, 2] - cfg.altitude
        o[layout["goal"]] = (goals[i] - low[i, :2]) / cfg.half_width
        o[layout["probes"]] = readings[i] / cfg.jet_W0
        px, py = P[i].sum(axis=1), P[i].sum(axis=0)
        mean = np.array([px @ gx, py @ gy])
        std = np.sqrt(np.maximum(np.array([px @ gx**2, py @ gy**2]) - mean**2, 0.0))
        o[layout["locator"]] = [*((maps[i] - low[i, :2]) / cfg.half_width),
                                *(std / cfg.half_width), P[i].max()]  # fmt: skip
        cell = np.clip(np.rint((low[i, :2] - [gx[0], gy[0]]) / (gx[1] - gx[0])), 0, nx - 1)
        a, b = cell.astype(int)
        o[layout["posterior"]] = pad[i, a : a + cfg.crop, b : b + cfg.crop].ravel()
        rel = low[:, :2] - low[i, :2]
        d = np.hypot(rel[:, 0], rel[:, 1])
        d[i] = np.inf
        d[crashed] = np.inf
        nb = layout["neighbours"].start
        for q, j in enumerate(np.argsort(d, kind="stable")[:M]):
            if np.isfinite(d[j]):
                o[nb + 2 * q : nb + 2 * q + 2] = rel[j] / cfg.half_width
                o[nb + 2 * M + q] = 1.0
        o[layout["time"]] = time_frac
    return out
