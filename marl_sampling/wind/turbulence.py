"""Frozen Dryden turbulence: a spatially constant gust added to any mean wind, (2.24)-(2.25).

Each axis ``a`` in ``x, y, z`` carries the sum of ``N`` sinusoids

    w_a(t) = sum_n A_n,a sin(omega_n t + phi_a,n),                                  (2.24)

with the ``N`` frequencies at the centres of ``N`` equal bins of width ``d_omega`` over a band
``[omega_min, omega_max]`` (1-10 rad/s in section 3.1.3) and independent uniform phases per axis.
The one-sided Dryden spectrum of intensity ``sigma`` and time scale ``L_t`` is

    Phi(omega) = sigma^2 (2 L_t / pi) / (1 + (L_t omega)^2),   int_0^inf Phi d_omega = sigma^2.

Correction of (2.24): the text prints ``A_n = sqrt(d_omega Phi(omega_n))``. A sinusoid of
amplitude ``A`` has mean square ``A^2 / 2``, so that choice gives a long-run variance of only
``(1/2) sum_n Phi(omega_n) d_omega``, half the power of the band. Here

    A_n = sqrt(2 d_omega Phi(omega_n)),

so the long-run variance of each axis is ``sum_n Phi(omega_n) d_omega``, the midpoint rule for
``int_band Phi d_omega = sigma^2 (2 / pi) (atan(L_t omega_max) - atan(L_t omega_min))``, and each
mode carries the power ``Phi(omega_n) d_omega`` of its bin.

"Frozen" means the gust is the same at every point (2.25): the velocity depends on ``t`` only.

Evaluation (``dryden_gust``): each term by angle addition, A (sin(omega t) cos(phi) + cos(omega t)
sin(phi)), with the phases' sines and cosines in the kernel block, so that the three axes share
one sine-cosine pair per frequency: N pairs per evaluation instead of 3 N sines. It differs
from sin(omega t + phi) summed directly by the rounding of omega t + phi (an ulp of it per term,
2e-14 m/s at t = 1000 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from numba import njit

from marl_sampling._validation import finite_scalar, non_negative, positive, positive_int
from marl_sampling._vecmath import SINCOS_MAX, sin_cos_reduced
from marl_sampling.wind.base import KIND_DRYDEN, KernelWind

_U1 = np.uint64(1)


@njit(cache=True, error_model="numpy", inline="always")
def _in_range(params, a, t):
    """Whether every |omega_n t| of the block at params[a:] is within ``SINCOS_MAX`` (False
    for a non-finite t): then ``_vecmath.sin_cos_reduced`` gives the modes' pairs."""
    inside = True
    w = np.uint64(a) + _U1
    for j in range(np.uint64(int(params[a]))):  # an and-reduction: vectorised
        inside &= abs(params[w + j] * t) <= SINCOS_MAX
    return inside


@njit(cache=True, error_model="numpy", inline="always")
def _mode_trig(params, a, t, trig, r):
    """sin(omega_n t) into trig[r, 1 : 1 + N] and cos(omega_n t) into trig[r, 1 + N : 1 + 2 N]
    for the N modes of the block at params[a:] (``dryden_gust``'s layout).

    The pairs are ``_vecmath.sin_cos_reduced`` (within 1 ulp of the C library's) in a loop that
    compiles to SIMD code, while every |omega_n t| stays within its range (otherwise, and for a
    non-finite t, the C library's)."""
    n = np.uint64(int(params[a]))
    w = np.uint64(a) + _U1
    if _in_range(params, a, t):
        for j in range(n):  # vectorised (unsigned indices: see _gust_add)
            trig[r, _U1 + j], trig[r, _U1 + n + j] = sin_cos_reduced(params[w + j] * t)
    else:
        for j in range(n):
            wt = params[w + j] * t
            trig[r, _U1 + j] = math.sin(wt)
            trig[r, _U1 + n + j] = math.cos(wt)


@njit(cache=True, error_model="numpy", inline="always")
def _gust_add(params, a, n, j, sn, cs, wx, wy, wz):
    """(wx, wy, wz) plus mode j's terms A (sin(omega t) cos(phi) + cos(omega t) sin(phi)) of
    the block at params[a:] with N = n modes, given sn = sin(omega_j t), cs = cos(omega_j t).

    a, n, j are unsigned (np.uint64): numba then indexes without its check for negative
    indices, a check that would keep the loops around this scalar from vectorising."""
    ax = a + _U1 + n
    ay = ax + n
    az = ay + n
    sx = az + n
    cx = sx + n
    sy = cx + n
    cy = sy + n
    sz = cy + n
    cz = sz + n
    wx += params[ax + j] * (sn * params[cx + j] + cs * params[sx + j])
    wy += params[ay + j] * (sn * params[cy + j] + cs * params[sy + j])
    wz += params[az + j] * (sn * params[cz + j] + cs * params[sz + j])
    return wx, wy, wz


@njit(cache=True, error_model="numpy", inline="always")
def _gust_sum(params, a, trig, r):
    """(2.24) of the block at params[a:] from the modes' sines and cosines in trig row r
    (``_mode_trig``): the terms summed in the order n = 1..N (``_gust_add``)."""
    n = np.uint64(int(params[a]))
    ua = np.uint64(a)
    wx = 0.0
    wy = 0.0
    wz = 0.0
    for j in range(n):
        sn = trig[r, _U1 + j]
        cs = trig[r, _U1 + n + j]
        wx, wy, wz = _gust_add(params, ua, n, j, sn, cs, wx, wy, wz)
    return wx, wy, wz


@njit(cache=True, error_model="numpy", inline="always")
def _gust_streamed(params, a, t):
    """``dryden_gust`` of the block at params[a:] without a buffer: each mode's pair computed
    where it is summed (a scalar loop; the same values and order, so the same bits). For code
    that must not allocate (an allocation keeps numba's reference counts)."""
    n = np.uint64(int(params[a]))
    ua = np.uint64(a)
    inside = _in_range(params, a, t)
    wx = 0.0
    wy = 0.0
    wz = 0.0
    for j in range(n):
        wt = params[ua + _U1 + j] * t
        if inside:
            sn, cs = sin_cos_reduced(wt)
        else:
            sn, cs = math.sin(wt), math.cos(wt)
        wx, wy, wz = _gust_add(params, ua, n, j, sn, cs, wx, wy, wz)
    return wx, wy, wz


@njit(cache=True, error_model="numpy")
def dryden_gust(params, t):
    """The frozen gust (w_x, w_y, w_z) at time ``t``, (2.24): a tuple, m/s.

    ``params`` = [N, omega_1..N, A_x(1..N), A_y(1..N), A_z(1..N), then sin phi_x, cos phi_x,
    sin phi_y, cos phi_y, sin phi_z, cos phi_z (N each)]: the phases enter through their sines
    and cosines, sin(omega t + phi) = sin(omega t) cos(phi) + cos(omega t) sin(phi), so an
    evaluation takes N sine-cosine pairs (shared by the three axes, ``_mode_trig``) instead of
    3 N sines, then the sums (``_gust_sum``). ``gust_row`` finds the pairs in a table instead.
    """
    return _gust_at(params, 0, t)


@njit(cache=True, error_model="numpy")
def _gust_at(params, a, t):
    """``dryden_gust`` of the block at params[a:]. Called, not inlined: the kernels that know
    their winds hit the gust table or take ``_gust_streamed`` compile without it."""
    trig = np.empty((1, 1 + 2 * int(params[a])))
    _mode_trig(params, a, t, trig, 0)
    return _gust_sum(params, a, trig, 0)


# the header of a gust table (row 0): N, the grid step h / 2, P = 2 n_sub rows per step, the
# number of steps K, then omega_1..N
_G_N, _G_HALF, _G_P, _G_K, _G_OMEGA = 0, 1, 2, 3, 4


@njit(cache=True, error_model="numpy")
def gust_table(params, dt, h, n_sub, steps):
    """The modes' sines and cosines (``_mode_trig``) at every time an RK4 integration asks the
    gust of ``params`` for: ``steps`` steps k of ``dt`` s, each from t = k dt in ``n_sub``
    substeps of ``h`` s, the substep from t at t, t + h / 2 and t + h, then t += h (the float
    arithmetic of ``envs.quadrotor_wind.advance`` and ``dynamics.quadrotor.rk4_into``).

    The frequencies are the same for every field of a given band and N, whatever its seed and
    intensity, so one table serves a batch of copies whose gusts differ in phases and
    amplitudes: a lookup (``gust_row``) replaces the N sine-cosine pairs of an evaluation.
    Returns (1 + steps (2 n_sub + 1), W): row 0 the header (N, h / 2, 2 n_sub, steps, omega),
    row 1 + k (2 n_sub + 1) + p time t (column 0) of point p of step k, then its N sines and
    N cosines. About 3.6 MB for ``quadrotor_wind_v0`` (500 steps, N = 50)."""
    n = int(params[0])
    p_rows = 2 * n_sub
    table = np.full((1 + steps * (p_rows + 1), max(1 + 2 * n, _G_OMEGA + n)), np.nan)
    table[0, _G_N] = n
    table[0, _G_HALF] = 0.5 * h
    table[0, _G_P] = p_rows
    table[0, _G_K] = steps
    for j in range(n):
        table[0, _G_OMEGA + j] = params[1 + j]
    for k in range(steps):
        base = 1 + k * (p_rows + 1)
        t = k * dt
        table[base, 0] = t
        for s in range(n_sub):
            table[base + 2 * s + 1, 0] = t + 0.5 * h
            table[base + 2 * s + 2, 0] = t + h
            t += h
        for p in range(p_rows + 1):
            _mode_trig(params, 0, table[base + p, 0], table, base + p)
    return table


@njit(cache=True)
def no_gust_table():
    """The empty gust table: ``gust_row`` finds nothing in it."""
    return np.zeros((1, _G_OMEGA))


@njit(cache=True, error_model="numpy", inline="always")
def gust_row(table, params, a, t):
    """The row of ``table`` (``gust_table``) holding the sines and cosines of the modes of the
    block at params[a:] at exactly t, or -1 (another t, other frequencies, the empty table)."""
    n = int(params[a])
    if table.shape[0] < 2 or table[0, _G_N] != n:
        return -1
    same = True
    w = np.uint64(a) + _U1
    for j in range(np.uint64(n)):  # vectorised (unsigned indices: see _gust_add)
        same &= params[w + j] == table[0, np.uint64(_G_OMEGA) + j]
    g = t / table[0, _G_HALF]
    if not (same and g >= 0.0 and g < 1e15):
        return -1
    p_rows = int(table[0, _G_P])
    gi = int(g + 0.5)
    k = gi // p_rows
    p = gi - k * p_rows
    if k < table[0, _G_K]:
        r = 1 + k * (p_rows + 1) + p
        if table[r, 0] == t:
            return r
    if p == 0 and 1 <= k <= table[0, _G_K]:  # the end of step k - 1 (t + h accumulated)
        r = k * (p_rows + 1)
        if table[r, 0] == t:
            return r
    return -1


@njit(cache=True, inline="always")
def add_to_points(wx, wy, wz, out):
    """Add one velocity (m/s) to every row of out (n, 3): a spatially constant field."""
    for i in range(out.shape[0]):
        out[i, 0] += wx
        out[i, 1] += wy
        out[i, 2] += wz


@njit(cache=True)
def dryden_add(params, points, owners, t, out):
    """Add the frozen gust at time ``t`` (``dryden_gust``) to every point."""
    wx, wy, wz = dryden_gust(params, t)
    add_to_points(wx, wy, wz, out)


@lru_cache(maxsize=64)
def _mode_grid(band, n_modes, time_scale):
    """The N bin centres omega_n of the band and the spectrum's shape 2 L_t / pi / (1 + (L_t
    omega_n)^2) there, read-only: the same for every field of these settings (a cache, so that
    an episode's reset does not recompute them)."""
    lo, hi = band
    w = lo + (np.arange(n_modes) + 0.5) * ((hi - lo) / n_modes)
    shape = _spectrum_shape(time_scale, w)
    w.flags.writeable = False
    shape.flags.writeable = False
    return w, shape


def _spectrum_shape(lt, omega):
    return 2.0 * lt / math.pi / (1.0 + (lt * omega) ** 2)


def _sigma_squared(sigma, ndim):
    return np.asarray(sigma).reshape((3,) + (1,) * ndim) ** 2


def _seed(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class DrydenGusts(KernelWind):
    """Frozen (spatially constant) Dryden turbulence, (2.24)-(2.25) with amplitudes
    ``sqrt(2 d_omega Phi)`` (see the module docstring for this correction of (2.24)).

    sigma : per-axis gust intensity ``sigma_t``, m/s: a float (all axes) or ``(sx, sy, sz)``;
        each >= 0 (0 switches an axis off). Default (0.5, 0.5, 0.5), an assumption (light
        turbulence; the text gives no value). Stored as a 3-tuple.
    time_scale : ``L_t`` of the spectrum, s (the text's ``L_t`` with ``omega`` in rad/s), > 0.
        Default 0.5 s, an assumption (corner frequency 1/L_t = 2 rad/s inside the band).
    n_modes : number of sinusoids ``N`` per axis, >= 1. Default 50, an assumption.
    band : ``(omega_min, omega_max)``, rad/s, 0 <= omega_min < omega_max. Default (1, 10),
        the 1-10 rad/s of section 3.1.3. Stored as a 2-tuple.
    seed : non-negative int; the phases are ``numpy.random.default_rng(seed).uniform(0, 2 pi,
        (3, N))`` (row = axis). Default 0. Same seed, same field.
    """

    sigma: float | tuple[float, float, float] = (0.5, 0.5, 0.5)
    time_scale: float = 0.5
    n_modes: int = 50
    band: tuple[float, float] = (1.0, 10.0)
    seed: int = 0

    _kind = KIND_DRYDEN
    _add = staticmethod(dryden_add)

    def __post_init__(self):
        sig = np.asarray(self.sigma, dtype=object)
        if sig.ndim == 0:
            sig = [self.sigma] * 3
        elif sig.shape != (3,):
            raise ValueError(f"DrydenGusts.sigma must be a number or 3 numbers, got {self.sigma!r}")
        sigma = tuple(non_negative(s, "DrydenGusts.sigma") for s in sig)
        object.__setattr__(self, "sigma", sigma)
        object.__setattr__(self, "time_scale", positive(self.time_scale, "DrydenGusts.time_scale"))
        object.__setattr__(self, "n_modes", positive_int(self.n_modes, "DrydenGusts.n_modes"))
        try:
            lo, hi = self.band
        except (TypeError, ValueError):
            raise ValueError(
                f"DrydenGusts.band must be (omega_min, omega_max), got {self.band!r}"
            ) from None
        lo = non_negative(lo, "DrydenGusts.band")
        hi = finite_scalar(hi, "DrydenGusts.band")
        if not hi > lo:
            raise ValueError(f"DrydenGusts.band must be increasing, got {self.band!r}")
        object.__setattr__(self, "band", (lo, hi))
        object.__setattr__(self, "seed", _seed(self.seed, "DrydenGusts.seed"))

    @classmethod
    def from_rng(cls, rng: np.random.Generator, **kwargs) -> DrydenGusts:
        """A field whose ``seed`` is drawn from ``rng`` (the other fields from ``kwargs``)."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError(
                f"DrydenGusts.from_rng needs a numpy.random.Generator, got {type(rng).__name__}"
            )
        if "seed" in kwargs:
            raise ValueError("DrydenGusts.from_rng draws the seed; do not pass seed")
        return cls(seed=int(rng.integers(0, 2**63 - 1)), **kwargs)

    @property
    def bin_width(self) -> float:
        """``d_omega``, rad/s."""
        lo, hi = self.band
        return (hi - lo) / self.n_modes

    @property
    def frequencies(self) -> np.ndarray:
        """``omega_n`` (N,), rad/s: the centres of the N bins of the band (read-only)."""
        return _mode_grid(self.band, self.n_modes, self.time_scale)[0]

    def spectrum(self, omega) -> np.ndarray:
        """``Phi(omega)`` per axis, (3, ...) in (m/s)^2 / (rad/s); one-sided."""
        omega = np.asarray(omega, dtype=np.float64)
        return _sigma_squared(self.sigma, omega.ndim) * _spectrum_shape(self.time_scale, omega)

    @cached_property
    def amplitudes(self) -> np.ndarray:
        """``A_a,n = sqrt(2 d_omega Phi_a(omega_n))`` (3, N), m/s (read-only)."""
        shape = _mode_grid(self.band, self.n_modes, self.time_scale)[1]  # the spectrum's, cached
        a = np.sqrt(2.0 * self.bin_width * (_sigma_squared(self.sigma, 1) * shape))
        a.flags.writeable = False
        return a

    @cached_property
    def phases(self) -> np.ndarray:
        """``phi_a,n`` (3, N), rad, uniform in [0, 2 pi) from ``default_rng(seed)`` (read-only)."""
        p = np.random.default_rng(self.seed).uniform(0.0, 2.0 * math.pi, size=(3, self.n_modes))
        p.flags.writeable = False
        return p

    def band_variance(self) -> np.ndarray:
        """Per-axis ``int_band Phi d_omega`` (3,), (m/s)^2: the variance the modes approximate."""
        lo, hi = self.band
        lt = self.time_scale
        frac = 2.0 / math.pi * (math.atan(lt * hi) - math.atan(lt * lo))
        return np.asarray(self.sigma) ** 2 * frac

    def modal_variance(self) -> np.ndarray:
        """Per-axis long-run variance of the sum of sinusoids, ``sum_n A_n^2 / 2`` (3,)."""
        return 0.5 * np.sum(self.amplitudes**2, axis=1)

    def _params(self) -> np.ndarray:
        """[N, omega (N), A (3 N, axis-major), then (sin phi, cos phi) of each axis (2 N
        each)]: the block ``dryden_gust`` reads (filled in place: an episode's reset builds
        one)."""
        n = self.n_modes
        out = np.empty(1 + 10 * n)
        out[0] = n
        out[1 : 1 + n] = self.frequencies
        out[1 + n : 1 + 4 * n] = self.amplitudes.ravel()
        trig = out[1 + 4 * n :].reshape(3, 2, n)
        np.sin(self.phases, out=trig[:, 0])
        np.cos(self.phases, out=trig[:, 1])
        return out
