"""Plain NumPy twins of ``marl_sampling.fields.covariance`` and ``marl_sampling.estimation.gp``.

Written from the formulas of section 2.2, not from the kernels:

* ``covariance_matrix_form``: (2.6) with 3 x 3 matrices, determinants and inverses, as printed;
* ``covariance``: (2.6) in its per-axis factorised form, whole-array NumPy (the fast baseline);
* ``mapping_error_dense``: the diagonal of C_e in (2.7) with a dense solve of M;
* ``full_recompute_error``: what a step costs without the incremental map: scales, (2.6) for
  M and for the grid-measurement cross-covariance, Cholesky of M, one triangular solve;
* ``chol_update``: the factor that ``chol_update_upper`` updates, refactorised from scratch;
* ``windowed_errors_direct``: each slice of ``windowed_errors`` from its own correlated set,
  factorised from scratch (what ``gp_coverage_v0`` computed at the end of an episode before).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla


def scale_triples(scales, points):
    """(n, 3) array of (sigma_x, sigma_y, tau) from a scale function."""
    sx, sy, tau = scales(np.asarray(points, dtype=np.float64))
    return np.column_stack([sx, sy, tau])


def covariance_matrix_form(points_a, points_b, scales, exponent=0.5):
    """(2.6) with Sigma = diag(sx^2, sy^2, tau^2) as 3 x 3 matrices; ``exponent`` multiplies the
    quadratic form (0.5 as printed, 1 for section 2.2's 1/e reading)."""
    a = np.asarray(points_a, dtype=np.float64)
    b = np.asarray(points_b, dtype=np.float64)
    Sa = np.einsum("ni,ij->nij", scale_triples(scales, a) ** 2, np.eye(3))  # (n, 3, 3)
    Sb = np.einsum("mi,ij->mij", scale_triples(scales, b) ** 2, np.eye(3))
    avg = 0.5 * (Sa[:, None] + Sb[None])  # (n, m, 3, 3)
    r = a[:, None, :] - b[None, :, :]  # (n, m, 3)
    quad = np.einsum("nmi,nmi->nm", r, np.linalg.solve(avg, r[..., None])[..., 0])
    pref = (
        np.linalg.det(Sa)[:, None] ** 0.25
        * np.linalg.det(Sb)[None, :] ** 0.25
        / np.sqrt(np.linalg.det(avg))
    )
    return pref * np.exp(-exponent * quad)


def factor(ca, cb, sa, sb):
    """prod over the columns k of sqrt(2 sa sb / (sa^2 + sb^2)) exp(-d^2 / (sa^2 + sb^2))."""
    s2 = sa[:, None, :] ** 2 + sb[None, :, :] ** 2
    d2 = (ca[:, None, :] - cb[None, :, :]) ** 2
    pref = np.prod(2.0 * sa[:, None, :] * sb[None, :, :] / s2, axis=2)
    return np.sqrt(pref) * np.exp(-np.sum(d2 / s2, axis=2))


def covariance(points_a, points_b, scales):
    """(2.6), factorised per axis, whole-array NumPy."""
    a = np.asarray(points_a, dtype=np.float64)
    b = np.asarray(points_b, dtype=np.float64)
    return factor(a, b, scale_triples(scales, a), scale_triples(scales, b))


def spatial(points_a, points_b, scales):
    a = np.asarray(points_a, dtype=np.float64)
    b = np.asarray(points_b, dtype=np.float64)
    return factor(
        a[:, :2], b[:, :2], scale_triples(scales, a)[:, :2], scale_triples(scales, b)[:, :2]
    )


def temporal(points_a, points_b, scales):
    a = np.asarray(points_a, dtype=np.float64)
    b = np.asarray(points_b, dtype=np.float64)
    return factor(
        a[:, 2:], b[:, 2:], scale_triples(scales, a)[:, 2:], scale_triples(scales, b)[:, 2:]
    )


def mapping_error_dense(query, measured, scales, noise_variance):
    """diag C_e of (2.7): 1 - diag(C(q, d) M^-1 C(d, q)), M = C(d, d) + noise I, dense solve."""
    query = np.asarray(query, dtype=np.float64)
    measured = np.asarray(measured, dtype=np.float64)
    if len(measured) == 0:
        return np.ones(len(query))
    M = covariance_matrix_form(measured, measured, scales) + noise_variance * np.eye(len(measured))
    K = covariance_matrix_form(measured, query, scales)  # (D, Q)
    prior = np.diag(covariance_matrix_form(query, query, scales))
    return prior - np.einsum("dq,dq->q", K, np.linalg.solve(M, K))


def estimate_dense(query, measured, values, scales, noise_variance, mean=0.0):
    """The optimally interpolated field of section 2.2 with a known constant mean."""
    M = covariance_matrix_form(measured, measured, scales) + noise_variance * np.eye(len(measured))
    K = covariance_matrix_form(query, measured, scales)
    return mean + K @ np.linalg.solve(M, np.asarray(values, dtype=np.float64) - mean)


def full_recompute_error(query, measured, scales, noise_variance):
    """One step of the mapping error without the incremental map (the benchmark baseline)."""
    M = covariance(measured, measured, scales)
    M[np.diag_indices_from(M)] += noise_variance
    L = sla.cholesky(M, lower=True, check_finite=False)
    K = covariance(measured, query, scales)  # (D, Q)
    V = sla.solve_triangular(L, K, lower=True, check_finite=False)
    return 1.0 - np.einsum("dq,dq->q", V, V)


def chol_update(R, X):
    """Upper Cholesky factor of R^T R + X^T X, refactorised from scratch."""
    R = np.asarray(R, dtype=np.float64)
    X = np.asarray(X, dtype=np.float64)
    return np.linalg.cholesky(R.T @ R + X.T @ X).T


def windowed_errors_direct(grid_xy, points, times, scales, noise_variance, threshold):
    """Per slice: the measurements with C_t(t, t_d) >= threshold, the full (2.7) on them."""
    grid_xy = np.asarray(grid_xy, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    out = []
    for t in times:
        q = np.column_stack([grid_xy, np.full(len(grid_xy), t)])
        rho = temporal(q[:1], points, scales)[0]
        near = points[rho >= threshold]
        out.append(full_recompute_error(q, near, scales, noise_variance) if len(near) else 1.0)
    return np.array([np.broadcast_to(e, len(grid_xy)) for e in out])
