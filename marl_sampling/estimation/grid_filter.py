"""Recursive Bayesian estimation on a tensor grid of parameters, (2.1)-(2.2), in the log domain.

The parameter vector ``theta`` (d components) lives on the tensor grid ``axes[0] x ... x
axes[d-1]`` (each axis a strictly increasing 1-D array in that parameter's units). The filter
holds the log posterior ``P = log p(theta | z_1..z_k)`` of every grid point (grid-point
probabilities, summing to one, not densities).

Update (2.2). ``update(log_likelihood)`` adds ``log p(z_k | theta)`` at every grid point and
renormalises with log-sum-exp, so ``p(z_k | z_{k-1})`` never has to be formed. The constant of
the likelihood is irrelevant, so the log-likelihood is first shifted by its own maximum: an
uninformative likelihood that underflows to the same huge negative value everywhere (``-1e308``)
then leaves the posterior exactly as it was instead of rounding it flat. Measurements from
several sensors are several updates, or one update with the summed log-likelihood (2.2).

Fallback (never NaN). An update is *rejected*, leaving the posterior untouched and incrementing
``rejected_updates``, when the log-likelihood is ``-inf`` everywhere, or when it is ``-inf``
wherever the posterior is non-zero (the product of (2.2) vanishes everywhere, so ``p(z_k |
z_{k-1}) = 0`` and (2.2) is undefined). A NaN or ``+inf`` in the log-likelihood is a bug in the
caller and raises ``ValueError``.

Predict (2.1). ``predict(process_noise)`` applies the Chapman-Kolmogorov integral (2.1) for a
Gaussian random walk ``theta_k = theta_{k-1} + n``, ``n ~ N(0, diag(s^2))``, with ``s`` in each
axis's units: a separable Gaussian blur of the posterior *probability* (not of its logarithm),
one axis at a time. The mass at grid point ``x_j`` moves to cell ``i`` (the interval between the
midpoints to its neighbours; the end cells extend half a spacing past the end points) with the
probability that ``x_j + n`` lands in that cell,

    T[i, j] = Phi((e_{i+1} - x_j) / s) - Phi((e_i - x_j) / s),

summed over the images of ``x_j`` that the boundary rule gives (``Phi`` the standard normal
distribution function, ``e_i`` the cell edges). Every column of ``T`` sums to one, so predict
conserves mass, and ``s -> 0`` gives the identity. Away from the edges one step adds the variance
``s^2 + Delta^2 / 12`` (``Delta`` the spacing) for ``s >= Delta / 2``; for ``s`` well below
``Delta / 2`` most of a step stays in its cell and the variance added is less than ``s^2`` (0.3
``s^2`` at ``s = Delta / 5``), so choose ``s`` of the order of the spacing or above. Boundary
rules (per axis, ``boundary=``):

* ``"reflect"`` (default): the walk is reflected at the outer cell edges (images of ``x_j``
  mirrored about both edges, repeatedly): mass that would leave the grid folds back in;
* ``"truncate"``: the Gaussian is cut at the outer edges and renormalised for each source point:
  mass near an edge spreads inwards only;
* ``"wrap"``: the axis is periodic (an angle) with period ``n * spacing``; it must be uniformly
  spaced. ``mean()`` uses the circular mean on such an axis.

The probability is ``exp(P - max P)``; a cell whose blurred probability underflows to zero (it
and its neighbours all lay more than ~745 nats below the maximum) keeps its old log value, so
the log posterior never becomes ``-inf`` where it was finite (the mass this adds is below
1e-300 of the total). The posterior is renormalised after the blur. ``predict`` applies each
``T`` with its entries below 1e-16 dropped and its columns renormalised (still mass conserving),
as a sparse matrix when it is banded (a step small against the grid's extent).

This is the process noise that 3.3.3 adds "to avoid probability collapse": without it, a long
run of measurements concentrates all mass on one grid point, from which it cannot move when the
parameters change.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy import sparse
from scipy.special import logsumexp, ndtr

from marl_sampling._validation import as_array

BOUNDARIES = ("reflect", "truncate", "wrap")
# A reflected or periodic random walk whose step std is this many times the axis's extent is
# mixed: one step makes the probability uniform over the axis (see ``transition_matrix``).
UNIFORM_AFTER = 3.0


def _check_axis(value, i: int) -> np.ndarray:
    name = f"GridFilter.axes[{i}]"
    if np.ndim(value) != 1:
        raise ValueError(f"{name} must be a 1-D array of grid values, got {value!r}")
    arr = as_array(value, name, (-1,))
    if arr.size < 1:
        raise ValueError(f"{name} must hold at least one grid value, got an empty array")
    if arr.size > 1 and not np.all(np.diff(arr) > 0):
        raise ValueError(f"{name} must be strictly increasing, got {value!r}")
    return arr


def _cell_edges(x: np.ndarray) -> np.ndarray:
    """Edges (n + 1,) of the cells around grid points ``x``: midpoints, ends half a spacing out."""
    if x.size == 1:
        return np.array([x[0] - 0.5, x[0] + 0.5])
    mid = 0.5 * (x[1:] + x[:-1])
    return np.concatenate(([x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]))


def _uniform_spacing(x: np.ndarray, name: str) -> float:
    if x.size < 2:
        raise ValueError(f"{name} needs at least two points for a periodic ('wrap') axis")
    d = np.diff(x)
    if not np.allclose(d, d[0], rtol=1e-6, atol=0.0):
        raise ValueError(f"{name} must be uniformly spaced for a periodic ('wrap') axis")
    return float(d[0])


def transition_matrix(x, std: float, boundary: str = "reflect") -> np.ndarray:
    """The predict operator (2.1) on one axis: ``T[i, j]`` = P(cell i at k | point j at k - 1).

    ``x`` the grid (n,), ``std`` the random-walk step (units of ``x``, >= 0), ``boundary`` one of
    ``BOUNDARIES`` (see the module docstring). Columns sum to one.
    """
    x = _check_axis(x, 0)
    if boundary not in BOUNDARIES:
        raise ValueError(f"boundary must be one of {BOUNDARIES}, got {boundary!r}")
    std = float(std)
    if not math.isfinite(std) or std < 0.0:
        raise ValueError(f"process_noise must be finite and >= 0, got {std!r}")
    n = x.size
    if std == 0.0 or n == 1:
        return np.eye(n)
    edges = _cell_edges(x)
    lo, hi = edges[0], edges[-1]
    extent = n * _uniform_spacing(x, "axis") if boundary == "wrap" else hi - lo
    if boundary != "truncate" and std >= UNIFORM_AFTER * extent:
        # Mixed: the slowest mode of the reflected (wrapped) walk keeps exp(-(pi std / L)^2 / 2)
        # (exp(-(2 pi std / L)^2 / 2)) of itself, below 1e-19 here. Every source point lands in
        # a cell with the probability of its width; and the images below stay few.
        width = np.diff(edges) if boundary == "reflect" else np.full(n, 1.0)
        return np.repeat((width / width.sum())[:, None], n, axis=1)
    if boundary == "wrap":
        period = n * _uniform_spacing(x, "axis")
        edges = x[0] - 0.5 * period / n + np.arange(n + 1) * (period / n)
        m = int(math.ceil(8.0 * std / period)) + 1
        images = x[None, :] + period * np.arange(-m, m + 1)[:, None]  # (2m + 1, n)
    elif boundary == "reflect":
        width = hi - lo
        m = int(math.ceil(8.0 * std / (2.0 * width))) + 1
        shifts = 2.0 * width * np.arange(-m, m + 1)[:, None]
        images = np.concatenate((x[None, :] + shifts, (2.0 * lo - x)[None, :] + shifts))
    else:
        images = x[None, :]
    cdf = ndtr((edges[:, None, None] - images[None, :, :]) / std)  # (n + 1, images, n)
    t = np.sum(cdf[1:] - cdf[:-1], axis=1)  # (n, n): cell i, source j
    # Renormalise each column: exact for "truncate" (the definition), and removes the
    # far-image remainder (< 1e-15) for the others.
    return t / np.sum(t, axis=0, keepdims=True)


class GridFilter:
    """Recursive Bayes filter (2.1)-(2.2) on the tensor grid ``axes``, log domain.

    axes : sequence of d strictly increasing 1-D arrays, the grid of each parameter.
    log_prior : log prior on the grid, shape ``shape`` (or flat (G,)), up to a constant; ``-inf``
        allowed where the prior vanishes (not everywhere); default ``None``: uniform.
    boundary : predict's boundary rule, one string for all axes or one per axis (``"reflect"``,
        ``"truncate"``, ``"wrap"``), default ``"reflect"``; see the module docstring.
    process_noise : default random-walk std of ``predict()`` per axis (axis units), a scalar for
        all or a sequence of d; ``None`` (default) or 0: no blur.

    Attributes: ``n_updates`` (accepted updates), ``rejected_updates`` (updates ignored by the
    fallback of the module docstring), ``n_predicts``.
    """

    def __init__(
        self,
        axes: Sequence,
        log_prior=None,
        *,
        boundary: str | Sequence[str] = "reflect",
        process_noise=None,
    ):
        if isinstance(axes, np.ndarray) and axes.ndim == 1:
            axes = [axes]
        try:
            axes = list(axes)
        except TypeError:
            raise ValueError(
                f"GridFilter.axes must be a sequence of 1-D arrays, got {axes!r}"
            ) from None
        if not axes:
            raise ValueError("GridFilter.axes must hold at least one axis, got none")
        self.axes = tuple(_check_axis(a, i) for i, a in enumerate(axes))
        for a in self.axes:
            a.setflags(write=False)
        self.shape = tuple(a.size for a in self.axes)
        self.ndim = len(self.axes)
        self.size = int(np.prod(self.shape))
        if isinstance(boundary, str):
            boundary = (boundary,) * self.ndim
        boundary = tuple(boundary)
        if len(boundary) != self.ndim or any(b not in BOUNDARIES for b in boundary):
            raise ValueError(
                f"GridFilter.boundary must be one of {BOUNDARIES} or a sequence of {self.ndim} "
                f"of them, got {boundary!r}"
            )
        for i, b in enumerate(boundary):
            if b == "wrap":
                _uniform_spacing(self.axes[i], f"GridFilter.axes[{i}]")
        self.boundary = boundary
        self.process_noise = self._noise(process_noise, "GridFilter.process_noise")
        self._transitions: dict = {}
        self._points = None
        self.reset(log_prior)

    # ------------------------------------------------------------------ state

    def reset(self, log_prior=None) -> None:
        """Restart from ``log_prior`` (default uniform); zero the counters."""
        if log_prior is None:
            lp = np.full(self.shape, -math.log(self.size))
        else:
            lp = self._log_array(log_prior, "log_prior")
            top = np.max(lp)
            if top == -np.inf:
                raise ValueError("log_prior must be finite somewhere, got -inf everywhere")
            lp = lp - (top + logsumexp(lp - top))
        self._log_post = lp
        self.n_updates = 0
        self.rejected_updates = 0
        self.n_predicts = 0

    @property
    def log_posterior(self) -> np.ndarray:
        """The normalised log posterior, shape ``shape`` (a read-only view)."""
        v = self._log_post.view()
        v.setflags(write=False)
        return v

    def grid_points(self) -> np.ndarray:
        """All grid points as a (G, d) array, C order (the last axis varies fastest)."""
        if self._points is None:
            mesh = np.meshgrid(*self.axes, indexing="ij")
            pts = np.stack([m.ravel() for m in mesh], axis=1)
            pts.setflags(write=False)
            self._points = pts
        return self._points

    # ------------------------------------------------------------------ (2.2)

    def update(self, log_likelihood: np.ndarray | Callable) -> bool:
        """Assimilate one measurement (2.2): add ``log_likelihood`` and renormalise.

        ``log_likelihood`` is an array of shape ``shape`` (or flat (G,)), or a callable taking
        ``grid_points()`` (G, d) and returning (G,). Returns ``True`` if accepted, ``False`` if
        the fallback of the module docstring ignored it (``rejected_updates`` counts those).
        """
        if callable(log_likelihood):
            log_likelihood = log_likelihood(self.grid_points())
        ll = self._log_array(log_likelihood, "log_likelihood")
        top = np.max(ll)
        if top == -np.inf:
            self.rejected_updates += 1
            return False
        new = self._log_post + (ll - top)
        peak = np.max(new)
        if peak == -np.inf:
            self.rejected_updates += 1
            return False
        self._log_post = new - (peak + logsumexp(new - peak))
        self.n_updates += 1
        return True

    # ------------------------------------------------------------------ (2.1)

    def predict(self, process_noise=None) -> None:
        """Blur the posterior by a Gaussian random walk (2.1); see the module docstring.

        ``process_noise``: std per axis (axis units), a scalar for all axes or a sequence of d
        (0 or ``None`` entries: no blur on that axis); default ``None``: the constructor's.
        """
        noise = self.process_noise if process_noise is None else self._noise(process_noise)
        if noise is None or not any(noise):
            return
        top = np.max(self._log_post)
        p = np.exp(self._log_post - top)
        for axis, std in enumerate(noise):
            if std == 0.0 or self.shape[axis] == 1:
                continue
            p = self._blur(axis, std, p)
        with np.errstate(divide="ignore"):
            lp = np.log(p) + top
        lp = np.where(p > 0.0, lp, self._log_post)
        peak = np.max(lp)
        self._log_post = lp - (peak + logsumexp(lp - peak))
        self.n_predicts += 1

    def transition_matrix(self, axis: int, std: float) -> np.ndarray:
        """The predict operator of ``axis`` for step ``std`` (see ``transition_matrix``), as
        ``predict`` applies it: entries below 1e-16 dropped and the columns renormalised."""
        op = self._operator(self._axis(axis), std)
        return op.toarray() if sparse.issparse(op) else np.array(op)

    def _operator(self, axis: int, std: float):
        """Cached operator of one axis: a CSR matrix when banded (small std), else dense."""
        key = (axis, float(std))
        op = self._transitions.get(key)
        if op is None:
            t = transition_matrix(self.axes[axis], std, self.boundary[axis])
            t[t < 1e-16] = 0.0
            t /= np.sum(t, axis=0, keepdims=True)
            if np.count_nonzero(t) < 0.25 * t.size:
                op = sparse.csr_array(t)
            else:
                op = t
                op.setflags(write=False)
            if len(self._transitions) > 32:
                self._transitions.clear()
            self._transitions[key] = op
        return op

    def _blur(self, axis: int, std: float, p: np.ndarray) -> np.ndarray:
        """Apply the operator of ``axis`` to the probability array ``p`` along that axis."""
        op = self._operator(axis, std)
        moved = np.moveaxis(p, axis, 0)
        flat = moved.reshape(moved.shape[0], -1)
        out = op @ flat
        return np.moveaxis(np.asarray(out).reshape(moved.shape), 0, axis)

    # ------------------------------------------------------------------ summaries

    def posterior(self) -> np.ndarray:
        """Grid-point probabilities, shape ``shape``, summing to one."""
        p = np.exp(self._log_post)
        return p / p.sum()

    def marginal(self, axis: int) -> np.ndarray:
        """Marginal probabilities (n_axis,) of parameter ``axis``, summing to one."""
        axis = self._axis(axis)
        others = tuple(i for i in range(self.ndim) if i != axis)
        return np.sum(self.posterior(), axis=others)

    def map(self) -> np.ndarray:
        """The maximum a posteriori grid point (d,) (the first one if several tie)."""
        idx = np.unravel_index(int(np.argmax(self._log_post)), self.shape)
        return np.array([a[i] for a, i in zip(self.axes, idx)])

    def mean(self) -> np.ndarray:
        """Posterior mean (d,); on a ``"wrap"`` axis the circular mean, inside the axis's period."""
        out = np.empty(self.ndim)
        for i, a in enumerate(self.axes):
            m = self.marginal(i)
            if self.boundary[i] == "wrap":
                period = a.size * (a[1] - a[0])
                ang = 2.0 * np.pi * (a - a[0]) / period
                c = math.atan2(float(m @ np.sin(ang)), float(m @ np.cos(ang)))
                start = a[0] - 0.5 * (a[1] - a[0])
                out[i] = start + (a[0] + c * period / (2.0 * np.pi) - start) % period
            else:
                out[i] = float(m @ a)
        return out

    def entropy(self) -> float:
        """Shannon entropy of the grid-point probabilities, nats (``log G`` when flat)."""
        p = self.posterior()
        nz = p > 0
        return float(-np.sum(p[nz] * np.log(p[nz])))

    # ------------------------------------------------------------------ checks

    def _axis(self, axis) -> int:
        if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)):
            raise ValueError(f"axis must be an integer, got {axis!r}")
        if not -self.ndim <= axis < self.ndim:
            raise ValueError(f"axis must be in [-{self.ndim}, {self.ndim}), got {axis!r}")
        return int(axis) % self.ndim

    def _log_array(self, value, name: str) -> np.ndarray:
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape == (self.size,) and self.ndim > 1:
            arr = arr.reshape(self.shape)
        if arr.shape != self.shape:
            raise ValueError(
                f"{name} must have shape {self.shape} or ({self.size},), got {arr.shape}"
            )
        bad = np.isnan(arr) | (arr == np.inf)
        if np.any(bad):
            i = tuple(int(v) for v in np.argwhere(bad)[0])
            raise ValueError(f"{name} has an invalid value {arr[i]} at index {i} (NaN or +inf)")
        return arr

    def _noise(self, value, name: str = "process_noise"):
        if value is None:
            return None
        arr = np.asarray(value, dtype=np.float64)
        if arr.ndim == 0:
            arr = np.full(self.ndim, arr)
        if arr.shape != (self.ndim,):
            raise ValueError(f"{name} must be a scalar or have {self.ndim} entries, got {value!r}")
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        return tuple(float(v) for v in arr)
