"""The transformation to a locally stationary field, section 5.3, (5.4)–(5.21).

The r-domain holds space-time points r = (x km, y km, t h); the R-domain points R = (X, Y, T),
in which the field has unit decorrelation scales (sigma_X = sigma_Y = tau_T = 1, the text's
choice). Spatial scales depend on (x, y) and tau on t only (section 2.2), so the spatial map
(X, Y)(x, y) and the temporal map T(t) are separate.

Coupled scales, 5.3.1. Nodes of a regular ``nx`` x ``ny`` lattice over the r-domain's bounds,
joined to their four nearest neighbours. For an edge from node i to its forward neighbour j,

    d_ij^2 = 2 (x_i - x_j)^2 / (sigma_xi^2 + sigma_xj^2)
             + 2 (y_i - y_j)^2 / (sigma_yi^2 + sigma_yj^2)
             + ln[ (sigma_xi^2 + sigma_xj^2) / (2 sigma_xi sigma_xj)
                   * (sigma_yi^2 + sigma_yj^2) / (2 sigma_yi sigma_yj) ],                   (5.5)

the R-domain separation that makes (5.4) hold between the two nodes. (5.5) is what (5.4) gives
when both of its exponents carry the 1/2 of (2.6) as printed (this package's covariance): then
the log of the prefactor enters without a 1/2, as printed. The edge keeps its r-domain direction
phi_ij (docs/ARCHITECTURE.md's reading of (5.7)–(5.9), whose printed tan(.) of a ratio and
(1 + ratio)^-1 factors are a slip): d_X,ij = d_ij cos phi_ij, d_Y,ij = d_ij sin phi_ij. On the
4-neighbour lattice an x-edge thus asks X_j - X_i = d_ij, Y_j - Y_i = 0 and a y-edge the converse.
With B the (nodes x edges) incidence matrix (B[j, e] = +1, B[i, e] = -1), B^T X = d_X,
B^T Y = d_Y (5.11) are solved in the least-squares sense (5.12)–(5.13): B B^T (the lattice's
graph Laplacian) is singular (X is defined up to a translation), so one node is pinned: the node
nearest the r-origin is fixed at R = (x_p / sigma_x, y_p / sigma_y) (the origin when it is a node,
which is where the analytic (5.19)–(5.20) puts it too) and the reduced sparse system is solved
with ``scipy.sparse.linalg.spsolve``. Time uses the same construction on a 1-D lattice of
``n_times`` nodes, (5.6), (5.10), (5.14); a path graph's least squares is exact.

Decoupled scales, 5.3.2: sigma_x = sigma_x(x), sigma_y = sigma_y(y). Theorem 5.3.2 gives the
continuum limit X(x) = int_0^x dx' / sigma_x(x'), Y(y) likewise, T(t) = int_0^t dt' / tau(t')
(5.19)–(5.21); ``decoupled_transform`` evaluates these integrals (trapezoid rule on a grid
``substeps`` times finer than the lattice) at the lattice nodes, after checking that the scales
really are decoupled (``ValueError`` otherwise). A slip in the proof: the log term of (5.16) does
not vanish in the limit; ln((s_i^2 + s_j^2) / (2 s_i s_j)) = (s' dx)^2 / (2 s^2) + O(dx^3) is of
the same order as the first term, so the lattice (5.16) tends to dX/dx = sqrt(1 + s'^2 / 2) / s,
not 1 / s. The two agree where the scale varies slowly (|s'| << 1; 4.5 % at most for the default
dip of ``DipScales``, |s'| <= 0.43); the analytic form implements (5.19)–(5.21) as printed (the
form Theorem 5.4.2 needs), and ``tests/coverage/test_coverage_transform.py`` checks both limits.

Both produce a ``LatticeTransform``: the mapped nodes of a regular r-lattice. Between nodes the
map is bilinear on each r-cell (``forward``, with its ``jacobian``). The inverse is the lookup on
the mapped lattice that the text describes ("a uniform grid is created in the r-domain and mapped
to the R-domain ... trajectories ... are mapped back by interpolating this grid"): a query R is
located in the mapped quadrilaterals (candidate cells from a k-d tree of the mapped cell
centres) and the bilinear map of that cell is inverted by Newton's method, so that
``inverse(forward(r)) = r`` to rounding inside the lattice. Outside the mapped lattice the
inverse raises ``ValueError`` (or returns NaN, ``outside="nan"``); ``forward`` extrapolates the
edge cells linearly.

Theorem 5.3.1's conditions, checked by ``check_invertible`` (``coupled_transform`` calls it):
existence needs positive scales (checked on every evaluation); invertibility asks that the
derivatives of d_X,ij, d_Y,ij, d_T,ij with respect to the node coordinates be positive. On the
4-neighbour lattice d_X of an x-edge does not depend on the nodes' y to first order (and the
printed "d/dx_i > 0 and d/dx_j > 0" cannot both hold for a difference), so the condition is read
as: every edge length grows strictly when either end moves away from the other along the edge
(d is a strictly increasing function of the separation, the proof's "strictly increasing").
In addition the solved lattice must not fold: every mapped cell keeps its orientation (positive
signed area), which is what the bilinear inverse needs. A violation raises ``ValueError`` naming
the condition and where it fails.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.integrate import cumulative_trapezoid
from scipy.sparse.linalg import spsolve
from scipy.spatial import cKDTree

from marl_sampling._validation import as_array, finite_scalar, positive_int
from marl_sampling.fields.covariance import evaluate_scales

LATTICE_SHAPE = (41, 41)  # nodes of the r-lattice (assumed: 0.25 km on the default 10 km square)
TIME_NODE_SPACING_H = 0.25  # default spacing of the time lattice, h (assumed: one env step)
SUBSTEPS = 16  # integration points per lattice interval of the analytic transform (assumed)
NEWTON_ITERATIONS = 30
INSIDE_TOL = 1e-9  # bilinear coordinates within [-tol, 1 + tol] are inside a cell
CANDIDATE_CELLS = 12  # mapped cells tried per inverse query before giving up


# --------------------------------------------------------------------------------- lattice graph
def incidence_matrix(nx: int, ny: int) -> tuple[sp.csr_matrix, np.ndarray]:
    """The (nx ny, n_edges) incidence matrix B of the 4-neighbour lattice and its edges (m, 2).

    Node (i, j) (i along x, j along y) has index i ny + j. Edges run from a node to its forward
    neighbour (x-edges first, then y-edges); B[j, e] = +1 at the edge's head and -1 at its tail,
    so (B^T X)_e = X_head - X_tail, the left-hand side of (5.11).
    """
    idx = np.arange(nx * ny).reshape(nx, ny)
    tails = np.concatenate([idx[:-1, :].ravel(), idx[:, :-1].ravel()])
    heads = np.concatenate([idx[1:, :].ravel(), idx[:, 1:].ravel()])
    m = len(tails)
    rows = np.concatenate([heads, tails])
    cols = np.concatenate([np.arange(m), np.arange(m)])
    vals = np.concatenate([np.ones(m), -np.ones(m)])
    B = sp.csr_matrix((vals, (rows, cols)), shape=(nx * ny, m))
    return B, np.column_stack([tails, heads])


def _log_ratio(si: np.ndarray, sj: np.ndarray) -> np.ndarray:
    """ln((s_i^2 + s_j^2) / (2 s_i s_j)) >= 0, the prefactor term of (5.5)–(5.6)."""
    return np.log((si * si + sj * sj) / (2.0 * si * sj))


def spatial_edge_lengths(xy_i, xy_j, scales_i, scales_j) -> np.ndarray:
    """d_ij of (5.5) for node pairs: xy (m, 2) km, scales (m, 2) = (sigma_x, sigma_y) km."""
    dx = xy_j[:, 0] - xy_i[:, 0]
    dy = xy_j[:, 1] - xy_i[:, 1]
    sxi, syi = scales_i[:, 0], scales_i[:, 1]
    sxj, syj = scales_j[:, 0], scales_j[:, 1]
    d2 = (
        2.0 * dx * dx / (sxi * sxi + sxj * sxj)
        + 2.0 * dy * dy / (syi * syi + syj * syj)
        + _log_ratio(sxi, sxj)
        + _log_ratio(syi, syj)
    )
    return np.sqrt(d2)


def temporal_edge_lengths(t_i, t_j, tau_i, tau_j) -> np.ndarray:
    """d_T,ij of (5.6)/(5.10): sqrt(2 (t_i - t_j)^2 / (tau_i^2 + tau_j^2) + ln(...))."""
    dt = t_j - t_i
    return np.sqrt(2.0 * dt * dt / (tau_i * tau_i + tau_j * tau_j) + _log_ratio(tau_i, tau_j))


def _least_squares(B: sp.csr_matrix, d: np.ndarray, pin: int, value: float) -> np.ndarray:
    """The solution of B^T X = d, (5.12)–(5.14), with X[pin] = value (B B^T is a Laplacian)."""
    L = (B @ B.T).tocsr()
    rhs = B @ d
    keep = np.ones(L.shape[0], dtype=bool)
    keep[pin] = False
    # X = value + Z: L Z = rhs - L (value 1) = rhs (the constant is in the null space)
    Lr = L[keep][:, keep].tocsc()
    out = np.empty(L.shape[0])
    out[pin] = 0.0
    out[keep] = spsolve(Lr, rhs[keep]) if Lr.shape[0] else np.empty(0)
    return out + value


# --------------------------------------------------------------------------------- the transform
@dataclass(frozen=True, eq=False)
class LatticeTransform:
    """The r -> R map on a regular r-lattice (see the module docstring).

    x_nodes (nx,), y_nodes (ny,) : the r-lattice, km, increasing and evenly spaced.
    X, Y : (nx, ny) mapped node coordinates (R units: one local decorrelation scale).
    t_nodes (nt,), T (nt,) : the time lattice, h, and its image.
    method : ``"coupled"`` (5.12)–(5.14) or ``"decoupled"`` (5.19)–(5.21).
    """

    x_nodes: np.ndarray
    y_nodes: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    t_nodes: np.ndarray
    T: np.ndarray
    method: str

    def __post_init__(self):
        nx, ny = len(self.x_nodes), len(self.y_nodes)
        if nx < 2 or ny < 2 or self.X.shape != (nx, ny) or self.Y.shape != (nx, ny):
            raise ValueError(
                f"LatticeTransform needs X, Y of shape ({nx}, {ny}) with nx, ny >= 2, got "
                f"{self.X.shape}, {self.Y.shape}"
            )
        if len(self.t_nodes) < 2 or self.T.shape != self.t_nodes.shape:
            raise ValueError("LatticeTransform needs at least two time nodes and T of their shape")
        if np.any(np.diff(self.T) <= 0):
            raise ValueError("LatticeTransform: T must increase strictly with t")
        grid = np.stack([self.X, self.Y], axis=-1)
        object.__setattr__(self, "_grid", grid)
        object.__setattr__(self, "_hx", float(self.x_nodes[1] - self.x_nodes[0]))
        object.__setattr__(self, "_hy", float(self.y_nodes[1] - self.y_nodes[0]))
        object.__setattr__(self, "_tree", None)

    # ----------------------------------------------------------------------------- geometry
    @property
    def shape(self) -> tuple[int, int]:
        return self.X.shape

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the r-lattice, km."""
        return (
            float(self.x_nodes[0]),
            float(self.x_nodes[-1]),
            float(self.y_nodes[0]),
            float(self.y_nodes[-1]),
        )

    def boundary(self) -> np.ndarray:
        """The R-domain boundary (Table 5.1, step 1): the lattice's outer ring of nodes mapped,
        counterclockwise, (m, 2), first node not repeated."""
        g = self._grid
        ring = np.concatenate([g[:-1, 0], g[-1, :-1], g[:0:-1, -1], g[0, :0:-1]])
        return ring.copy()

    def cell_areas(self) -> np.ndarray:
        """Signed areas (nx - 1, ny - 1) of the mapped cells (positive: orientation kept)."""
        g = self._grid
        p00, p10, p11, p01 = g[:-1, :-1], g[1:, :-1], g[1:, 1:], g[:-1, 1:]
        d1, d2 = p11 - p00, p01 - p10
        return 0.5 * (d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0])

    # ----------------------------------------------------------------------------- forward
    def _locate(self, xy: np.ndarray):
        nx, ny = self.shape
        fx = (xy[:, 0] - self.x_nodes[0]) / self._hx
        fy = (xy[:, 1] - self.y_nodes[0]) / self._hy
        # np.minimum/np.maximum: np.clip's overhead dominated this small, hot call
        i = np.minimum(np.maximum(np.floor(fx).astype(np.intp), 0), nx - 2)
        j = np.minimum(np.maximum(np.floor(fy).astype(np.intp), 0), ny - 2)
        return i, j, fx - i, fy - j

    def _corners(self, i, j):
        g = self._grid
        return g[i, j], g[i + 1, j], g[i + 1, j + 1], g[i, j + 1]

    def forward(self, xy) -> np.ndarray:
        """R = (X, Y) of r-positions ``xy`` (n, 2) km: bilinear on the r-lattice's cells."""
        return self.forward_jacobian(xy, jacobian=False)[0]

    def jacobian(self, xy) -> np.ndarray:
        """dR/dr (n, 2, 2) at ``xy`` (n, 2) km: rows (X, Y), columns (x, y), R units per km."""
        return self.forward_jacobian(xy)[1]

    def forward_jacobian(self, xy, jacobian: bool = True):
        """(R (n, 2), dR/dr (n, 2, 2) or None) at ``xy`` (n, 2) km, from one cell lookup."""
        p = as_array(xy, "xy", (-1, 2))
        i, j, u, v = self._locate(p)
        p00, p10, p11, p01 = self._corners(i, j)
        u, v = u[:, None], v[:, None]
        R = (1 - u) * (1 - v) * p00 + u * (1 - v) * p10 + u * v * p11 + (1 - u) * v * p01
        if not jacobian:
            return R, None
        d_du = (1 - v) * (p10 - p00) + v * (p11 - p01)
        d_dv = (1 - u) * (p01 - p00) + u * (p11 - p10)
        return R, np.stack([d_du / self._hx, d_dv / self._hy], axis=-1)

    # ----------------------------------------------------------------------------- inverse
    def _cell_tree(self):
        if self._tree is None:
            g = self._grid
            centres = 0.25 * (g[:-1, :-1] + g[1:, :-1] + g[1:, 1:] + g[:-1, 1:])
            object.__setattr__(self, "_tree", cKDTree(centres.reshape(-1, 2)))
        return self._tree

    def _invert_cells(self, R: np.ndarray, i: np.ndarray, j: np.ndarray):
        """Newton's method for the bilinear coordinates (u, v) of R in cells (i, j)."""
        p00, p10, p11, p01 = self._corners(i, j)
        a, b, c = p10 - p00, p01 - p00, p11 - p10 - p01 + p00
        u = np.full(len(R), 0.5)
        v = np.full(len(R), 0.5)
        for _ in range(NEWTON_ITERATIONS):
            res = p00 + a * u[:, None] + b * v[:, None] + c * (u * v)[:, None] - R
            ju = a + c * v[:, None]
            jv = b + c * u[:, None]
            det = ju[:, 0] * jv[:, 1] - ju[:, 1] * jv[:, 0]
            det = np.where(np.abs(det) > 1e-300, det, 1e-300)
            du = (res[:, 0] * jv[:, 1] - res[:, 1] * jv[:, 0]) / det
            dv = (ju[:, 0] * res[:, 1] - ju[:, 1] * res[:, 0]) / det
            u, v = np.clip(u - du, -2.0, 3.0), np.clip(v - dv, -2.0, 3.0)
            if max(np.abs(du).max(initial=0.0), np.abs(dv).max(initial=0.0)) < 1e-13:
                break
        return u, v

    def inverse(self, XY, outside: str = "raise") -> np.ndarray:
        """r = (x, y) km of R-positions ``XY`` (n, 2): the lookup on the mapped lattice.

        outside : ``"raise"`` (default) raises ``ValueError`` for a point outside the mapped
            lattice; ``"nan"`` returns NaN there.
        """
        if outside not in ("raise", "nan"):
            raise ValueError(f"outside must be 'raise' or 'nan', got {outside!r}")
        R = as_array(XY, "XY", (-1, 2))
        n = len(R)
        out = np.full((n, 2), np.nan)
        if n == 0:
            return out
        nyc = self.shape[1] - 1
        k = min(CANDIDATE_CELLS, (self.shape[0] - 1) * nyc)
        _, cand = self._cell_tree().query(R, k=k)
        cand = cand.reshape(n, k)
        todo = np.arange(n)
        for c in range(k):
            cells = cand[todo, c]
            i, j = cells // nyc, cells % nyc
            u, v = self._invert_cells(R[todo], i, j)
            ok = (u >= -INSIDE_TOL) & (u <= 1 + INSIDE_TOL) & (v >= -INSIDE_TOL)
            ok &= v <= 1 + INSIDE_TOL
            hit = todo[ok]
            out[hit, 0] = self.x_nodes[i[ok]] + u[ok] * self._hx
            out[hit, 1] = self.y_nodes[j[ok]] + v[ok] * self._hy
            todo = todo[~ok]
            if len(todo) == 0:
                break
        if len(todo) and outside == "raise":
            raise ValueError(
                f"inverse: {len(todo)} point(s) lie outside the mapped lattice, e.g. R = "
                f"{tuple(R[todo[0]])}"
            )
        return out

    # ----------------------------------------------------------------------------- time
    def forward_time(self, t) -> np.ndarray:
        """T(t), piecewise linear between the time nodes (extrapolated at the ends)."""
        t = np.asarray(t, dtype=np.float64)
        return self._interp(t, self.t_nodes, self.T)

    def inverse_time(self, T) -> np.ndarray:
        """t(T), the inverse of ``forward_time``."""
        T = np.asarray(T, dtype=np.float64)
        return self._interp(T, self.T, self.t_nodes)

    def time_rate(self, t) -> np.ndarray:
        """dT/dt (1/h) at ``t``: the slope of the time lattice's segment holding t."""
        t = np.asarray(t, dtype=np.float64)
        k = np.clip(np.searchsorted(self.t_nodes, t, side="right") - 1, 0, len(self.t_nodes) - 2)
        return (self.T[k + 1] - self.T[k]) / (self.t_nodes[k + 1] - self.t_nodes[k])

    @staticmethod
    def _interp(q, xp, fp):
        k = np.clip(np.searchsorted(xp, q, side="right") - 1, 0, len(xp) - 2)
        w = (q - xp[k]) / (xp[k + 1] - xp[k])
        return fp[k] + w * (fp[k + 1] - fp[k])


# --------------------------------------------------------------------------------- builders
def _nodes(bounds, shape, time_range, n_times):
    if len(bounds) != 4:
        raise ValueError(f"bounds must be (x_min, x_max, y_min, y_max) km, got {bounds!r}")
    x0, x1, y0, y1 = (finite_scalar(b, f"bounds[{k}]") for k, b in enumerate(bounds))
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"bounds must have x_max > x_min and y_max > y_min, got {bounds!r}")
    if len(shape) != 2:
        raise ValueError(f"shape must be (nx, ny), got {shape!r}")
    nx, ny = (positive_int(s, "shape") for s in shape)
    if nx < 2 or ny < 2:
        raise ValueError(f"shape must be at least (2, 2), got {shape!r}")
    t0, t1 = (finite_scalar(b, "time_range") for b in time_range)
    if not t1 > t0:
        raise ValueError(f"time_range must have t_end > t_start, got {time_range!r}")
    if n_times is None:
        n_times = max(2, int(math.ceil((t1 - t0) / TIME_NODE_SPACING_H)) + 1)
    nt = positive_int(n_times, "n_times")
    if nt < 2:
        raise ValueError(f"n_times must be at least 2, got {n_times!r}")
    return np.linspace(x0, x1, nx), np.linspace(y0, y1, ny), np.linspace(t0, t1, nt)


def _spatial_scales(scales, x, y, t0) -> np.ndarray:
    """(nx, ny, 2) sigma_x, sigma_y at the lattice nodes (at time t0: they depend on x, y only)."""
    X, Y = np.meshgrid(x, y, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, t0)])
    return evaluate_scales(scales, pts)[:, :2].reshape(len(x), len(y), 2)


def _tau(scales, t) -> np.ndarray:
    pts = np.column_stack([np.zeros((len(t), 2)), t])
    return evaluate_scales(scales, pts)[:, 2]


def _pin_index(values: np.ndarray) -> int:
    return int(np.argmin(np.abs(values)))


def coupled_transform(
    scales,
    bounds,
    shape=LATTICE_SHAPE,
    time_range=(0.0, 24.0),
    n_times=None,
    check: bool = True,
) -> LatticeTransform:
    """The numerical transform (5.12)–(5.14) for coupled scales sigma_x(x, y), sigma_y(x, y).

    scales : a scale function (``marl_sampling.fields.scales``).
    bounds : (x_min, x_max, y_min, y_max) km of the r-domain (a rectangle; Fig. 5.3's square).
    shape : lattice nodes (nx, ny). Default (41, 41) (assumed).
    time_range : (t_start, t_end) h. Default (0, 24), the env's episode (assumed).
    n_times : time nodes; default one every 0.25 h (assumed).
    check : run ``check_invertible`` (Theorem 5.3.1) and raise ``ValueError`` on a violation.
    """
    x, y, t = _nodes(bounds, shape, time_range, n_times)
    nx, ny = len(x), len(y)
    sig = _spatial_scales(scales, x, y, t[0]).reshape(-1, 2)
    Xn, Yn = np.meshgrid(x, y, indexing="ij")
    xy = np.column_stack([Xn.ravel(), Yn.ravel()])
    B, edges = incidence_matrix(nx, ny)
    tail, head = edges[:, 0], edges[:, 1]
    d = spatial_edge_lengths(xy[tail], xy[head], sig[tail], sig[head])  # (5.5)
    rel = xy[head] - xy[tail]
    # the edge keeps its r-domain direction (docs/ARCHITECTURE.md)
    phi = np.arctan2(rel[:, 1], rel[:, 0])
    pin = _pin_index(np.hypot(xy[:, 0], xy[:, 1]))
    X = _least_squares(B, d * np.cos(phi), pin, xy[pin, 0] / sig[pin, 0])  # (5.12)
    Y = _least_squares(B, d * np.sin(phi), pin, xy[pin, 1] / sig[pin, 1])  # (5.13)
    tau = _tau(scales, t)
    Bt, _ = incidence_matrix(len(t), 1)
    dT = temporal_edge_lengths(t[:-1], t[1:], tau[:-1], tau[1:])  # (5.10)
    pt = _pin_index(t)
    T = _least_squares(Bt, dT, pt, t[pt] / tau[pt])  # (5.14)
    out = LatticeTransform(x, y, X.reshape(nx, ny), Y.reshape(nx, ny), t, T, "coupled")
    if check:
        check_invertible(out, scales)
    return out


def _cumulative_inverse_scale(nodes: np.ndarray, scale_of, substeps: int) -> np.ndarray:
    """int_0^u du' / s(u') at each node (trapezoid on a grid ``substeps`` finer, through 0)."""
    lo, hi = min(nodes[0], 0.0), max(nodes[-1], 0.0)
    h = float(nodes[-1] - nodes[0]) / ((len(nodes) - 1) * substeps)
    g = np.union1d(np.linspace(lo, hi, int(math.ceil((hi - lo) / h)) + 1), [0.0])
    F = cumulative_trapezoid(1.0 / scale_of(g), g, initial=0.0)
    return np.interp(nodes, g, F) - np.interp(0.0, g, F)


def decoupled_transform(
    scales,
    bounds,
    shape=LATTICE_SHAPE,
    time_range=(0.0, 24.0),
    n_times=None,
    substeps: int = SUBSTEPS,
) -> LatticeTransform:
    """The analytic transform (5.19)–(5.21) of Theorem 5.3.2 for decoupled scales.

    Arguments as ``coupled_transform``; ``substeps`` integration points per lattice interval
    (default 16, assumed). Raises ``ValueError`` if sigma_x varies with y or sigma_y with x on
    the lattice (relative tolerance 1e-9): the theorem does not apply.
    """
    x, y, t = _nodes(bounds, shape, time_range, n_times)
    sub = positive_int(substeps, "substeps")
    sig = _spatial_scales(scales, x, y, t[0])
    for axis, name, along in ((0, "sigma_x", "y"), (1, "sigma_y", "x")):
        s = sig[..., axis]
        ref = s[:, :1] if axis == 0 else s[:1, :]
        spread = float(np.max(np.abs(s - ref) / ref))
        if spread > 1e-9:
            raise ValueError(
                f"decoupled_transform: {name} varies with {along} (relative spread {spread:.3g}); "
                "the scales are coupled, use coupled_transform (Theorem 5.3.2 needs "
                "sigma_x(x), sigma_y(y))"
            )
    ym, xm = float(np.mean(y)), float(np.mean(x))

    def sigma_x_of(u):
        pts = np.column_stack([u, np.full(len(u), ym), np.full(len(u), t[0])])
        return evaluate_scales(scales, pts)[:, 0]

    def sigma_y_of(u):
        pts = np.column_stack([np.full(len(u), xm), u, np.full(len(u), t[0])])
        return evaluate_scales(scales, pts)[:, 1]

    def tau_of(u):
        return _tau(scales, u)

    Xa = _cumulative_inverse_scale(x, sigma_x_of, sub)  # (5.19)
    Ya = _cumulative_inverse_scale(y, sigma_y_of, sub)  # (5.20)
    T = _cumulative_inverse_scale(t, tau_of, sub)  # (5.21)
    X, Y = np.meshgrid(Xa, Ya, indexing="ij")
    return LatticeTransform(x, y, X, Y, t, T, "decoupled")


# --------------------------------------------------------------------------------- Theorem 5.3.1
def check_invertible(transform: LatticeTransform, scales, rel_step: float = 1e-4) -> None:
    """Theorem 5.3.1's invertibility conditions (module docstring); ``ValueError`` if violated.

    Every lattice edge's length (5.5) (or (5.6) for time) must grow strictly when either end is
    moved away from the other along the edge (central idea of the proof: d strictly increasing),
    tested by finite differences of ``rel_step`` times the lattice spacing; and every mapped
    cell must have positive signed area (the lattice does not fold).
    """
    x, y, t = transform.x_nodes, transform.y_nodes, transform.t_nodes
    nx, ny = len(x), len(y)
    Xn, Yn = np.meshgrid(x, y, indexing="ij")
    xy = np.column_stack([Xn.ravel(), Yn.ravel()])
    _, edges = incidence_matrix(nx, ny)
    tail, head = xy[edges[:, 0]], xy[edges[:, 1]]
    unit = head - tail
    step = rel_step * np.linalg.norm(unit, axis=1, keepdims=True)
    unit = unit / np.linalg.norm(unit, axis=1, keepdims=True)

    def lengths(a, b):
        pa = np.column_stack([a, np.full(len(a), t[0])])
        pb = np.column_stack([b, np.full(len(b), t[0])])
        sa, sb = evaluate_scales(scales, pa)[:, :2], evaluate_scales(scales, pb)[:, :2]
        return spatial_edge_lengths(a, b, sa, sb)

    d0 = lengths(tail, head)
    for moved, a, b in (
        ("head", tail, head + step * unit),
        ("tail", tail - step * unit, head),
    ):
        bad = lengths(a, b) <= d0
        if np.any(bad):
            e = int(np.argmax(bad))
            raise ValueError(
                "Theorem 5.3.1: the transform is not invertible: the edge length d_ij of (5.5) "
                f"does not grow when its {moved} moves away along the edge from "
                f"({tail[e, 0]:.4g}, {tail[e, 1]:.4g}) to ({head[e, 0]:.4g}, {head[e, 1]:.4g}) "
                "km (the scales change too fast for the lattice spacing)"
            )
    tau = _tau(scales, t)
    dt = rel_step * np.diff(t)
    d_t = temporal_edge_lengths(t[:-1], t[1:], tau[:-1], tau[1:])
    tau_up = _tau(scales, t[1:] + dt)
    tau_dn = _tau(scales, t[:-1] - dt)
    grow = temporal_edge_lengths(t[:-1], t[1:] + dt, tau[:-1], tau_up) > d_t
    grow &= temporal_edge_lengths(t[:-1] - dt, t[1:], tau_dn, tau[1:]) > d_t
    if not np.all(grow):
        k = int(np.argmin(grow))
        raise ValueError(
            "Theorem 5.3.1: the time transform is not invertible: d_T of (5.10) does not grow "
            f"with the separation between t = {t[k]:.4g} and {t[k + 1]:.4g} h"
        )
    areas = transform.cell_areas()
    if np.any(areas <= 0):
        i, j = np.unravel_index(int(np.argmin(areas)), areas.shape)
        raise ValueError(
            "Theorem 5.3.1: the mapped lattice folds (a cell loses its orientation) at the cell "
            f"from ({x[i]:.4g}, {y[j]:.4g}) km; the transform is not invertible"
        )
