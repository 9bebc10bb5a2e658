"""The nonstationary squared-exponential covariance (2.6) and its space-time split.

For points r_i = (x_i, y_i, t_i) (km, km, h) with Sigma(r) = diag(sigma_x^2, sigma_y^2, tau^2)
(section 2.2), (2.6) reads

    C(r_i, r_j) = |Sigma_i|^(1/4) |Sigma_j|^(1/4) / |(Sigma_i + Sigma_j)/2|^(1/2)
                  * exp(-1/2 (r_i - r_j)^T ((Sigma_i + Sigma_j)/2)^-1 (r_i - r_j)).     (2.6)

With a diagonal Sigma both the determinant ratio and the quadratic form split over the axes:

    C = prod_{a in x, y, t} sqrt(2 s_ia s_ja / (s_ia^2 + s_ja^2)) exp(-d_a^2 / (s_ia^2 + s_ja^2)),

d_a the separation along axis a and s_a its scale. Because sigma_x, sigma_y depend on (x, y)
only and tau on t only, C = C_s(x_i, y_i; x_j, y_j) * C_t(t_i; t_j) (section 2.2): the x and y
factors make ``spatial_covariance``, the t factor ``temporal_covariance``. C(r, r) = 1, so the
field has unit prior variance.

The 1/2 of (2.6). Section 2.2 says the decorrelation scales are "the separations at which the
covariance function evaluates to 1/e", and (5.4) writes both its exponents without the 1/2
(exp[-r^T Sigma-bar^-1 r] = exp[-R^T R], unit scales in R); with the 1/2 printed in (2.6), C falls
to e^(-1/2) at one scale (constant scales) and to 1/e only at sqrt(2) scales. The two readings,
``COVARIANCE_FORMS``:

* ``"printed"``: (2.6) as printed, exp(-d^2 / (s_i^2 + s_j^2)) per axis (the functions below);
* ``"one_over_e"``: section 2.2's words and (5.4), exp(-2 d^2 / (s_i^2 + s_j^2)) per axis.

The prefactor sqrt(2 s_i s_j / (s_i^2 + s_j^2)) does not change when both scales are multiplied
by one factor, so the second is the first with every scale divided by sqrt(2), exactly:
``covariance_scales(scales, "one_over_e")`` is that scale function (``ScaledScales``), and the
functions below evaluate either reading. docs/fig5_7_regime.md weighs the readings against the
text's numbers.

``scales`` is a scale-function object (``marl_sampling.fields.scales``: ``scales(points (n, 3))
-> (sigma_x, sigma_y, tau)``) or a pair ``(scales_a, scales_b)`` of precomputed triples
``(sigma_x (n,), sigma_y (n,), tau (n,))`` for ``points_a`` and ``points_b``. Every scale value
is checked (finite, > 0).

The pairwise product runs in one numba kernel, ``se_kernel``, over flat ``(n, k)`` coordinate and
scale arrays (k = 3 for C, 2 for C_s, 1 for C_t); its NumPy twin is ``tests/twins/gp.py``.

Helpers on Cholesky factors of covariance matrices close the module, shared by the windowed
sampler (``fields.sampler``) and the incremental map (``estimation.gp``): ``solve_lower``, the
rank-k update kernel ``chol_update_upper`` (twin: ``tests/twins/gp.chol_update``) and
``WindowCholesky``, the factor of a first-in-first-out window built on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.linalg.blas import dtrsm, dtrsv
from scipy.linalg.lapack import dpotrf

from marl_sampling._blas import single_blas_thread
from marl_sampling._validation import as_array, one_of, positive

COVARIANCE_FORMS = ("printed", "one_over_e")  # the first is the default (module docstring)


@njit(cache=True)
def se_kernel(coords_a, coords_b, scales_a, scales_b, out):
    """out[i, j] = prod_a sqrt(2 s_ia s_jb / (s_ia^2 + s_jb^2)) exp(-d^2 / (s_ia^2 + s_jb^2)).

    coords_a (n, k), scales_a (n, k); coords_b (m, k), scales_b (m, k); out (n, m). The factor of
    (2.6) over the k axes given (x, y: km; t: h), as in the module docstring.
    """
    n = coords_a.shape[0]
    m = coords_b.shape[0]
    k = coords_a.shape[1]
    for i in range(n):
        for j in range(m):
            pref = 1.0
            expo = 0.0
            for a in range(k):
                sa = scales_a[i, a]
                sb = scales_b[j, a]
                s2 = sa * sa + sb * sb
                d = coords_a[i, a] - coords_b[j, a]
                pref *= 2.0 * sa * sb / s2
                expo += d * d / s2
            out[i, j] = math.sqrt(pref) * math.exp(-expo)


def pairwise_se(coords_a, coords_b, scales_a, scales_b) -> np.ndarray:
    """The (n, m) factor of (2.6) over the k axes of ``coords`` (n, k) with ``scales`` (n, k).

    No input checks beyond shapes: the public functions below check and call this.
    """
    ca = np.ascontiguousarray(coords_a, dtype=np.float64)
    cb = np.ascontiguousarray(coords_b, dtype=np.float64)
    sa = np.ascontiguousarray(scales_a, dtype=np.float64)
    sb = np.ascontiguousarray(scales_b, dtype=np.float64)
    if ca.ndim != 2 or ca.shape != sa.shape or cb.shape != sb.shape or ca.shape[1] != cb.shape[1]:
        raise ValueError(
            f"pairwise_se: coordinates {ca.shape}, {cb.shape} and scales {sa.shape}, {sb.shape} "
            "must be (n, k), (m, k), (n, k), (m, k)"
        )
    out = np.empty((ca.shape[0], cb.shape[0]))
    se_kernel(ca, cb, sa, sb, out)
    return out


def jittered_covariance(coords, scales, jitter: float) -> np.ndarray:
    """``pairwise_se(coords, coords, scales, scales)`` plus ``jitter`` on its diagonal: the M =
    C + sigma~_0 I below (2.7) of a set of measurements, or a latent covariance plus a nugget."""
    out = pairwise_se(coords, coords, scales, scales)
    out[np.diag_indices_from(out)] += jitter
    return out


def check_scale_values(values, n: int, name: str) -> np.ndarray:
    """``(sigma_x, sigma_y, tau)`` for n points as an (n, 3) array; each finite and > 0."""
    try:
        sx, sy, tau = values
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a triple (sigma_x, sigma_y, tau) of arrays, got {type(values)}"
        ) from None
    out = np.empty((n, 3))
    for col, (label, v) in enumerate((("sigma_x", sx), ("sigma_y", sy), ("tau", tau))):
        arr = np.asarray(v, dtype=np.float64)
        if arr.shape != (n,):
            raise ValueError(f"{name} {label} must have shape ({n},), got {arr.shape}")
        bad = ~(np.isfinite(arr) & (arr > 0.0))
        if np.any(bad):
            i = int(np.argmax(bad))
            raise ValueError(f"{name} {label}[{i}] = {arr[i]} must be positive and finite")
        out[:, col] = arr
    return out


def evaluate_scales(scales, points, name: str = "scales") -> np.ndarray:
    """Call the scale function at ``points`` (n, 3) and return the checked (n, 3) array."""
    if not callable(scales):
        raise ValueError(f"{name} must be a scale function, got {scales!r}")
    return check_scale_values(scales(points), len(points), name)


def _scale_pair(scales, points_a, points_b) -> tuple[np.ndarray, np.ndarray]:
    if callable(scales):
        return evaluate_scales(scales, points_a), evaluate_scales(scales, points_b)
    if isinstance(scales, (tuple, list)) and len(scales) == 2:
        return (
            check_scale_values(scales[0], len(points_a), "scales[0]"),
            check_scale_values(scales[1], len(points_b), "scales[1]"),
        )
    raise ValueError(
        "scales must be a scale function or a pair (scales_a, scales_b) of "
        f"(sigma_x, sigma_y, tau) triples, got {scales!r}"
    )


@dataclass(frozen=True)
class ScaledScales:
    """The scale function ``scales`` with every scale (sigma_x, sigma_y, tau) times ``factor``."""

    scales: object
    factor: float

    def __post_init__(self):
        object.__setattr__(self, "factor", positive(self.factor, "ScaledScales.factor"))

    def __call__(self, points):
        return tuple(np.asarray(v, dtype=np.float64) * self.factor for v in self.scales(points))


def covariance_scales(scales, form: str = COVARIANCE_FORMS[0]):
    """The scale function that gives (2.6) in the reading ``form`` (``COVARIANCE_FORMS``, module
    docstring) when passed to this module's functions: ``scales`` itself for ``"printed"``,
    ``ScaledScales(scales, 1 / sqrt(2))`` for ``"one_over_e"``."""
    one_of(form, "covariance", COVARIANCE_FORMS)
    return scales if form == "printed" else ScaledScales(scales, 1.0 / math.sqrt(2.0))


def nonstationary_covariance(points_a, points_b, scales) -> np.ndarray:
    """C(r_i, r_j) of (2.6) for ``points_a`` (n, 3) and ``points_b`` (m, 3), (x km, y km, t h).

    Returns (n, m), dimensionless (unit prior variance: C(r, r) = 1).
    """
    a = as_array(points_a, "points_a", (-1, 3))
    b = as_array(points_b, "points_b", (-1, 3))
    sa, sb = _scale_pair(scales, a, b)
    return pairwise_se(a, b, sa, sb)


def _spatial_points(points, name: str) -> np.ndarray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 2 and arr.shape[1] == 2:
        arr = np.column_stack([arr, np.zeros(len(arr))])
    return as_array(arr, name, (-1, 3))


def _temporal_points(points, name: str) -> np.ndarray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim == 1:
        arr = np.column_stack([np.zeros((len(arr), 2)), arr])
    return as_array(arr, name, (-1, 3))


def spatial_covariance(points_a, points_b, scales) -> np.ndarray:
    """C_s(x_i, y_i; x_j, y_j), the (x, y) factor of (2.6): (n, m).

    points : (n, 3) space-time points or (n, 2) positions, km (any t column is ignored; a scale
    function is called with t = 0 for (n, 2) input, which is harmless because sigma_x, sigma_y
    depend on (x, y) only).
    """
    a = _spatial_points(points_a, "points_a")
    b = _spatial_points(points_b, "points_b")
    sa, sb = _scale_pair(scales, a, b)
    return pairwise_se(a[:, :2], b[:, :2], sa[:, :2], sb[:, :2])


def temporal_covariance(points_a, points_b, scales) -> np.ndarray:
    """C_t(t_i; t_j), the t factor of (2.6): (n, m).

    points : (n, 3) space-time points or (n,) times, h (a scale function is called at x = y = 0
    for times alone, harmless because tau depends on t only).
    """
    a = _temporal_points(points_a, "points_a")
    b = _temporal_points(points_b, "points_b")
    sa, sb = _scale_pair(scales, a, b)
    return pairwise_se(a[:, 2:], b[:, 2:], sa[:, 2:], sb[:, 2:])


@single_blas_thread
def solve_lower(L: np.ndarray, b: np.ndarray, trans: int = 0) -> np.ndarray:
    """L^-1 b (``trans=1``: L^-T b) for lower-triangular L and b (n,) or (n, k).

    On one BLAS thread: OpenBLAS's threaded level-3 solve cost milliseconds of thread wake-up
    per call on these few right-hand sides on a busy two-core machine. There, trsm (level 3)
    beat a trsv per column by 3.4x at n = 784, k = 8 and 8x at n = 1,568, k = 32 (a factor
    larger than the cache, which trsv streams once per column).
    ``L`` should be Fortran ordered (``R.T`` of a C-ordered upper factor is), or it is copied.
    """
    if b.ndim == 1:
        return dtrsv(L, b, lower=1, trans=trans)
    return dtrsm(1.0, L, b, lower=1, trans_a=trans)


@njit(cache=True)
def chol_update_upper(R, X):
    """In place: R <- the upper Cholesky factor of R^T R + X^T X (a rank-k update).

    R (n, n) upper triangular with a positive diagonal; X (k, n), overwritten. Column j applies,
    for each of the k rows of X, the rotation that zeroes X[r, j] against R[j, j] (the classical
    rank-one update, the k rotations fused so that row j of R stays in cache).
    """
    n = R.shape[0]
    k = X.shape[0]
    for j in range(n):
        for r in range(k):
            xj = X[r, j]
            if xj == 0.0:
                continue
            rjj = R[j, j]
            h = math.hypot(rjj, xj)
            c = h / rjj
            s = xj / rjj
            inv_c = 1.0 / c
            R[j, j] = h
            for i in range(j + 1, n):
                rji = (R[j, i] + s * X[r, i]) * inv_c
                X[r, i] = c * X[r, i] - s * rji
                R[j, i] = rji


REANCHOR_FRACTION = 0.35  # re-anchor once the newer part is this share of the window (measured)


class WindowCholesky:
    """Upper Cholesky factor of the covariance of a first-in-first-out window of points: points
    join at the newest end (``extend``), leave from the oldest (``drop``), each in O(k n_B^2).

    Dropping the oldest rows of a factor of M (in time order) is a rank-m update of everything
    after them, O(m n^2) Givens work for a window of n: the cost of a GP map's step at long
    windows. Here the factor is of M in the order pi = (F newest to oldest, then B oldest to
    newest), F the older part of the window and B the newer: the oldest points are the last rows
    of F, so dropping them updates only the rows of B (``chol_update_upper`` on B's block, its
    size n_B), and new points join after B as in any Cholesky extension. Once B holds more than
    ``reanchor`` of the window (or a drop reaches into B), the window is *re-anchored*: factored
    anew (LAPACK potrf) in newest-first order from its covariance, all of it in F. With k points
    joining and leaving per step, the Givens work falls from 3 k n^2 per step to about
    k (reanchor n)^2, for one level-3 factorisation every reanchor n / k steps. If that
    factorisation fails by rounding (a nearly singular M), the drop is done by the update instead.

    ``reanchor=None`` never re-anchors: every drop is the rank-m update of the time-ordered
    factor (the plain method, kept as the reference of the tests and benchmarks).

    ``order`` maps factor rows to window positions (0 = oldest); it is its own inverse, so
    ``permute`` takes window order to factor order and back. M_pi = R^T R.
    """

    def __init__(self, reanchor: float | None = REANCHOR_FRACTION):
        if reanchor is not None and not 0.0 < reanchor <= 1.0:
            raise ValueError(f"reanchor must be in (0, 1] or None, got {reanchor!r}")
        self.reanchor = None if reanchor is None else float(reanchor)
        self.clear()

    def clear(self) -> None:
        self.R = np.empty((0, 0))
        self.n_front = 0  # |F|: factor rows 0 .. n_front - 1 are window positions n_front - 1 .. 0

    def __len__(self) -> int:
        return self.R.shape[0]

    @property
    def order(self) -> np.ndarray:
        """(n,) the window position of each factor row."""
        f = self.n_front
        return np.concatenate([np.arange(f - 1, -1, -1), np.arange(f, len(self))])

    def permute(self, a: np.ndarray) -> np.ndarray:
        """``a`` (n, ...) from window order to factor order (or back: the map is an involution)."""
        f = self.n_front
        return a if f == 0 else np.concatenate([a[:f][::-1], a[f:]])

    def solve_t(self, b: np.ndarray) -> np.ndarray:
        """R^-T b_pi for b (n,) or (n, k) in window order: the whitened cross-covariance."""
        if len(self) == 0:
            return np.empty(np.shape(b))
        return solve_lower(self.R.T, self.permute(b))

    def extend(self, r12: np.ndarray, r22: np.ndarray) -> None:
        """Append k points after the newest: r12 = ``solve_t`` of their cross-covariance with the
        window (n, k), r22 the upper factor (k, k) of their Schur complement."""
        n, k = len(self), len(r22)
        R = np.empty((n + k, n + k))
        R[:n, :n] = self.R
        R[:n, n:] = r12
        R[n:, :n] = 0.0
        R[n:, n:] = r22
        self.R = R

    def drop(self, m: int, covariance) -> None:
        """Remove the m oldest points. ``covariance()`` returns the (n - m, n - m) covariance of
        the points kept, in window order; it is called only to re-anchor."""
        n, f = len(self), self.n_front
        if m <= 0:
            return
        if m >= n:
            self.clear()
            return
        if self.reanchor is not None and (m > f or n - f > self.reanchor * (n - m)):
            c = np.asarray(covariance(), dtype=np.float64)
            R, info = dpotrf(c[::-1, ::-1], lower=0, clean=1)
            if info == 0:
                self.R, self.n_front = R, n - m
                return
        # the m oldest sit at factor rows f - m .. f - 1 (m <= f) or 0 .. m - 1 (m > f)
        lo, hi = (f - m, f) if m <= f else (0, m)
        tail = np.ascontiguousarray(self.R[hi:, hi:])
        chol_update_upper(tail, np.ascontiguousarray(self.R[lo:hi, hi:]))
        R = np.empty((n - m, n - m))
        R[:lo, :lo] = self.R[:lo, :lo]
        R[:lo, lo:] = self.R[:lo, hi:]
        R[lo:, :lo] = 0.0
        R[lo:, lo:] = tail
        self.R, self.n_front = R, max(f - m, 0)
