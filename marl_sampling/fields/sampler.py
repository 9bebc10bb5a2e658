"""A ground-truth realisation of the zero-mean, unit-variance Gaussian process of (2.6), drawn
lazily: only where and when it is measured.

Each call ``sample(points)`` draws the field at the new batch of points from the Gaussian
conditional on the field values drawn before, f_new | f_past ~ N(mu, S) with

    mu = C(new, past) C(past, past)^-1 f_past,
    S  = C(new, new) - C(new, past) C(past, past)^-1 C(past, new),           C of (2.6),

so a sequence of batches is one draw of the process at all of their points. To keep the cost
bounded, past draws are forgotten for good, oldest first: the leading run of past draws whose
temporal correlation C_t(t_new, t_past) with every new time is at most ``window``. Everything
still correlated above ``window`` is kept, so with the default ``window = 1e-6`` (assumed) the
draw is exact up to cross-covariances of 1e-6 of the prior. Batches must come in time order for
that to hold, which is checked.

Cost: the upper Cholesky factor R of C(past, past) + nugget I and the whitened values
u = R^-T f_past are kept (``fields.covariance.WindowCholesky``, whose row order puts the older
past newest first). A batch of k points extends R by a block (the new diagonal block is the
factor of S + nugget I, which is also what draws f_new = mu + R_22^T xi, so u_new = xi) and
forgetting m draws is a rank-m update of the newer past's rows or, every so often, a
refactorisation of the kept past's covariance: O(k n^2 + m n^2) per batch for n kept draws.

Numerics: the latent draws are noise free, and nearby points of the squared-exponential field
make C(past, past) nearly singular. A nugget of 1e-10 (``NUGGET``, assumed; variance units, i.e.
1e-10 of the prior variance) is added to its diagonal. Where S + nugget I is still not positive
definite by rounding, its negative eigenvalues are clipped to zero for the draw.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dpotrf

from marl_sampling._blas import single_blas_thread
from marl_sampling._validation import as_array, finite_scalar, non_negative
from marl_sampling.fields.covariance import (
    WindowCholesky,
    evaluate_scales,
    jittered_covariance,
    pairwise_se,
    solve_lower,
)

WINDOW = 1e-6  # temporal-correlation threshold for forgetting past draws (assumed)
NUGGET = 1e-10  # diagonal jitter of the latent covariance, variance units (assumed)


def _upper_factor(a: np.ndarray) -> np.ndarray | None:
    """Upper Cholesky factor of ``a`` (LAPACK potrf directly: these blocks are small), or None
    if ``a`` is not positive definite."""
    R, info = dpotrf(a, lower=0, clean=1)
    return R if info == 0 else None


class FieldSampler:
    """Sequential ground truth of the GP with covariance (2.6), zero mean and unit variance.

    scales : a scale function (``marl_sampling.fields.scales``).
    noise_variance : variance of the additive measurement noise, >= 0 (0: none). The same
        sigma~_0 as in ``estimation.gp``; ``sample(..., noisy=True)`` adds it.
    window : temporal-correlation threshold in (0, 1); past draws are forgotten oldest first
        while their C_t(t_new, t_past) is at most ``window`` for every new time. Default 1e-6
        (assumed).
    rng : ``numpy.random.Generator``, the only source of randomness.
    """

    def __init__(self, scales, noise_variance=0.0, window: float = WINDOW, rng=None):
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"FieldSampler.rng must be a numpy.random.Generator, got {rng!r}")
        evaluate_scales(scales, np.empty((0, 3)), "FieldSampler.scales")
        self._scales = scales
        self._noise = non_negative(noise_variance, "FieldSampler.noise_variance")
        w = finite_scalar(window, "FieldSampler.window")
        if not 0.0 < w < 1.0:
            raise ValueError(f"FieldSampler.window must be in (0, 1), got {window!r}")
        self._window = w
        self._rng = rng
        self._pts = np.empty((0, 3))
        self._sc = np.empty((0, 3))
        self._vals = np.empty(0)
        self._factor = WindowCholesky()  # of C(past, past) + nugget I (R^T R, its own order)
        self._u = np.empty(0)  # R^-T f_past, in the factor's order
        self._t_last = -math.inf

    @property
    def points(self) -> np.ndarray:
        """(n, 3) past draws still conditioned on, oldest first."""
        return self._pts.copy()

    @property
    def values(self) -> np.ndarray:
        """(n,) latent (noise-free) field values at ``points``."""
        return self._vals.copy()

    @property
    def noise_variance(self) -> float:
        return self._noise

    def _forget(self, p: np.ndarray, sc: np.ndarray) -> None:
        """Drop the leading past draws that no new time is correlated with (above window)."""
        ct = pairwise_se(p[:, 2:], self._pts[:, 2:], sc[:, 2:], self._sc[:, 2:])  # C_t
        keep = ct.max(axis=0) > self._window
        m = int(np.argmax(keep)) if keep.any() else len(keep)
        if m == 0:
            return
        self._factor.drop(m, lambda: self._covariance(m))
        self._pts, self._sc, self._vals = self._pts[m:], self._sc[m:], self._vals[m:]
        self._u = self._factor.solve_t(self._vals) if len(self._vals) else np.empty(0)

    def _covariance(self, m: int) -> np.ndarray:
        """C(past, past) + nugget I of the past draws from the m-th on (to re-anchor the factor)."""
        return jittered_covariance(self._pts[m:], self._sc[m:], NUGGET)

    @single_blas_thread
    def sample(self, points, noisy: bool = True) -> np.ndarray:
        """The field at ``points`` (k, 3) (x km, y km, t h), plus N(0, noise_variance) noise if
        ``noisy``. The batch's times must not precede any earlier batch's. Returns (k,).
        """
        p = as_array(points, "points", (-1, 3))
        k = len(p)
        if k == 0:
            return np.empty(0)
        t_min = float(p[:, 2].min())
        if t_min < self._t_last:
            raise ValueError(
                f"points t = {t_min} h precedes an earlier batch at {self._t_last} h "
                "(FieldSampler draws in time order)"
            )
        sc = evaluate_scales(self._scales, p, "FieldSampler.scales")
        if len(self._pts):
            self._forget(p, sc)
        n = len(self._pts)
        s_nn = jittered_covariance(p, sc, NUGGET)  # C(new, new) + nugget I, (2.6)
        mean, r12 = np.zeros(k), np.empty((0, k))
        if n:
            r12 = self._factor.solve_t(pairwise_se(self._pts, p, self._sc, sc))  # R^-T C(p, n)
            mean = r12.T @ self._u  # C(n, p) C(p, p)^-1 f_past
            s_nn -= r12.T @ r12  # S + nugget I
        s_nn = 0.5 * (s_nn + s_nn.T)
        xi = self._rng.standard_normal(k)
        r22 = _upper_factor(s_nn)
        if r22 is not None:
            f = mean + r22.T @ xi
        else:  # rounding made S indefinite: clip its spectrum for the draw
            w, U = np.linalg.eigh(s_nn - NUGGET * np.eye(k))
            f = mean + U @ (np.sqrt(np.maximum(w, 0.0)) * xi)
            w_c = np.maximum(w, 0.0) + NUGGET
            r22 = _upper_factor((U * w_c) @ U.T)
            if r22 is None:
                raise np.linalg.LinAlgError("FieldSampler: conditional covariance not positive")
            xi = solve_lower(np.asfortranarray(r22.T), f - mean)
        self._factor.extend(r12, r22)
        self._u = np.concatenate([self._u, xi])  # R^-T f: the new block's whitened values are xi
        self._pts = np.concatenate([self._pts, p])
        self._sc = np.concatenate([self._sc, sc])
        self._vals = np.concatenate([self._vals, f])
        self._t_last = float(p[:, 2].max())
        if noisy and self._noise > 0.0:
            return f + math.sqrt(self._noise) * self._rng.standard_normal(k)
        return f.copy()
