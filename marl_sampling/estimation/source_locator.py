"""Localising a hovering rotorcraft from the vertical airspeed beneath it, 3.3.1, (3.46)-(3.50).

A lower, instrumented vehicle carries vertical airspeed probes. The upper vehicle hovers at the
known altitude ``z_s`` at the unknown planar position ``beta = (x_s, y_s)``; its downwash is the
Gaussian jet (3.49) of ``marl_sampling.wind.downwash.JetDownwash``. A ``GridFilter`` over
``(x_s, y_s)`` assimilates each probe reading with the likelihood (3.50), squared as
docs/ARCHITECTURE.md corrects it,

    p(z^i | beta) = exp(-(z^i - w_z(x^i; beta))^2 / sigma^2),                          (3.50)

where ``w_z(x; beta)`` is the jet's vertical air velocity at the probe position ``x`` for a source
at ``(x_s, y_s, z_s)``. Sign convention: the project's, inertial z up, so ``w_z`` is negative in
the downwash (the text's (3.49) gives its magnitude ``w > 0``; (3.50) is the same either way as
long as ``z`` and ``w`` share the convention). The readings of several probes at one time add
their log-likelihoods. A probe on a vehicle that climbs at ``zdot`` reads ``w_z - zdot``: pass
the reading plus ``zdot``.

Evaluation for every candidate. (3.49) depends on the source only through ``x - x_s`` and
``y - y_s``, so the jet of a candidate at ``(x_s, y_s)`` at probe ``x`` equals the jet of the
source at ``(0, 0, z_s)`` at ``x - (x_s, y_s, 0)``: one call of ``JetDownwash``'s kernel on the
(G k) shifted points gives every candidate's prediction, with the formula and its floor on the
depth (``zeta >= C``) exactly as ``JetDownwash`` has them.

Process noise (2.1): ``predict()`` blurs the posterior by a planar random walk of std
``process_noise`` m per call (reflecting at the grid's edges), the process noise 3.3.3 adds to
avoid probability collapse; the estimate then drifts slowly once the jet is no longer detected,
as the text reports.

No detection. A probe far from the jet reads noise around zero; every candidate far from the
probe predicts zero too, so those keep their probability, while candidates whose jet would cover
the probe lose theirs. The posterior stays flat away from the probe's track (negative
information only), and does not collapse onto a wrong point.

Many vehicles. ``SourceLocatorBank`` holds ``n`` independent posteriors of one configuration (one
per vehicle of an env) and steps them together in numba: the same (3.50) update and (2.1) predict
as ``SourceLocator`` (its jet is ``JetDownwash``'s kernel, its blur ``GridFilter``'s operators),
without the per-call Python work that dominates ``SourceLocator`` on small grids. Every loop over
the cells runs along the contiguous axis in SIMD (the exponentials and logarithms of
``_vecmath``, the blur by rows and by diagonals, the likelihood row by row; the indices unsigned,
so that numba's negative-index wraparound does not keep a loop scalar); ``step`` runs predict
and update in one call, each posterior read once. Written for speed, with the same bits as the
plain loops they replace (each sum in its order: ``proximity_flight_v0``'s recorded episodes,
``tests/recorded.py``, pin them; ``tests/twins/source_locator.py`` is their NumPy twin).
"""

from __future__ import annotations

import math

import numpy as np
from numba import get_num_threads, njit, prange

from marl_sampling._validation import (
    as_array,
    finite_scalar,
    flag,
    non_negative,
    positive,
    positive_int,
)
from marl_sampling._vecmath import EXP_MIN, exp_normal, log_normal
from marl_sampling.dynamics.quadrotor import rotation_matrix
from marl_sampling.estimation.grid_filter import GridFilter
from marl_sampling.wind.downwash import JetDownwash, jet_add

_NORMAL_MIN = 2.2250738585072014e-308  # the smallest normal float64 (log_normal's range)


def probe_measurement(field, probe_positions, sigma: float, rng, t: float = 0.0) -> np.ndarray:
    """Vertical air velocity (k,) m/s (z up) of ``field`` at ``probe_positions`` (k, 3) m, plus
    N(0, sigma^2) noise (``sigma`` m/s, >= 0) drawn from ``rng`` (``numpy.random.Generator``)."""
    pts = as_array(probe_positions, "probe_positions", (-1, 3))
    sigma = non_negative(sigma, "sigma")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    w = field.velocity(pts, t)[:, 2]
    return w + rng.normal(0.0, sigma, w.shape) if sigma > 0 else w


class SourceLocator:
    """Recursive Bayes (2.1)-(2.2) over the planar position of a hovering rotorcraft, 3.3.1.

    x_grid, y_grid : strictly increasing candidate positions of the source, m.
    source_altitude : ``z_s``, m, the upper vehicle's known height.
    probe_offsets : (k, 3) probe positions in the lower vehicle's body frame, m, used by
        ``probe_positions``. Default ``((0, 0, 0),)``: one probe at the vehicle's centre.
    sigma : probe noise std of (3.50), m/s, > 0. Default 0.1 (assumed: the pitot class of
        Fig. 2.3; the text only says "chosen based on sensor characteristics").
    jet : a ``JetDownwash`` whose ``W0``, ``C``, ``rho``, ``mu`` are the model's parameters (its
        ``source`` is ignored). Default ``JetDownwash()`` (W0 = 4 m/s, C = 0.5 m, rho = 1.225,
        effective mu = 0.16 Pa s; see there).
    process_noise : random-walk std of ``predict()``, m per call, >= 0. Default 0.005 (assumed:
        called at 20 Hz, a random walk of about 2 cm/s^0.5). On a grid much coarser than the
        step (spacing > 2 ``process_noise``) the cell-integrated blur spreads more slowly than
        the nominal walk (see ``grid_filter``).
    log_prior : log prior on the (nx, ny) grid, default uniform.
    """

    def __init__(
        self,
        x_grid,
        y_grid,
        source_altitude: float,
        probe_offsets=((0.0, 0.0, 0.0),),
        sigma: float = 0.1,
        jet: JetDownwash | None = None,
        process_noise: float = 0.005,
        log_prior=None,
    ):
        self.source_altitude = finite_scalar(source_altitude, "SourceLocator.source_altitude")
        self.probe_offsets = as_array(probe_offsets, "SourceLocator.probe_offsets", (-1, 3))
        if len(self.probe_offsets) == 0:
            raise ValueError("SourceLocator.probe_offsets must hold at least one probe")
        self.sigma = positive(sigma, "SourceLocator.sigma")
        jet = JetDownwash() if jet is None else jet
        if not isinstance(jet, JetDownwash):
            raise ValueError(f"SourceLocator.jet must be a JetDownwash, got {jet!r}")
        self.jet = JetDownwash(
            source=(0.0, 0.0, self.source_altitude), W0=jet.W0, C=jet.C, rho=jet.rho, mu=jet.mu
        )
        self.process_noise = non_negative(process_noise, "SourceLocator.process_noise")
        x = as_array(x_grid, "SourceLocator.x_grid", (-1,))
        y = as_array(y_grid, "SourceLocator.y_grid", (-1,))
        self.filter = GridFilter(
            (x, y), log_prior, boundary="reflect", process_noise=self.process_noise
        )
        self._shift = np.zeros((self.filter.size, 3))
        self._shift[:, :2] = self.filter.grid_points()
        self._params = self.jet.kernel_spec().params

    @property
    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        return self.filter.axes

    def probe_positions(self, vehicle_position, attitude=(0.0, 0.0, 0.0)) -> np.ndarray:
        """(k, 3) inertial probe positions, m, of a vehicle at ``vehicle_position`` (3,) m with
        3-2-1 ``attitude`` (3,) rad: ``x + R offsets`` (R of (3.5))."""
        pos = as_array(vehicle_position, "vehicle_position", (3,))
        att = as_array(attitude, "attitude", (3,))
        rot = np.empty((3, 3))
        rotation_matrix(att[0], att[1], att[2], rot)
        return pos + self.probe_offsets @ rot.T

    def expected_vertical_airspeed(self, probe_positions) -> np.ndarray:
        """(G, k): (3.49)'s vertical air velocity (z up, m/s) at each probe for every candidate
        (C order over ``(x_grid, y_grid)``); see the module docstring."""
        pts = as_array(probe_positions, "probe_positions", (-1, 3))
        shifted = (pts[None, :, :] - self._shift[:, None, :]).reshape(-1, 3)
        out = np.zeros_like(shifted)
        jet_add(self._params, shifted, np.full(len(shifted), -1, np.int64), 0.0, out)
        return out[:, 2].reshape(self.filter.size, len(pts))

    def update(self, probe_positions, measured_vertical_airspeed) -> bool:
        """Assimilate the readings (k,) m/s (z up) of probes at ``probe_positions`` (k, 3) m with
        (3.50). Returns ``True`` if the filter accepted the update (see ``GridFilter.update``)."""
        pts = as_array(probe_positions, "SourceLocator.update probe_positions", (-1, 3))
        z = as_array(measured_vertical_airspeed, "SourceLocator.update measured_vertical_airspeed",
                     (-1,))  # fmt: skip
        if z.shape != (len(pts),):
            raise ValueError(
                f"SourceLocator.update measured_vertical_airspeed must have shape ({len(pts)},) "
                f"(one reading per probe), got {z.shape}"
            )
        d = z[None, :] - self.expected_vertical_airspeed(pts)
        ll = -np.sum(d * d, axis=1) / (self.sigma * self.sigma)
        return self.filter.update(ll)

    def predict(self, process_noise=None) -> None:
        """Blur the posterior by the planar random walk (2.1), std ``process_noise`` m per call
        (default: the constructor's)."""
        self.filter.predict(None if process_noise is None else (process_noise, process_noise))

    def estimate(self, which: str = "map") -> np.ndarray:
        """The source's planar position (2,) m: ``"map"`` (grid MAP) or ``"mean"``."""
        if which == "map":
            return self.filter.map()
        if which == "mean":
            return self.filter.mean()
        raise ValueError(f"which must be 'map' or 'mean', got {which!r}")

    def source(self, which: str = "map") -> np.ndarray:
        """The source's estimated position (3,) m, at ``source_altitude``."""
        return np.append(self.estimate(which), self.source_altitude)

    def jet_estimate(self, which: str = "map") -> JetDownwash:
        """The jet (3.49) of the estimated source (for a planner or a controller)."""
        return JetDownwash(
            source=tuple(self.source(which)),
            W0=self.jet.W0,
            C=self.jet.C,
            rho=self.jet.rho,
            mu=self.jet.mu,
        )

    def posterior(self) -> np.ndarray:
        """(nx, ny) grid-point probabilities, summing to one."""
        return self.filter.posterior()

    def marginal(self, axis: int) -> np.ndarray:
        """Marginal probabilities over x (``axis=0``) or y (``axis=1``)."""
        return self.filter.marginal(axis)

    def reset(self, log_prior=None) -> None:
        """Restart from ``log_prior`` (default uniform)."""
        self.filter.reset(log_prior)


# ----------------------------------------------------------------------------- many vehicles


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _normalise_log(lp, top, prob, probabilities=True):
    """Subtract ``log sum exp`` from the flat log posterior ``lp`` (whose max is ``top``) and
    write the probabilities ``exp(lp)`` (summing to one) into ``prob`` (``probabilities``
    False: ``prob`` is scratch, left unscaled, for a caller that rewrites it next).

    The exponentials are ``_vecmath.exp_normal`` in a loop that compiles to SIMD code (this
    function's flags, as ``estimation.lrt._predict_one``'s); the rare cells more than 708 below
    the maximum take the C library's exp."""
    below = 0
    for g in range(lp.size):  # vectorised
        x = lp[g] - top
        prob[g] = exp_normal(x)
        below += x < EXP_MIN
    if below:
        for g in range(lp.size):
            if lp[g] - top < EXP_MIN:
                prob[g] = math.exp(lp[g] - top)
    acc = 0.0
    for g in range(lp.size):
        acc += prob[g]
    shift = top + math.log(acc)
    inv = 1.0 / acc
    for g in range(lp.size):  # vectorised
        lp[g] -= shift
    if probabilities:
        for g in range(lp.size):  # vectorised
            prob[g] *= inv


@njit(cache=True, error_model="numpy")
def _update_row(lp, prob, gx, gy, jet, probes, readings, inv_sigma2, ex, ey, amp, ll):
    """``bank_update`` of one posterior: lp, prob (nx ny,), probes (k, 3), readings (k,); ex
    (k, nx), ey (k, ny), amp (k,), ll (nx ny,) scratch.

    Each cell's sum over the probes runs in probe order, row by row along y (SIMD; the
    indices unsigned, so that numba's negative-index wraparound does not keep the loops
    scalar). No fused multiply-adds (this function's flags): the bits of (3.50) as written."""
    nx = gx.size
    ny = gy.size
    nyu = np.uint64(ny)
    zs, w0, c, nu = jet[2], jet[3], jet[4], jet[5]
    k = probes.shape[0]
    for q in range(k):
        zeta = zs - probes[q, 2]
        if zeta <= 0.0:  # at or above the source: no jet (e_x = e_y = 0, amp 0)
            amp[q] = 0.0
            for i in range(nx):
                ex[q, i] = 0.0
            for j in range(ny):
                ey[q, j] = 0.0
            continue
        if zeta < c:
            zeta = c
        amp[q] = c / zeta * w0
        a = w0 / (4.0 * zeta * nu)
        for i in range(nx):
            d = probes[q, 0] - gx[i]
            ex[q, i] = math.exp(-a * d * d)
        for j in range(ny):
            d = probes[q, 1] - gy[j]
            ey[q, j] = math.exp(-a * d * d)
    for i in range(nx):
        row = np.uint64(i) * nyu
        for j in range(nyu):
            ll[row + j] = 0.0
        for q in range(k):
            aq = amp[q] * ex[q, i]
            rq = readings[q]
            for j in range(nyu):  # vectorised
                d = rq + aq * ey[q, j]
                ll[row + j] += d * d
    n = nx * ny
    for g in range(n):  # vectorised
        ll[g] = -ll[g] * inv_sigma2
    top = -np.inf
    for g in range(n):
        if ll[g] > top:
            top = ll[g]
    for g in range(n):  # vectorised
        lp[g] += ll[g] - top
    peak = -np.inf
    for g in range(n):
        if lp[g] > peak:
            peak = lp[g]
    _normalise_log(lp, peak, prob)


@njit(cache=True)
def bank_update(log_post, prob, gx, gy, jet, probes, readings, active, inv_sigma2):
    """(3.50) for every active posterior, in place.

    log_post (B, nx * ny) normalised log posteriors over the candidates ``(gx[i], gy[j])``, prob
    (B, nx * ny) their probabilities (rewritten);
    jet the ``JetDownwash`` block ``[x, y, z_s, W0, C, nu]`` (x, y unused); probes (B, k, 3) m;
    readings (B, k) m/s (z up); active (B,) bool; inv_sigma2 = 1 / sigma^2.

    (3.49) at probe ``q`` factorises over the candidates' coordinates,
    ``w = -(C / zeta) W0 e_x[i] e_y[j]`` with ``e_x[i] = exp(-W0 (x_q - gx[i])^2 / (4 zeta nu))``
    (zeta floored at C, nothing at and above the source, as ``jet_add``), so a probe costs
    nx + ny exponentials instead of nx ny.
    """
    k = probes.shape[1]
    ex = np.empty((k, gx.size))
    ey = np.empty((k, gy.size))
    amp = np.empty(k)
    ll = np.empty(gx.size * gy.size)
    for b in range(log_post.shape[0]):
        if active[b]:
            _update_row(log_post[b], prob[b], gx, gy, jet, probes[b], readings[b], inv_sigma2,
                        ex, ey, amp, ll)  # fmt: skip


@njit(cache=True, parallel=True)
def bank_update_threads(log_post, prob, gx, gy, jet, probes, readings, active, inv_sigma2):
    """``bank_update`` with the posteriors spread over numba's threads (each row's arithmetic
    is the serial kernel's: the same posteriors bit for bit at any thread count)."""
    k = probes.shape[1]
    for b in prange(log_post.shape[0]):
        if active[b]:
            ex = np.empty((k, gx.size))
            ey = np.empty((k, gy.size))
            amp = np.empty(k)
            ll = np.empty(gx.size * gy.size)
            _update_row(log_post[b], prob[b], gx, gy, jet, probes[b], readings[b], inv_sigma2,
                        ex, ey, amp, ll)  # fmt: skip


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _predict_row(lp, prob, tx, tx_band, tyd, p, q, probabilities=True):
    """``bank_predict`` of one posterior: lp, prob (nx ny,); tyd (2 H + 1, ny) the diagonals of
    ty (``_diagonals``); p (nx ny,), q (nx, ny + 2 H) scratch, q's H columns on either side
    zero. The exponentials and logarithms are ``_vecmath``'s in SIMD loops
    (``_normalise_log``); cells outside their ranges (more than 708 below the maximum; a
    blurred mass below the smallest normal float) take the C library's.

    Both blurs run along the contiguous axis (SIMD, the indices unsigned so that numba's
    negative-index wraparound does not keep the loops scalar): ``T_x`` row by row over its
    band, ``T_y`` diagonal by diagonal on the padded q. Each cell's sum over m runs in
    ascending order, as the banded product has it; the diagonals' extra terms are exact zeros
    added to a non-negative sum, so the bits are the banded product's."""
    nx = tx.shape[0]
    ny = tyd.shape[1]
    n = nx * ny
    nyu = np.uint64(ny)
    w = np.uint64(tyd.shape[0])
    h = np.uint64(tyd.shape[0] // 2)
    top = -np.inf
    for g in range(n):
        if lp[g] > top:
            top = lp[g]
    below = 0
    for g in range(n):  # vectorised
        x = lp[g] - top
        p[g] = exp_normal(x)
        below += x < EXP_MIN
    if below:
        for g in range(n):
            if lp[g] - top < EXP_MIN:
                p[g] = math.exp(lp[g] - top)
    for i in range(nx):
        for j in range(nyu):
            q[i, h + j] = 0.0
        for m in range(tx_band[i, 0], tx_band[i, 1]):
            t = tx[i, m]
            row = np.uint64(m) * nyu
            for j in range(nyu):  # vectorised
                q[i, h + j] += t * p[row + j]
    for i in range(nx):
        row = np.uint64(i) * nyu
        for j in range(nyu):
            p[row + j] = 0.0  # the blurred mass, reused
        for d in range(w):
            for j in range(nyu):  # vectorised
                p[row + j] += tyd[d, j] * q[i, j + d]
    tiny = 0
    for g in range(n):  # vectorised
        acc = p[g]
        tiny += acc < _NORMAL_MIN
        lp[g] = (
            log_normal(acc if acc >= _NORMAL_MIN else 1.0) + top if acc >= _NORMAL_MIN else lp[g]
        )
    if tiny:  # subnormal masses: the C library's log; zero keeps the log value
        for g in range(n):
            acc = p[g]
            if 0.0 < acc < _NORMAL_MIN:
                lp[g] = math.log(acc) + top
    peak = -np.inf
    for g in range(n):
        if lp[g] > peak:
            peak = lp[g]
    _normalise_log(lp, peak, prob, probabilities)


@njit(cache=True)
def bank_predict(log_post, prob, nx, ny, tx, tx_band, tyd, active):
    """The random-walk blur (2.1) of every active posterior, in place, as ``GridFilter.predict``:
    ``p = T_x p T_y^T`` on ``exp(lp - max)``; cells that underflow keep their log value.

    log_post (B, nx * ny), prob as ``bank_update``; tx (nx, nx) the column-stochastic operator
    of x, tx_band (nx, 2) the range ``[lo, hi)`` of the nonzero entries of each of its rows;
    tyd the operator of y as its diagonals (``_diagonals``).
    """
    p = np.empty(nx * ny)
    q = np.zeros((nx, ny + tyd.shape[0] - 1))
    for b in range(log_post.shape[0]):
        if active[b]:
            _predict_row(log_post[b], prob[b], tx, tx_band, tyd, p, q)


@njit(cache=True, parallel=True)
def bank_predict_threads(log_post, prob, nx, ny, tx, tx_band, tyd, active):
    """``bank_predict`` with the posteriors spread over numba's threads (bit for bit the serial
    kernel's posteriors at any thread count)."""
    for b in prange(log_post.shape[0]):
        if active[b]:
            p = np.empty(nx * ny)
            q = np.zeros((nx, ny + tyd.shape[0] - 1))
            _predict_row(log_post[b], prob[b], tx, tx_band, tyd, p, q)


@njit(cache=True)
def bank_step(log_post, prob, tx, tx_band, tyd, gx, gy, jet, probes, readings, active,
              inv_sigma2):  # fmt: skip
    """``bank_predict`` then ``bank_update`` of every active posterior, row by row (each row
    read once; the predict's probabilities, which the update rewrites, left unscaled): the
    same posteriors bit for bit as the two calls."""
    nx, ny, k = gx.size, gy.size, probes.shape[1]
    p = np.empty(nx * ny)
    q = np.zeros((nx, ny + tyd.shape[0] - 1))
    ex = np.empty((k, nx))
    ey = np.empty((k, ny))
    amp = np.empty(k)
    for b in range(log_post.shape[0]):
        if active[b]:
            _predict_row(log_post[b], prob[b], tx, tx_band, tyd, p, q, False)
            _update_row(log_post[b], prob[b], gx, gy, jet, probes[b], readings[b], inv_sigma2,
                        ex, ey, amp, p)  # fmt: skip


@njit(cache=True, parallel=True)
def bank_step_threads(log_post, prob, tx, tx_band, tyd, gx, gy, jet, probes, readings, active,
                      inv_sigma2, chunks):  # fmt: skip
    """``bank_step`` with the posteriors spread over numba's threads in ``chunks`` contiguous
    chunks (>= 1), each with its own scratch (bit for bit the serial kernel's posteriors at any
    thread count)."""
    nx, ny, k = gx.size, gy.size, probes.shape[1]
    B = log_post.shape[0]
    chunks = max(1, min(B, chunks))
    for c in prange(chunks):
        p = np.empty(nx * ny)
        q = np.zeros((nx, ny + tyd.shape[0] - 1))
        ex = np.empty((k, nx))
        ey = np.empty((k, ny))
        amp = np.empty(k)
        for b in range(c * B // chunks, (c + 1) * B // chunks):
            if active[b]:
                _predict_row(log_post[b], prob[b], tx, tx_band, tyd, p, q, False)
                _update_row(log_post[b], prob[b], gx, gy, jet, probes[b], readings[b],
                            inv_sigma2, ex, ey, amp, p)  # fmt: skip


def _band(op: np.ndarray) -> np.ndarray:
    """(n, 2) int64: the range [lo, hi) of each row's nonzero entries."""
    nz = op != 0.0
    lo = np.argmax(nz, axis=1)
    hi = op.shape[1] - np.argmax(nz[:, ::-1], axis=1)
    return np.ascontiguousarray(np.column_stack((lo, hi)), dtype=np.int64)


def _diagonals(op: np.ndarray) -> np.ndarray:
    """(2 H + 1, n): ``d[h + H, j] = op[j, j + h]`` for |h| <= H (zero off the matrix), H the
    widest reach of a row's nonzero entries from the diagonal."""
    n = op.shape[0]
    band = _band(op)
    rows = np.arange(n)
    H = int(max(np.max(rows - band[:, 0]), np.max(band[:, 1] - 1 - rows), 0))
    d = np.zeros((2 * H + 1, n))
    for h in range(-H, H + 1):
        j = rows[(rows + h >= 0) & (rows + h < n)]
        d[h + H, j] = op[j, j + h]
    return d


@njit(cache=True)
def bank_probe_positions(positions, attitudes, offsets, out):
    """out (B, k, 3) = x_b + R_b offsets (R of (3.5)) for positions, attitudes (B, 3)."""
    R = np.empty((3, 3))
    for b in range(positions.shape[0]):
        rotation_matrix(attitudes[b, 0], attitudes[b, 1], attitudes[b, 2], R)
        for q in range(offsets.shape[0]):
            for a in range(3):
                out[b, q, a] = (
                    positions[b, a]
                    + R[a, 0] * offsets[q, 0]
                    + R[a, 1] * offsets[q, 1]
                    + R[a, 2] * offsets[q, 2]
                )


class SourceLocatorBank:
    """``n`` independent ``SourceLocator`` posteriors of one configuration, stepped in numba.

    n : number of posteriors (vehicles). The other arguments are ``SourceLocator``'s, passed on
    to the ``template`` locator that validates them; its ``log_prior`` is shared by all.
    ``update`` and ``predict`` take an ``active`` mask (B,) (default all): a finished vehicle's
    posterior stays as it is. ``locator(b)`` gives posterior ``b`` as a ``SourceLocator``.

    ``rows`` (``reset``, ``update``, ``predict``, ``map``): a slice of the posteriors to work on
    alone, the arrays and masks then of its length (a batched env holds the N posteriors of each
    of its B copies in one bank of B N rows, and resets or senses one copy at a time).

    ``threaded`` (keyword, default False): ``update`` and ``predict`` spread the posteriors over
    numba's threads (``numba.set_num_threads``); the same posteriors bit for bit.
    """

    def __init__(self, n: int, *locator_args, threaded: bool = False, **locator_kwargs):
        self.n = positive_int(n, "SourceLocatorBank.n")
        self.threaded = flag(threaded, "SourceLocatorBank.threaded")
        self._update = bank_update_threads if self.threaded else bank_update
        self._predict = bank_predict_threads if self.threaded else bank_predict
        self.template = SourceLocator(*locator_args, **locator_kwargs)
        t = self.template
        self.shape = t.filter.shape
        self._prior = np.array(t.filter.log_posterior).ravel()
        ops = []
        for axis in (0, 1):
            if t.process_noise == 0.0 or self.shape[axis] == 1:
                ops.append(np.eye(self.shape[axis]))
            else:
                ops.append(t.filter.transition_matrix(axis, t.process_noise))
        self._tx, self._ty = (np.ascontiguousarray(o) for o in ops)
        self._tx_band, self._tyd = _band(self._tx), _diagonals(self._ty)
        self._offsets = np.ascontiguousarray(t.probe_offsets)
        self.log_post = np.empty((self.n, t.filter.size))
        self.prob = np.empty((self.n, t.filter.size))
        self.reset()

    @property
    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        return self.template.axes

    @property
    def n_probes(self) -> int:
        return len(self._offsets)

    def reset(self, rows: slice | None = None) -> None:
        """Every posterior (of ``rows``) back to the prior."""
        r = self._rows(rows)
        self.log_post[r] = self._prior
        self.prob[r] = np.exp(self._prior)

    def _rows(self, rows) -> slice:
        if rows is None:
            return slice(None)
        if not isinstance(rows, slice) or rows.step not in (None, 1):
            raise ValueError(f"rows must be a slice of step 1, got {rows!r}")
        return rows

    def _count(self, rows) -> int:
        return len(range(*self._rows(rows).indices(self.n)))

    def _mask(self, active, n=None) -> np.ndarray:
        n = self.n if n is None else n
        if active is None:
            return np.ones(n, np.bool_)
        m = np.asarray(active, dtype=np.bool_)
        if m.shape != (n,):
            raise ValueError(f"active must have shape ({n},), got {m.shape}")
        return m

    def probe_positions(self, positions, attitudes, rows=None, check: bool = True) -> np.ndarray:
        """(n, k, 3) inertial probe positions, m, of vehicles at ``positions`` (n, 3) m with
        3-2-1 ``attitudes`` (n, 3) rad. ``check=False``: the arrays are float64 of the right
        shapes (a batched env's own), not checked."""
        n = self._count(rows)
        if check:
            pos = as_array(positions, "positions", (n, 3))
            att = as_array(attitudes, "attitudes", (n, 3))
        else:
            pos, att = np.ascontiguousarray(positions), np.ascontiguousarray(attitudes)
        out = np.empty((n, self.n_probes, 3))
        bank_probe_positions(pos, att, self._offsets, out)
        return out

    def update(self, probe_positions, readings, active=None, rows=None, check=True) -> None:
        """(3.50) for each posterior ``b`` with the readings (n, k) m/s (z up) of its probes at
        ``probe_positions`` (n, k, 3) m (``check=False`` as in ``probe_positions``)."""
        pts, z, mask, r = self._update_args(probe_positions, readings, active, rows, check)
        t = self.template
        gx, gy = t.axes
        lp, prob = self.log_post[r], self.prob[r]
        self._update(lp, prob, gx, gy, t._params, pts, z, mask, 1.0 / t.sigma**2)

    def _update_args(self, probe_positions, readings, active, rows, check):
        """``update``'s arrays, checked (``check``), its mask and its rows."""
        k, n, r = self.n_probes, self._count(rows), self._rows(rows)
        if check:
            pts = as_array(probe_positions, "SourceLocatorBank.update probe_positions", (n, k, 3))
            z = as_array(readings, "SourceLocatorBank.update readings", (n, k))
        else:
            pts, z = np.ascontiguousarray(probe_positions), np.ascontiguousarray(readings)
        return pts, z, self._mask(active, n), r

    def step(self, probe_positions, readings, active=None, rows=None, check=True) -> None:
        """``predict`` then ``update`` (the same arguments and posteriors, bit for bit) in one
        kernel call that reads each posterior once."""
        if self.template.process_noise == 0.0:
            self.update(probe_positions, readings, active, rows, check)
            return
        pts, z, mask, r = self._update_args(probe_positions, readings, active, rows, check)
        t = self.template
        gx, gy = t.axes
        args = (self.log_post[r], self.prob[r], self._tx, self._tx_band, self._tyd, gx, gy,
                t._params, pts, z, mask, 1.0 / t.sigma**2)  # fmt: skip
        if self.threaded:  # four chunks of rows per thread
            bank_step_threads(*args, 4 * get_num_threads())
        else:
            bank_step(*args)

    def predict(self, active=None, rows=None) -> None:
        """The process-noise blur (2.1) of each active posterior (``process_noise`` per call)."""
        if self.template.process_noise == 0.0:
            return
        nx, ny = self.shape
        r = self._rows(rows)
        self._predict(
            self.log_post[r],
            self.prob[r],
            nx,
            ny,
            self._tx,
            self._tx_band,
            self._tyd,
            self._mask(active, self._count(rows)),
        )

    def posterior(self) -> np.ndarray:
        """(n, nx, ny) grid-point probabilities, each summing to one (a copy of ``prob``)."""
        return self.prob.reshape(self.n, *self.shape).copy()

    def map(self, rows=None) -> np.ndarray:
        """(n, 2) MAP grid points, m (the first on ties)."""
        gx, gy = self.axes
        i, j = np.divmod(np.argmax(self.log_post[self._rows(rows)], axis=1), self.shape[1])
        return np.column_stack((gx[i], gy[j]))

    def mean_std(self) -> tuple[np.ndarray, np.ndarray]:
        """Posterior means (n, 2) m and standard deviations (n, 2) m of ``(x_s, y_s)``."""
        gx, gy = self.axes
        p = self.posterior()
        px, py = p.sum(axis=2), p.sum(axis=1)
        mean = np.column_stack((px @ gx, py @ gy))
        var = np.column_stack((px @ gx**2, py @ gy**2)) - mean**2
        return mean, np.sqrt(np.maximum(var, 0.0))

    def locator(self, b: int) -> SourceLocator:
        """Posterior ``b`` as a new ``SourceLocator`` (a copy; later steps do not change it)."""
        if isinstance(b, bool) or not isinstance(b, (int, np.integer)) or not 0 <= b < self.n:
            raise ValueError(f"b must be an index in [0, {self.n}), got {b!r}")
        t = self.template
        gx, gy = t.axes
        jet = JetDownwash(W0=t.jet.W0, C=t.jet.C, rho=t.jet.rho, mu=t.jet.mu)
        return SourceLocator(
            gx, gy, t.source_altitude, t.probe_offsets, t.sigma, jet, t.process_noise,
            self.log_post[b].reshape(self.shape),
        )  # fmt: skip
