"""Plain NumPy twin of ``marl_sampling.coverage.path.nearest_kernel``.

Written from the rule of section 5.4 as the path module's docstring states it, with whole-array
NumPy: the nearest point of every segment of the closed polyline, the signed distance along the
left normal, and, given a previous arc length, the stretches of the path within ``tie`` of the
nearest distance, each represented by its own nearest point, the one circularly nearest the
previous arc length winning.
"""

from __future__ import annotations

import numpy as np


def nearest_on_closed_polyline(points, vertices, previous_s, tie):
    """(arc length (n,), signed distance (n,)) of ``points`` (n, 2) on the closed ``vertices``."""
    a = np.asarray(vertices, dtype=np.float64)
    d = np.roll(a, -1, axis=0) - a
    seg = np.hypot(d[:, 0], d[:, 1])
    s0 = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
    total = seg.sum()
    out_s, out_l = [], []
    for p, prev in zip(np.asarray(points, dtype=np.float64), np.asarray(previous_s, dtype=float)):
        u = np.clip(((p - a) * d).sum(axis=1) / seg**2, 0.0, 1.0)
        foot = a + u[:, None] * d
        dist = np.hypot(*(p - foot).T)
        k = int(np.argmin(dist))
        if not np.isnan(prev):
            cand = dist <= dist.min() + tie
            if not cand.all():
                shift = int(np.argmin(cand))  # a segment outside every stretch
                order = np.roll(np.arange(len(a)), -shift)
                c = cand[order]
                starts = np.flatnonzero(c & ~np.roll(c, 1))
                stops = np.flatnonzero(c & ~np.roll(c, -1))
                best = np.inf
                for i0, i1 in zip(starts, stops):
                    run = order[i0 : i1 + 1]
                    r = run[int(np.argmin(dist[run]))]
                    s = s0[r] + u[r] * seg[r]
                    gap = abs(s - prev) % total
                    gap = min(gap, total - gap)
                    if gap < best:
                        best, k = gap, r
        side = np.sign(d[k, 0] * (p - foot[k])[1] - d[k, 1] * (p - foot[k])[0]) or 1.0
        out_s.append(s0[k] + u[k] * seg[k])
        out_l.append(side * dist[k])
    return np.array(out_s), np.array(out_l)
