"""Formations on a closed path: sections 5.2 and 5.5, (5.1)–(5.3), (5.31)–(5.33), (5.38)–(5.39).

Sampling speed (5.1): s = v tau / sigma (v km/h, tau h, sigma km; dimensionless). Spatially
constrained if s < 1, temporally constrained if s >= 1.

Theorem 5.2.1 (``vehicles_to_cover``), for a closed path of length L (the text normalises L to
2 pi; here any L in the units of sigma): N = ceil(L / sigma) if s < 1, N = ceil(T / tau) if
s >= 1, T = L / v the period of one revolution. (The text's "smallest integer larger than x" is
read as the ceiling, the smallest integer not less than x: N vehicles exactly L / sigma apart
tile the path.) ``swath_coverage`` is the brute-force check: N vehicles in splay at speed v
sample continuously; a space-time point is covered if it lies in the coverage ellipse of some
measurement, semi-axes sigma / 2 along the path and tau / 2 in time (full extents sigma and tau,
the swath widths of the proof). The swath of one vehicle is then a band of width
sqrt(sigma^2 + (v tau)^2) along the path, so the theorem's N (which uses max(sigma, v tau)) always
covers, is the minimum in both limits s << 1 and s >> 1, and is at most ceil(sqrt 2 * minimum)
near s = 1.

Splay (5.2)–(5.3): with p_m = (1 / (m N)) sum_j exp(i m theta_j) and U_m = (N / 2) |p_m|^2, the
potential S = sum_{m=1}^{floor(N/2)} K_m U_m is minimal (zero) exactly at the splay formations,
and the gradient control is

    u_k = -dS/dtheta_k = sum_m (K_m / (m N)) sum_j sin(m (theta_k - theta_j)).

The printed (5.3) has the opposite sign (-(K_m / N) sum sum (1/m) sin(...)), which is +dS/dtheta,
the synchronising direction: it drives the phases together, not apart. The text's intent
(u_k = -dS/dtheta_k, convergence to splay) is implemented, and a constant drift (the speed round
the path) may be added, as the text notes.

Lag splay (5.31): vehicle k+1 trails vehicle k by the lag alpha_k = (theta_k - theta_{k+1}) mod
2 pi (indices cyclic), and u_theta,k = -K sin(alpha_k - alpha_d,k). (With the printed "lag
between vehicles k+1 and k" taken as theta_{k+1} - theta_k the same law is unstable; this is the
sign under which it converges.) The desired lags are an arithmetic progression alpha_d,k = k delta,
delta = 4 pi / (N (N + 1)) (``lag_splay_lags``; assumed: the text gives no values): they sum to
2 pi, are distinct and positive, so that the lags spread evenly over lag space [delta, N delta]
(the red circles of Fig. 5.8), and the pairwise separations take many values, what scale
estimation wants.

Order parameters: P_theta = (1/N) sum_j exp(i theta_j) (5.38), zero in splay; and P_lag =
(1/N) sum_j exp(i l_j) (5.39). The text does not give the unit of the lag l_j; here
l_j = 2 pi alpha_j / (N delta), the lag as a fraction of the lag range, so that P_lag = 0 at lag
splay (the lags delta, 2 delta, ..., N delta become N evenly spaced angles) and |P_lag| = 1 in
vehicle splay (all lags equal).

Spirograph (5.32)–(5.33): vehicles keep lag splay on a circle of radius rho whose centre rotates
at rate omega_c about r_c (offset d from it). In the frame turning with the circle, each vehicle
follows the circle (cross-track u_l = -k_l l as in Theorem 5.4.1, along-track omega_0 + (5.31));
back in the inertial frame the velocity of the rotating frame at the vehicle, omega_c e_z x
(r_k - r_c), is added. The printed compensation omega_c ||r_c - r_k|| (x_c - X_k) is not a
velocity (it has units of omega times length squared and points at r_c, not along the
rotation); the rigid-rotation term is the intended one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from marl_sampling._validation import as_array, finite_scalar, positive, positive_int

TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------------- (5.1), 5.2.1
def sampling_speed(speed, tau, sigma):
    """s = v tau / sigma (5.1): v km/h, tau h, sigma km."""
    return np.asarray(speed, dtype=np.float64) * np.asarray(tau) / np.asarray(sigma)


def vehicles_to_cover(length: float, sigma: float, tau: float, speed: float) -> int:
    """Theorem 5.2.1: the fewest vehicles at ``speed`` that cover a closed path of ``length``
    in a stationary field with scales ``sigma`` (same units as length) and ``tau`` (time)."""
    L = positive(length, "length")
    sig, ta, v = positive(sigma, "sigma"), positive(tau, "tau"), positive(speed, "speed")
    ratio = L / sig if v * ta / sig < 1.0 else (L / v) / ta
    return max(1, int(math.ceil(ratio - 1e-12)))


def splay_phases(n: int, offset: float = 0.0) -> np.ndarray:
    """The splay formation theta_k = offset + 2 pi k / n, k = 0..n-1."""
    return offset + TWO_PI * np.arange(positive_int(n, "n")) / n


def covered(s_meas, t_meas, length, sigma, tau, s_query, t_query) -> np.ndarray:
    """Which space-time points (s_query (a,), t_query (b,)) lie in the coverage ellipse of some
    measurement (s_meas, t_meas) (m,) on a closed path of ``length``: (a, b) booleans.

    The ellipse has semi-axes sigma / 2 along the path (distances wrap round it) and tau / 2 in
    time (module docstring).
    """
    L, sig, ta = positive(length, "length"), positive(sigma, "sigma"), positive(tau, "tau")
    sm = np.mod(np.asarray(s_meas, dtype=np.float64).ravel(), L)
    tm = np.asarray(t_meas, dtype=np.float64).ravel()
    sq = np.asarray(s_query, dtype=np.float64).ravel()
    out = np.zeros((len(sq), len(np.atleast_1d(t_query))), dtype=bool)
    a2, b2 = (0.5 * sig) ** 2, (0.5 * ta) ** 2
    for j, tq in enumerate(np.atleast_1d(np.asarray(t_query, dtype=np.float64))):
        near = np.abs(tm - tq) <= 0.5 * ta
        ds = np.abs(sq[:, None] - sm[near][None, :]) % L
        ds = np.minimum(ds, L - ds)
        dtt = (tm[near] - tq)[None, :]
        out[:, j] = np.any(ds * ds / a2 + dtt * dtt / b2 <= 1.0, axis=1)
    return out


def measurement_step(sigma: float, tau: float, speed: float, rate: float = 8.0) -> float:
    """Time between measurements: ``rate`` per sigma / 2 of travel and per tau / 2 of time,
    whichever is denser (so the swath of the ellipses is continuous)."""
    return min(0.5 * sigma / speed, 0.5 * tau) / positive(rate, "rate")


def swath_coverage(length, sigma, tau, speed, n, n_space=400, n_time=200, rate=8.0) -> float:
    """Brute-force covered fraction of the space-time band [0, L) x [0, T) (T = L / speed, one
    period, the steady state) by n vehicles in splay sampling continuously; module docstring.

    Measurements every ``measurement_step``, from one period before the band to one after it
    (wrapping round the closed path), so the band sees every ellipse that reaches it.
    """
    L, sig, ta, v = (
        positive(a, k)
        for a, k in ((length, "length"), (sigma, "sigma"), (tau, "tau"), (speed, "speed"))
    )
    n = positive_int(n, "n")
    period = L / v
    t_meas = np.arange(-period - ta, 2 * period + ta, measurement_step(sig, ta, v, rate))
    theta0 = splay_phases(n) * (L / TWO_PI)
    s_meas = theta0[:, None] + v * t_meas[None, :]
    s_q = (np.arange(n_space) + 0.5) * (L / n_space)
    t_q = (np.arange(n_time) + 0.5) * (period / n_time)
    hit = covered(s_meas, np.broadcast_to(t_meas, s_meas.shape), L, sig, ta, s_q, t_q)
    return float(hit.mean())


def min_vehicles_brute_force(length, sigma, tau, speed, n_max: int = 60, **kw) -> int:
    """The fewest vehicles in splay for which ``swath_coverage`` is complete (1.0)."""
    for n in range(1, positive_int(n_max, "n_max") + 1):
        if swath_coverage(length, sigma, tau, speed, n, **kw) >= 1.0:
            return n
    raise ValueError(f"no n <= {n_max} covers the path")


# --------------------------------------------------------------------------------- (5.2)–(5.3)
def _phases(theta) -> np.ndarray:
    return as_array(theta, "theta", (-1,))


def _gains(gains, n_harmonics: int) -> np.ndarray:
    k = np.broadcast_to(np.asarray(gains, dtype=np.float64), (n_harmonics,))
    if np.any(~np.isfinite(k)) or np.any(k <= 0):
        raise ValueError(f"splay gains K_m must be positive, got {gains!r}")
    return k


def phase_order(theta, m: int = 1) -> complex:
    """p_m of (5.2): (1 / (m N)) sum_j exp(i m theta_j)."""
    th = _phases(theta)
    m = positive_int(m, "m")
    return complex(np.exp(1j * m * th).sum() / (m * len(th)))


def splay_potential(theta, gains=1.0) -> float:
    """S of (5.2): sum_{m=1}^{floor(N/2)} K_m (N / 2) |p_m|^2 (zero exactly in splay)."""
    th = _phases(theta)
    n = len(th)
    M = n // 2
    k = _gains(gains, M) if M else np.empty(0)
    return float(sum(k[m - 1] * 0.5 * n * abs(phase_order(th, m)) ** 2 for m in range(1, M + 1)))


def splay_control(theta, gains=1.0) -> np.ndarray:
    """u_k = -dS/dtheta_k (5.3, sign as the module docstring explains), (N,)."""
    th = _phases(theta)
    n = len(th)
    M = n // 2
    u = np.zeros(n)
    if M == 0:
        return u
    k = _gains(gains, M)
    diff = th[:, None] - th[None, :]
    for m in range(1, M + 1):
        u += (k[m - 1] / (m * n)) * np.sin(m * diff).sum(axis=1)
    return u


# --------------------------------------------------------------------------------- lag splay
def lag_splay_lags(n: int) -> np.ndarray:
    """Desired lags alpha_d,k = k delta, delta = 4 pi / (N (N + 1)), k = 1..N (assumed)."""
    n = positive_int(n, "n")
    return np.arange(1, n + 1) * (4.0 * math.pi / (n * (n + 1)))


def lags(theta) -> np.ndarray:
    """alpha_k = (theta_k - theta_{k+1}) mod 2 pi (cyclic): how far k+1 trails k."""
    th = _phases(theta)
    return np.mod(th - np.roll(th, -1), TWO_PI)


def lag_splay_control(theta, desired=None, gain: float = 1.0) -> np.ndarray:
    """(5.31): u_theta,k = -K sin(alpha_k - alpha_d,k), (N,). ``desired`` defaults to
    ``lag_splay_lags(N)``; it must sum to 2 pi modulo 2 pi (a closed formation)."""
    th = _phases(theta)
    n = len(th)
    d = lag_splay_lags(n) if desired is None else as_array(desired, "desired", (n,))
    closure = float(np.sum(d)) / TWO_PI
    if abs(closure - round(closure)) > 1e-9:
        raise ValueError(
            f"desired lags sum to {np.sum(d):.6g} rad, not a multiple of 2 pi: no formation has "
            "them"
        )
    return -positive(gain, "gain") * np.sin(lags(th) - d)


def order_parameter(theta) -> complex:
    """P_theta of (5.38): (1/N) sum_j exp(i theta_j); |P_theta| = 0 in splay."""
    th = _phases(theta)
    return complex(np.exp(1j * th).mean())


def lag_order_parameter(theta, unit: float | None = None) -> complex:
    """P_lag of (5.39): (1/N) sum_j exp(i 2 pi alpha_j / (N unit)) with the lags alpha_j of
    ``lags``; ``unit`` defaults to delta of ``lag_splay_lags`` (module docstring)."""
    th = _phases(theta)
    n = len(th)
    u = lag_splay_lags(n)[0] if unit is None else positive(unit, "unit")
    return complex(np.exp(1j * TWO_PI * lags(th) / (n * u)).mean())


# --------------------------------------------------------------------------------- spirograph
@dataclass(frozen=True)
class Spirograph:
    """Lag splay on a rotating circle, (5.31)–(5.33) (module docstring).

    centre : r_c, (x, y) km, the point the circle turns about.
    offset : d, km, distance of the circle's centre from r_c (at t = 0 along +x).
    radius : rho, km, > 0.
    omega_c : rate of the circle's rotation about r_c, rad/h.
    omega_0 : the formation's angular speed round the circle (in the turning frame), rad/h.
    gain_l : k_l of the cross-track law u_l = -k_l l, 1/h, > 0.
    gain_lag : K of (5.31), rad/h, > 0.
    """

    centre: tuple = (0.0, 0.0)
    offset: float = 2.5
    radius: float = 2.5
    omega_c: float = 0.24
    omega_0: float = 0.48
    gain_l: float = 2.0
    gain_lag: float = 1.0

    def __post_init__(self):
        c = as_array(self.centre, "Spirograph.centre", (2,))
        object.__setattr__(self, "centre", (float(c[0]), float(c[1])))
        finite_scalar(self.offset, "Spirograph.offset")
        positive(self.radius, "Spirograph.radius")
        finite_scalar(self.omega_c, "Spirograph.omega_c")
        finite_scalar(self.omega_0, "Spirograph.omega_0")
        positive(self.gain_l, "Spirograph.gain_l")
        positive(self.gain_lag, "Spirograph.gain_lag")

    def circle_centre(self, t: float) -> np.ndarray:
        """The circle's centre at time t h (inertial frame)."""
        a = self.omega_c * t
        return np.array(self.centre) + self.offset * np.array([math.cos(a), math.sin(a)])

    def phases(self, xy, t: float) -> np.ndarray:
        """theta_k: the angle of each vehicle about the circle's centre, in the turning frame."""
        q = self._turning(xy, t)
        return np.arctan2(q[:, 1], q[:, 0] - self.offset)

    def _turning(self, xy, t: float) -> np.ndarray:
        """Positions in the frame turning with the circle (origin r_c, circle centre (d, 0))."""
        p = as_array(xy, "xy", (-1, 2)) - np.array(self.centre)
        c, s = math.cos(self.omega_c * t), math.sin(self.omega_c * t)
        return np.column_stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]])

    def velocity(self, xy, t: float, order=None, desired=None) -> np.ndarray:
        """Inertial velocities (n, 2) km/h of the vehicles at ``xy`` (n, 2) km at time t h.

        order : the vehicles' order in the lag chain (a permutation of range(n)); default
            their index order. desired : the lags (default ``lag_splay_lags(n)``).
        """
        q = self._turning(xy, t)
        rel = q - np.array([self.offset, 0.0])
        r = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-9)
        theta = np.arctan2(rel[:, 1], rel[:, 0])
        n = len(q)
        idx = np.arange(n) if order is None else np.asarray(order, dtype=np.intp)
        u_lag = np.empty(n)
        u_lag[idx] = lag_splay_control(theta[idx], desired, self.gain_lag)
        u_l = -self.gain_l * (r - self.radius)  # l: outward distance from the circle
        e_r = rel / r[:, None]
        e_t = np.column_stack([-e_r[:, 1], e_r[:, 0]])
        v_turn = u_l[:, None] * e_r + (self.radius * (self.omega_0 + u_lag))[:, None] * e_t
        c, s = math.cos(self.omega_c * t), math.sin(self.omega_c * t)
        v = np.column_stack(
            [c * v_turn[:, 0] - s * v_turn[:, 1], s * v_turn[:, 0] + c * v_turn[:, 1]]
        )
        p = as_array(xy, "xy", (-1, 2)) - np.array(self.centre)
        return v + self.omega_c * np.column_stack([-p[:, 1], p[:, 0]])  # + omega_c e_z x (r - r_c)
