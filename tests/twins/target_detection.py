"""Plain NumPy twin of ``envs.target_detection.footprint_evidence`` (whole-grid masks)."""

import numpy as np


def footprint_evidence(P, lo, dx, centres, radii, scale):
    B, n, _ = P.shape
    centre = lo + (np.arange(n) + 0.5) * dx
    X, Y = np.meshgrid(centre, centre, indexing="ij")
    out = np.empty(centres.shape[:2])
    for b in range(B):
        evidence = np.clip(P[b] * scale, 0.0, 1.0)
        for i in range(centres.shape[1]):
            cx, cy = centres[b, i]
            inside = (X - cx) ** 2 + (Y - cy) ** 2 <= radii[b, i] ** 2
            if inside.any():
                out[b, i] = evidence[inside].mean()
            else:
                x, y = (np.clip(np.floor((v - lo) / dx), 0, n - 1).astype(int) for v in (cx, cy))
                out[b, i] = evidence[x, y]
    return out
