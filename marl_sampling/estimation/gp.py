"""Optimal interpolation of the Gaussian process of section 2.2: mapping error (2.7) and estimate.

Measurements z_d = A(r~_d) + eps_d with E[eps_m eps_l] = sigma~_0 delta_ml. Section 2.2 calls
sigma~_0 "the standard deviation" and then "the variance" of the noise; the matrix
M = C(r~, r~) + sigma~_0 I below (2.7) needs a variance, so ``noise_variance`` here is that
variance (dimensionless: the field has unit prior variance, C(r, r) = 1 in (2.6)). It must be
> 0, which also keeps M positive definite.

* ``mapping_error``: the diagonal of C_e (2.7), 1 - diag(C(q, d) M^-1 C(d, q)), via the Cholesky
  factor of M (``V = L^-1 C(d, q)``, error = 1 - column norms of V squared).
* ``estimate``: A^(q) = mean + C(q, d) M^-1 (z - mean). The text prints M^-1 z; with a known mean
  the innovation is z - mean (the two agree for the zero mean the chapter assumes).
* ``GPMap``: the same mapping error on a fixed spatial grid at a moving time t_now, updated
  incrementally as measurements arrive and go stale (see its docstring).
* ``windowed_errors``: the mapping error on a grid at a sequence of times, each from the
  measurements correlated with it before and after (the end-of-episode figures of Fig. 5.7), one
  ``GPMap`` sliding over them.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
from scipy.linalg.blas import dtrsm
from scipy.linalg.lapack import dpotrf

from marl_sampling._blas import single_blas_thread
from marl_sampling._validation import as_array, finite_scalar, positive
from marl_sampling.fields.covariance import (
    WindowCholesky,
    evaluate_scales,
    jittered_covariance,
    nonstationary_covariance,
    pairwise_se,
    solve_lower,
    temporal_covariance,
)

# Measurements whose temporal correlation C_t(t_now, t_d) with the map time has fallen below this
# are dropped by ``GPMap.drop_stale`` (assumed value): their cross-covariance with the map is
# below 1e-6 of the prior variance, so the mapping error each could still remove is of order
# (1e-6)^2 / noise_variance (1e-10 for a noise variance of 0.01).
CORRELATION_THRESHOLD = 1e-6


def _points(value, name: str) -> np.ndarray:
    return as_array(value, name, (-1, 3))


def _factor(measurement_points, scales, noise_variance) -> np.ndarray:
    M = nonstationary_covariance(measurement_points, measurement_points, scales)  # (2.6)
    M[np.diag_indices_from(M)] += noise_variance  # M = C + sigma~_0 I, below (2.7)
    return sla.cholesky(M, lower=True, check_finite=False)


@single_blas_thread
def mapping_error(query_points, measurement_points, scales, noise_variance) -> np.ndarray:
    """Posterior variance of the field at ``query_points``: the diagonal of C_e, (2.7).

    query_points : (Q, 3) space-time points (x km, y km, t h).
    measurement_points : (D, 3) where the measurements were taken; D = 0 gives the prior, 1.
    scales : a scale function (``marl_sampling.fields.scales``).
    noise_variance : sigma~_0 of section 2.2 as a variance, > 0.

    Returns (Q,) in [0, 1] (unit prior variance); values below 0 by rounding are set to 0.
    """
    q = _points(query_points, "query_points")
    d = _points(measurement_points, "measurement_points")
    noise = positive(noise_variance, "noise_variance")
    evaluate_scales(scales, q[:0])  # a scale function is required here
    if len(d) == 0:
        return np.ones(len(q))
    L = _factor(d, scales, noise)
    K = nonstationary_covariance(d, q, scales)  # C(r~_d, r_q), (D, Q)
    V = sla.solve_triangular(L, K, lower=True, check_finite=False)
    return np.maximum(1.0 - np.einsum("dq,dq->q", V, V), 0.0)  # C(r, r) = 1 in (2.6)


@single_blas_thread
def estimate(
    query_points, measurement_points, values, scales, noise_variance, mean: float = 0.0
) -> np.ndarray:
    """The optimally interpolated field at ``query_points`` (section 2.2), known constant mean.

    A^(q) = mean + sum_d C(q, r~_d) sum_l (M^-1)_dl (z_l - mean). Shapes as in
    ``mapping_error``; ``values`` (D,) are the measurements z_d. Returns (Q,).
    """
    q = _points(query_points, "query_points")
    d = _points(measurement_points, "measurement_points")
    z = as_array(values, "values", (len(d),))
    noise = positive(noise_variance, "noise_variance")
    mu = finite_scalar(mean, "mean")
    evaluate_scales(scales, q[:0])
    if len(d) == 0:
        return np.full(len(q), mu)
    L = _factor(d, scales, noise)
    alpha = sla.cho_solve((L, True), z - mu, check_finite=False)
    return mu + nonstationary_covariance(q, d, scales) @ alpha


class GPMap:
    """The mapping error (2.7) on a spatial grid at time t_now, maintained incrementally.

    grid_xy : (G, 2) km, the map's positions; its time is the ``t_now`` of each query.
    scales : a scale function (``marl_sampling.fields.scales``); sigma_x, sigma_y must depend on
        (x, y) only and tau on t only, as section 2.2 requires.
    noise_variance : sigma~_0 as a variance, > 0.
    correlation_threshold : in (0, 1). ``drop_stale(t_now)`` drops measurements whose temporal
        correlation C_t(t_now, t_d) is below it. Default 1e-6 (assumed, ``CORRELATION_THRESHOLD``).

    Measurements are kept oldest first and must arrive in time order (each batch no earlier than
    the latest time appended before), so stale ones always form the leading block.

    What is kept, and why a step is cheap:

    * the upper Cholesky factor R of M = C(r~, r~) + sigma~_0 I (``fields.covariance.
      WindowCholesky``: M = R^T R with the older part of the window newest first).
      ``append`` extends it by a block (R_12 = R_11^-T M_12, R_22 = chol(M_22 - R_12^T R_12));
      O(k n^2). ``drop_stale`` removes the oldest m: a rank-m update (Givens rotations,
      numerically stable) of the newer part's rows only, and every so often a re-anchoring
      (potrf of the kept window's M, newest first); O(m n^2) at worst, about a third of that on
      average at the default re-anchoring share.
    * C_s(r~_d, grid) for every kept measurement, computed once when it is appended: by the split
      C = C_s C_t of (2.6), the cross-covariance at t_now is C_s(r~_d, grid) C_t(t_d, t_now), so
      a query needs only the n temporal factors, one triangular solve V = R^-T (C_t * C_s) with
      G right-hand sides, and the column norms: error = 1 - sum_d V_dg^2.

    ``error_at`` is exact for the kept set: it equals ``mapping_error(grid at t_now, points,
    scales, noise_variance)`` up to rounding.
    """

    def __init__(
        self,
        grid_xy,
        scales,
        noise_variance,
        correlation_threshold: float = CORRELATION_THRESHOLD,
    ):
        self._grid = as_array(grid_xy, "grid_xy", (-1, 2))
        if len(self._grid) == 0:
            raise ValueError("grid_xy must hold at least one point, got shape (0, 2)")
        self._scales = scales
        self._noise = positive(noise_variance, "noise_variance")
        thr = finite_scalar(correlation_threshold, "correlation_threshold")
        if not 0.0 < thr < 1.0:
            raise ValueError(
                f"correlation_threshold must be in (0, 1), got {correlation_threshold!r}"
            )
        self._threshold = thr
        grid3 = np.column_stack([self._grid, np.zeros(len(self._grid))])
        self._grid_sigma = np.ascontiguousarray(evaluate_scales(scales, grid3)[:, :2])
        self.clear()

    def clear(self) -> None:
        """Forget every measurement."""
        self._pts = np.empty((0, 3))
        self._sc = np.empty((0, 3))
        self._vals = np.empty(0)
        self._factor = WindowCholesky()  # of M, newest-first older part (see the class)
        # C_s(r~_d, grid) of the kept measurements are rows start..start+n of _cs_buf; _work is
        # the scratch for the temporally weighted copy that the triangular solve overwrites.
        self._cs_buf = np.empty((0, len(self._grid)))
        self._work = np.empty((0, len(self._grid)))
        self._start = 0
        self._alpha = None  # (mean, M^-1 (z - mean)) for estimate_at
        self._t_last = -math.inf

    @property
    def _cs(self) -> np.ndarray:
        n = len(self._pts)
        return self._cs_buf[self._start : self._start + n]

    def _reserve(self, k: int) -> None:
        """Room for k more rows of C_s after the kept ones (amortised O(k G) per append)."""
        n = len(self._pts)
        if self._start + n + k <= len(self._cs_buf):
            return
        cap = max(len(self._cs_buf), 2 * (n + k), 64)
        buf = np.empty((cap, len(self._grid)))
        buf[:n] = self._cs
        self._cs_buf = buf
        self._work = np.empty_like(buf)
        self._start = 0

    # ----------------------------------------------------------------------------- accessors
    @property
    def grid_xy(self) -> np.ndarray:
        return self._grid.copy()

    @property
    def points(self) -> np.ndarray:
        """(n, 3) kept measurement points, oldest first."""
        return self._pts.copy()

    @property
    def values(self) -> np.ndarray:
        """(n,) kept measured values (NaN where ``append`` was given none)."""
        return self._vals.copy()

    @property
    def correlation_threshold(self) -> float:
        return self._threshold

    def __len__(self) -> int:
        return len(self._pts)

    # ----------------------------------------------------------------------------- updates
    @single_blas_thread
    def append(self, points, values=None) -> None:
        """Add measurements at ``points`` (k, 3) (x km, y km, t h), optionally their ``values``.

        Times must not precede the latest time appended so far.
        """
        p = _points(points, "points")
        k = len(p)
        if k == 0:
            return
        z = np.full(k, np.nan) if values is None else as_array(values, "values", (k,))
        t_min = float(p[:, 2].min())
        if t_min < self._t_last:
            raise ValueError(
                f"points t = {t_min} h precedes the latest appended time {self._t_last} h "
                "(GPMap needs measurements in time order)"
            )
        sc = evaluate_scales(self._scales, p)
        n = len(self._pts)
        m_nn = jittered_covariance(p, sc, self._noise)  # M of the new block, (2.6) and (2.7)
        r12 = np.empty((0, k))
        if n:
            r12 = self._factor.solve_t(pairwise_se(self._pts, p, self._sc, sc))  # R_11^-T M_12
            m_nn -= r12.T @ r12
        r22, info = dpotrf(m_nn, lower=0, clean=1)
        if info != 0:
            raise np.linalg.LinAlgError("GPMap.append: the new block of M is not positive definite")
        self._factor.extend(r12, r22)
        self._reserve(k)
        row = self._start + n
        self._cs_buf[row : row + k] = pairwise_se(
            p[:, :2], self._grid, sc[:, :2], self._grid_sigma
        )  # C_s(r~_new, grid), (k, G), kept for as long as the measurement is
        self._pts = np.concatenate([self._pts, p])
        self._sc = np.concatenate([self._sc, sc])
        self._vals = np.concatenate([self._vals, z])
        self._alpha = None
        self._t_last = float(p[:, 2].max())

    def temporal_weights(self, t_now) -> np.ndarray:
        """C_t(t_now, t_d) for every kept measurement, (n,)."""
        t = finite_scalar(t_now, "t_now")
        if len(self._pts) == 0:
            return np.empty(0)
        s_now = evaluate_scales(self._scales, np.array([[0.0, 0.0, t]]))
        return pairwise_se(np.array([[t]]), self._pts[:, 2:], s_now[:, 2:], self._sc[:, 2:])[0]

    @single_blas_thread
    def drop_stale(self, t_now) -> int:
        """Drop the leading (oldest) measurements with C_t(t_now, t_d) < the threshold.

        Stops at the first kept measurement at or above it. Returns how many were dropped.
        """
        w = self.temporal_weights(t_now)
        above = w >= self._threshold
        m = int(np.argmax(above)) if above.any() else len(w)
        if m == 0:
            return 0
        if m == len(w):
            t_last = self._t_last
            self.clear()
            self._t_last = t_last
            return m
        self._factor.drop(m, lambda: self._covariance(m))
        self._pts = self._pts[m:].copy()
        self._sc = self._sc[m:].copy()
        self._vals = self._vals[m:].copy()
        self._start += m
        self._alpha = None
        return m

    def _covariance(self, m: int) -> np.ndarray:
        """M of the kept measurements from the m-th on, (n - m, n - m), to re-anchor the factor."""
        return jittered_covariance(self._pts[m:], self._sc[m:], self._noise)

    # ----------------------------------------------------------------------------- queries
    def _whitened(self, t_now) -> np.ndarray:
        """V^T = (C_t * C_s)^T R^-1, (G, n) Fortran order: V = R^-T K, K the cross-covariance."""
        n, f = len(self._pts), self._factor.n_front
        w, cs, B = self.temporal_weights(t_now)[:, None], self._cs, self._work[:n]
        # rows in the factor's order: the older part newest first, then the newer part
        np.multiply(cs[:f][::-1], w[:f][::-1], out=B[:f])
        np.multiply(cs[f:], w[f:], out=B[f:])
        # B.T is (G, n) Fortran order and R.T = L is lower, Fortran order: solve X L^T = B.T in
        # place (X = V^T); neither operand is copied.
        return dtrsm(1.0, self._factor.R.T, B.T, side=1, lower=1, trans_a=1, overwrite_b=1)

    @single_blas_thread
    def error_at(self, t_now) -> np.ndarray:
        """The mapping error (2.7) on the grid at time ``t_now`` h from the kept measurements."""
        if len(self._pts) == 0:
            finite_scalar(t_now, "t_now")
            return np.ones(len(self._grid))
        Vt = self._whitened(t_now)
        return np.maximum(1.0 - np.einsum("gd,gd->g", Vt, Vt), 0.0)

    @single_blas_thread
    def estimate_at(self, t_now, mean: float = 0.0) -> np.ndarray:
        """The optimal interpolation (section 2.2) on the grid at ``t_now`` from kept values."""
        mu = finite_scalar(mean, "mean")
        w = self.temporal_weights(t_now)
        if len(self._pts) == 0:
            return np.full(len(self._grid), mu)
        if np.isnan(self._vals).any():
            raise ValueError("estimate_at needs values for every kept measurement (append values)")
        if self._alpha is None or self._alpha[0] != mu:
            L = self._factor.R.T  # M_pi = L L^T, in the factor's order
            alpha = solve_lower(L, self._factor.solve_t(self._vals - mu), trans=1)
            self._alpha = (mu, self._factor.permute(alpha))  # back to window order
        return mu + (w * self._alpha[1]) @ self._cs


def windowed_errors(
    grid_xy,
    points,
    times,
    scales,
    noise_variance,
    correlation_threshold: float = CORRELATION_THRESHOLD,
) -> np.ndarray:
    """The mapping error (2.7) on ``grid_xy`` at each of ``times``, each from the measurements
    temporally correlated with that time, before or after it: (S, G).

    grid_xy : (G, 2) km. points : (D, 3) measurements (x km, y km, t h) in time order. times :
    (S,) ascending, h. The slice at time t uses every measurement with C_t(t, t_d) >=
    ``correlation_threshold`` (the map's rule, ``GPMap.drop_stale``, applied to both sides).

    Where that set is one run of consecutive measurements (the usual case: C_t falls with
    |t - t_d|), one ``GPMap`` slides over the slices, appending the newly correlated measurements
    and dropping the stale ones, so each measurement's spatial cross-covariance with the grid and
    its share of the Cholesky factor are computed once rather than once per slice. Where it is
    not (a deep enough dip of tau can leave a gap), that slice is computed directly
    (``mapping_error`` on the set). Either way each slice equals ``mapping_error`` on its set up
    to rounding.
    """
    d = _points(points, "points")
    ts = as_array(times, "times", (-1,))
    if np.any(np.diff(ts) < 0.0):
        raise ValueError("times must be ascending")
    if np.any(np.diff(d[:, 2]) < 0.0):
        raise ValueError("points must be in time order")
    gmap = GPMap(grid_xy, scales, noise_variance, correlation_threshold)
    grid = gmap.grid_xy
    out = np.empty((len(ts), len(grid)))
    rho = temporal_covariance(ts, d, scales) if len(d) else np.empty((len(ts), 0))
    end = 0  # the map holds measurements end - len(gmap) ... end - 1
    for s, t in enumerate(ts):
        above = np.flatnonzero(rho[s] >= gmap.correlation_threshold)
        if len(above) == 0:
            out[s] = 1.0
            continue
        first, last = int(above[0]), int(above[-1]) + 1
        if last - first != len(above):  # a gap: not a window
            q = np.column_stack([grid, np.full(len(grid), t)])
            out[s] = mapping_error(q, d[above], scales, noise_variance)
            continue
        if end - len(gmap) > first or end > last:  # the window moved back: start it anew
            gmap.clear()
            end = first
        gmap.append(d[end:last])
        end = last
        gmap.drop_stale(t)  # exactly those before `first`: none of them is correlated
        out[s] = gmap.error_at(t)
    return out
