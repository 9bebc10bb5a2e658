"""The predict step of 4.2.2: ADI integration of the 2-D heat equation with Neumann boundaries.

The target motion model of 4.2.2 is a random walk, the heat equation

    dP/dt = alpha (P_xx + P_yy)

on the search domain, with zero normal gradient on its perimeter ("no information crosses the
boundary"). The arrays here are ``P[i, j]`` as in the text's ``P_{i,j}``: axis 0 is x (spacing
``dx``), axis 1 is y (spacing ``dy``); units are the caller's (m, s, m^2/s in chapter 4).

Scheme. With h = alpha dt / 2 and A_x, A_y the 3-point second differences of 4.2.2, the text's
step is

    (I - h A_x)(I - h A_y) P_new = (I + h A_x)(I + h A_y) P_old.

It is implemented as the Peaceman-Rachford pair of half steps

    (I - h A_x) P* = (I + h A_y) P_old        implicit in x, explicit in y,
    (I - h A_y) P_new = (I + h A_x) P*        implicit in y, explicit in x.

Multiplying the second line by (I - h A_x) and using A_x A_y = A_y A_x (true on a tensor grid
with these boundaries) gives the text's equation, so this is the text's factorisation, not an
approximation of it: the two differ by rounding only (``tests/twins/diffusion.py`` solves the
text's form densely and checks it). Every half step is a set of independent tridiagonal systems,
one per grid line. The scheme is second order in dt and in dx, and unconditionally stable: a
mode with A_x, A_y eigenvalues lam_x, lam_y <= 0 is multiplied by
(1 + h lam_x)(1 + h lam_y) / ((1 - h lam_x)(1 - h lam_y)), of modulus at most 1.

Boundaries: cell-centred. Cell i covers [x_min + i dx, x_min + (i + 1) dx] and P_i is its value
at the centre x_min + (i + 1/2) dx. The zero normal gradient at the domain edge, which lies half a
cell outside the first centre, is the ghost value P_{-1} = P_0 (and P_n = P_{n-1}), so the edge
rows of A_x are (P_1 - P_0) / dx^2 and (P_{n-2} - P_{n-1}) / dx^2. That matrix is symmetric with
zero row sums, hence zero column sums: 1^T A_x = 0, and both 1^T (I - h A) P = 1^T P and
1^T (I + h A) P = 1^T P. Every half step therefore conserves the plain sum of the array (the
integral divided by the cell area dx dy) exactly in exact arithmetic, and to rounding (about
1e-15 relative per step) in floating point. The cosines cos(k pi (x - x_min) / L), sampled at the
cell centres, are exact eigenvectors of A_x (eigenvalue -(4 / dx^2) sin^2(k pi dx / (2 L))), so
the discrete modes decay without changing shape. The vertex-centred alternative (nodes on the
boundary, ghost P_{-1} = P_1) has edge rows 2 (P_1 - P_0) / dx^2, is not symmetric, and conserves
the trapezoid-weighted sum instead of the plain one; it is not what is used here.

Positivity. The tracker diffuses a likelihood ratio, which is non-negative. For any step,
(I - h A)^-1 is entrywise non-negative (I - h A is a symmetric diagonally dominant M-matrix), and
the Thomas elimination below only adds and multiplies non-negative numbers. The explicit factor
I + h A has off-diagonal entries r / 2 and diagonal 1 - r (1 - r / 2 in the edge rows), with
r = alpha dt / dx^2 for A_x and alpha dt / dy^2 for A_y. Both factors also map constants to
themselves, so each half step is an average with non-negative weights when r_x <= 1 and
r_y <= 1, and then min(P_new) >= min(P_old). The kernel makes this hold exactly in floating
point: it diffuses P - min(P) (no change in exact arithmetic) and adds min(P) back, evaluates the
explicit part as Q_i + (r/2)(Q_{i+1} - 2 Q_i + Q_{i-1}), which monotone rounding keeps >= 0 for
Q >= 0 and r <= 1, and so returns a constant array bit for bit and a non-negative array as a
non-negative one. That r <= 1 is sufficient, not necessary. For r > 1 the diagonal 1 - r is
negative and, as with Crank-Nicolson in 1-D, grid-scale modes are barely damped (their factor
tends to -1, or +1 for modes fine in both directions, as r grows), so a sharp feature (a delta,
the edge of a sensor footprint) can leave negative values near it, and not only small ones: a
unit delta on a 51 x 51 grid gives none beyond rounding at r = 1.5, but a minimum of -0.036
against a peak of 0.117 after one step at r = 2, and -0.16 at r = 10. Nothing here clips them;
``ADIDiffuser.positivity_preserving`` says whether r_x, r_y <= 1. The chapter-4 grid
(Omega = [-5, 5]^2 m, n = 50, dx = 0.2 m, alpha = 0.5 m^2/s, dt = 0.03 s) has r = 0.375.

Speed. The whole step is one numba kernel: a pass for min(P) and the finite check (the running
minima of the columns, ``column_minima``), then the two half steps, each the explicit right-hand
side as one contiguous pass, then the forward elimination and the back substitution, with the
other axis innermost so that every inner loop runs over independent
grid lines. The Thomas coefficients are computed once by ``ADIDiffuser`` (in plain Python). It is
hand-rolled because ``scipy.linalg.solve_banded`` is dominated by call overhead at n = 50: one
call on one 50-unknown line costs more than a whole numba step of 100 line solves.
``python -m eval.perf.adi`` measures the step against the same scheme solved with
``solve_banded`` per grid line and per half step (the figures: ``docs/speed-log.md``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from marl_sampling._validation import non_negative, positive, positive_int

MIN_CELLS = 3  # smallest side accepted


def thomas_coefficients(n: int, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward-elimination coefficients of the n x n matrix I - s D, D the Neumann 3-point stencil.

    I - s D = tridiag(-s, 1 + 2 s, -s) with corners 1 + s (the cell-centred edge rows). For the
    Thomas algorithm with sub- and super-diagonal -s, returns ``m`` (the reciprocal pivots) and
    ``g`` (minus the normalised super-diagonal, g_i = s m_i, zero in the last row):

        m_0 = 1 / (1 + s),   m_i = 1 / (b_i - s g_{i-1}),
        forward   d'_0 = d_0 m_0,   d'_i = (d_i + s d'_{i-1}) m_i,
        backward  x_{n-1} = d'_{n-1},   x_i = d'_i + g_i x_{i+1}.

    Every pivot is at least 1 (diagonal dominance), so no pivoting is needed and m, g lie in
    [0, 1]. Plain Python: it runs once per grid and step.
    """
    m = np.empty(n)
    g = np.zeros(n)
    prev = 0.0
    for i in range(n):
        b = 1.0 + s if i in (0, n - 1) else 1.0 + 2.0 * s
        m[i] = 1.0 / (b - s * prev)
        if i < n - 1:
            g[i] = s * m[i]
            prev = g[i]
    return m, g


@njit(cache=True)
def column_minima(u, lanes):
    """The minimum of each column of ``u`` (n_x, n_y) into ``lanes[n_x % 2]`` (``lanes`` is
    (2, n_y) scratch), rows in order (``c if c < m else m``: ties keep the earlier row); returns
    True if ``u`` has a non-finite value. The running minima alternate between the two rows of
    ``lanes``: a minimum stored back to the row it was read from compiles, vectorised, to a
    masked store (slow on AMD, 2-3x this pass's time)."""
    nx, ny = u.shape
    for j in range(ny):
        lanes[0, j] = u[0, j]
    nonfinite = False
    for i in range(nx):
        src = lanes[i & 1]
        dst = lanes[1 - (i & 1)]
        for j in range(ny):
            c = u[i, j]
            nonfinite |= (c - c) != 0.0  # 0 for finite c, NaN otherwise
            m = src[j]
            dst[j] = c if c < m else m
    return nonfinite


@njit(cache=True)
def lowest(lanes):
    """The minimum of the n_y column minima of ``column_minima`` (in column order)."""
    lo = lanes[0]
    for j in range(1, lanes.shape[0]):
        lo = min(lo, lanes[j])
    return lo


@njit(cache=True)
def _adi_step(u, out, work, m_x, g_x, s_x, m_y, g_y, s_y):
    """One Peaceman-Rachford step of the module docstring, from ``u`` into ``out``.

    ``s_x = alpha dt / (2 dx^2)``, ``s_y = alpha dt / (2 dy^2)``; ``m_*``, ``g_*`` from
    ``thomas_coefficients``; ``work`` holds P*. ``out`` may be ``u`` (``u`` is read only before
    ``out`` is first written). Returns False, with ``out`` untouched, if ``u`` has a non-finite
    value. The step is taken on u - min(u) and min(u) added back (see "Positivity").
    """
    nx, ny = u.shape
    if column_minima(u, work[:2]):
        return False
    lo = lowest(work[nx & 1])
    adi_shifted(u, out, work, lo, m_x, g_x, s_x, m_y, g_y, s_y)
    for i in range(nx):
        for j in range(ny):
            out[i, j] += lo
    return True


@njit(cache=True, inline="always")
def adi_shifted(u, out, work, lo, m_x, g_x, s_x, m_y, g_y, s_y):
    """``_adi_step``'s two half steps of u - lo into ``out``, without adding lo back: the
    caller passes lo = min(u) (``column_minima``, ``lowest``) and adds it (the LRT's predict
    step fuses both into its exponential and logarithm passes). ``work`` (n_x, n_y) scratch;
    ``out`` may be ``u``.

    Inlined into its callers (``inline="always"``), so that it takes each caller's flags: the
    LRT's predict step compiles it with fused multiply-adds (its recorded episodes have them),
    ``_adi_step`` without. As a separate kernel its arithmetic inside the predict step depended
    on the order of compilation: numba applies a caller's fast-math flags to a callee compiled
    in the same process, not to one loaded from its cache (before this, a fresh cache in which
    ``ADIDiffuser.step`` ran first changed the ``info-gain`` episode's digest; the base code's
    ``_adi_step`` had the same dependence, ``tests/estimation/test_lrt.py`` checks it is gone).

    Every elimination runs along one axis with the other axis innermost, so the inner loops are
    independent lines rather than one recurrence; the explicit parts, stencils across the lines,
    run as contiguous (vectorised) passes before the eliminations.
    """
    nx, ny = u.shape
    # First half step, (I - h A_x) P* = (I + h A_y) (u - lo): the explicit y part, one pass
    # over the grid as one line (the cells at the ends of a row are then redone), then the
    # forward elimination down the columns.
    n = nx * ny
    uf = u.reshape(n)
    wf = work.reshape(n)
    for k in range(1, n - 1):
        c = uf[k] - lo
        wf[k] = c + s_y * ((uf[k + 1] - lo) - 2.0 * c + (uf[k - 1] - lo))
    for i in range(nx):
        a = u[i, 0] - lo
        b = u[i, 1] - lo
        work[i, 0] = a + s_y * (b - a)
        a = u[i, ny - 1] - lo
        b = u[i, ny - 2] - lo
        work[i, ny - 1] = a + s_y * (b - a)
    mi = m_x[0]
    for j in range(ny):
        work[0, j] *= mi
    for i in range(1, nx):
        mi = m_x[i]
        for j in range(ny):
            work[i, j] = (work[i, j] + s_x * work[i - 1, j]) * mi
    for i in range(nx - 2, -1, -1):
        gi = g_x[i]
        for j in range(ny):
            work[i, j] += gi * work[i + 1, j]
    # Second half step, (I - h A_y) P_new = (I + h A_x) P*: the explicit x part row by row,
    # then the forward elimination along the rows, all rows together; back substitution.
    for j in range(ny):
        out[0, j] = work[0, j] + s_x * (work[1, j] - work[0, j])
    for i in range(1, nx - 1):
        for j in range(ny):
            c = work[i, j]
            out[i, j] = c + s_x * (work[i + 1, j] - 2.0 * c + work[i - 1, j])
    for j in range(ny):
        out[nx - 1, j] = work[nx - 1, j] + s_x * (work[nx - 2, j] - work[nx - 1, j])
    mj = m_y[0]
    for i in range(nx):
        out[i, 0] *= mj
    for j in range(1, ny):
        mj = m_y[j]
        for i in range(nx):
            out[i, j] = (out[i, j] + s_y * out[i, j - 1]) * mj
    for j in range(ny - 2, -1, -1):
        gj = g_y[j]
        for i in range(nx):
            out[i, j] += gj * out[i, j + 1]


@njit(cache=True)
def _adi_batch(u, out, work, m_x, g_x, s_x, m_y, g_y, s_y):
    """``_adi_step`` on each of the B grids of ``u`` (B, n_x, n_y); -1, or the first copy with
    a non-finite value (that copy and the later ones untouched)."""
    for b in range(u.shape[0]):
        if not _adi_step(u[b], out[b], work, m_x, g_x, s_x, m_y, g_y, s_y):
            return b
    return -1


def _raise_non_finite(a: np.ndarray, name: str):
    index = tuple(int(k) for k in np.argwhere(~np.isfinite(a))[0])
    raise ValueError(f"{name} has a non-finite value {a[index]} at index {index}")


def _spacing(dx, dy) -> tuple[float, float]:
    dx = positive(dx, "dx")
    dy = dx if dy is None else positive(dy, "dy")
    return dx, dy


class ADIDiffuser:
    """Repeated ADI steps of the module docstring on a fixed ``shape`` grid and step ``dt``.

    shape : (n_x, n_y), each at least 3. Axis 0 is x (spacing ``dx``), axis 1 is y (``dy``).
    diffusivity : alpha >= 0 (m^2/s); 0 makes ``step`` the identity.
    dt : step (s), > 0. dx, dy : cell widths (m), > 0; ``dy`` defaults to ``dx``.

    Attributes ``shape``, ``diffusivity``, ``dt``, ``dx``, ``dy`` as given, and ``r_x``, ``r_y``
    = alpha dt / dx^2, alpha dt / dy^2. The Thomas coefficients and the work array are built here;
    ``step`` allocates nothing (with diffusivity 0 it checks finiteness through a temporary).
    """

    def __init__(self, shape, diffusivity, dt, dx, dy=None):
        try:
            nx, ny = shape
        except (TypeError, ValueError):
            raise ValueError(f"shape must be (n_x, n_y), got {shape!r}") from None
        nx = positive_int(nx, "shape n_x")
        ny = positive_int(ny, "shape n_y")
        if nx < MIN_CELLS or ny < MIN_CELLS:
            raise ValueError(f"shape must be at least {MIN_CELLS} x {MIN_CELLS}, got {shape!r}")
        self.shape = (nx, ny)
        self.diffusivity = non_negative(diffusivity, "diffusivity")
        self.dt = positive(dt, "dt")
        self.dx, self.dy = _spacing(dx, dy)
        self.r_x = self.diffusivity * self.dt / self.dx**2
        self.r_y = self.diffusivity * self.dt / self.dy**2
        self._s_x = 0.5 * self.r_x
        self._s_y = 0.5 * self.r_y
        self._m_x, self._g_x = thomas_coefficients(nx, self._s_x)
        self._m_y, self._g_y = thomas_coefficients(ny, self._s_y)
        self._work = np.empty(self.shape)

    @property
    def positivity_preserving(self) -> bool:
        """True when r_x, r_y <= 1, so non-negative input gives non-negative output exactly."""
        return self.r_x <= 1.0 and self.r_y <= 1.0

    def step_batch(self, u: np.ndarray) -> np.ndarray:
        """One step of each of B grids ``u`` (B, n_x, n_y), float64 C-contiguous, in place (the
        batched envs' predict: the same arithmetic as ``step`` on each grid)."""
        if (
            not isinstance(u, np.ndarray)
            or u.dtype != np.float64
            or not u.flags.c_contiguous
            or u.shape[1:] != self.shape
        ):
            raise ValueError(
                f"u must be a C-contiguous float64 array (B, {self.shape[0]}, {self.shape[1]})"
            )
        if self.diffusivity == 0.0:
            if not np.all(np.isfinite(u)):
                _raise_non_finite(u, "u")
            return u
        bad = _adi_batch(
            u, u, self._work, self._m_x, self._g_x, self._s_x, self._m_y, self._g_y, self._s_y
        )
        if bad >= 0:
            _raise_non_finite(u[bad], f"u[{bad}]")
        return u

    def _check(self, a, name):
        if not isinstance(a, np.ndarray) or a.dtype != np.float64 or not a.flags.c_contiguous:
            got = (
                f"a {a.dtype} array, C-contiguous {a.flags.c_contiguous}"
                if isinstance(a, np.ndarray)
                else type(a).__name__
            )
            raise ValueError(f"{name} must be a C-contiguous float64 numpy array, got {got}")
        if a.shape != self.shape:
            raise ValueError(f"{name} must have shape {self.shape}, got {a.shape}")

    def step(self, u: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Advance ``u`` by one step ``dt``: in place, or into ``out`` (``u`` then unchanged).

        Both must be C-contiguous float64 arrays of ``shape``; ``out`` may be ``u`` but must not
        otherwise overlap it. Returns the array written. A non-finite value in ``u`` raises
        ``ValueError`` before anything is written.
        """
        self._check(u, "u")
        if out is None:
            out = u
        elif out is not u:
            self._check(out, "out")
            if np.may_share_memory(u, out):
                raise ValueError("out must be u itself or not overlap it")
        if not out.flags.writeable:
            raise ValueError("out must be writeable" if out is not u else "u must be writeable")
        if self.diffusivity == 0.0:
            if not np.all(np.isfinite(u)):
                _raise_non_finite(u, "u")
            if out is not u:
                out[...] = u
            return out
        ok = _adi_step(
            u, out, self._work, self._m_x, self._g_x, self._s_x, self._m_y, self._g_y, self._s_y
        )
        if not ok:
            _raise_non_finite(u, "u")
        return out


def adi_diffuse(density, diffusivity, dt, dx, dy=None) -> np.ndarray:
    """One ADI step (module docstring) of ``density``, returned as a new array.

    density : 2-D array P[i, j], x along axis 0, each side at least 3, finite.
    diffusivity : alpha >= 0 (m^2/s); 0 returns an exact copy. dt : s, > 0.
    dx, dy : cell widths (m), > 0; ``dy`` defaults to ``dx``.

    The plain sum of the array is conserved to rounding; see the module docstring for positivity.
    For repeated steps on one grid use ``ADIDiffuser``, which builds the factorisation once.
    """
    try:
        arr = np.asarray(density, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"density must be a 2-D array of real numbers, got {density!r}") from None
    if arr.ndim != 2:
        raise ValueError(f"density must be a 2-D array, got shape {arr.shape}")
    if min(arr.shape) < MIN_CELLS:
        raise ValueError(
            f"density must be at least {MIN_CELLS} x {MIN_CELLS} cells, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        _raise_non_finite(arr, "density")
    alpha = non_negative(diffusivity, "diffusivity")
    dt = positive(dt, "dt")
    dx, dy = _spacing(dx, dy)
    result = np.array(arr, dtype=np.float64, order="C", copy=True)
    if alpha == 0.0:
        return result
    return ADIDiffuser(arr.shape, alpha, dt, dx, dy).step(result)
