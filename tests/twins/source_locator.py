"""Plain NumPy twin of ``estimation.source_locator``'s bank kernels (whole-grid arrays).

Written from (3.49), (3.50) and (2.1): the jet of every candidate at every probe as one
whole-grid expression (zeta floored at C, nothing above the source), the log-likelihood summed
over probes, Bayes' rule in the log domain, and the blur ``T_x P T_y^T`` with the operators of
``GridFilter``.
"""

from __future__ import annotations

import numpy as np
from scipy.special import logsumexp


def update(log_post, gx, gy, z_s, W0, C, rho, mu, probes, readings, sigma):
    """(nx, ny) normalised log posterior after the readings (k,) of probes (k, 3)."""
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    ll = np.zeros(X.shape)
    for (x, y, z), reading in zip(probes, readings):
        zeta = max(z_s - z, C)
        r2 = (x - X) ** 2 + (y - Y) ** 2
        w = -(C / zeta) * W0 * np.exp(-W0 * r2 * rho / (4.0 * zeta * mu)) if z < z_s else 0.0 * X
        ll -= (reading - w) ** 2 / sigma**2
    new = log_post + ll
    return new - logsumexp(new)


def predict(log_post, tx, ty):
    """(nx, ny) normalised log posterior after the blur (cells that underflow keep their log)."""
    top = log_post.max()
    p = tx @ np.exp(log_post - top) @ ty.T
    with np.errstate(divide="ignore"):
        lp = np.where(p > 0, np.log(p) + top, log_post)
    return lp - logsumexp(lp)
