"""Likelihood-ratio tracker (LRT) of section 4.2 on an n x n grid, (2.3)–(2.5), (4.1)–(4.4).

The map holds P, the log-likelihood ratio of "a target is in this cell" (2.3); the temperature
of chapter 4 is T = -P. Each camera frame of each vehicle updates P by (4.4),

    log L(z | theta) = m (z - m / 2),        m = z(P_d) - z(P_f)   (4.1),

uniformly inside a disc of radius rho_target around each reported detection (the response z of
a detection) and uniformly over the rest of the footprint (the response z of "no detection"),
each vehicle's update scaled by 1 / N as the text does (4.3 end). After the updates the surface
is normalised by subtracting its mean (Algorithm 1 line 8, as the text describes it).

Responses: two sensor models (``SENSOR_MODELS``; the env's ``sensor_model``). ``"text"`` is
4.2.1 as printed: every reported bounding box, a true detection or a false alarm, carries the
response z = m + w and the rest of the footprint z = w, w unit normal ((4.2)–(4.3), the
paragraph after (4.4)). The mean update per frame before the 1 / N scaling is then +m^2 / 2 =
4.28 in a detection disc, true or false, and -m^2 / 2 = -4.28 elsewhere in the footprint; a
frame without a report raises a cell when w > m / 2, with probability 1 - Phi(m / 2) = 7.2 %.

``"report_conditioned"`` (the default, the project's reading) is the
signal-detection reading of 4.2.1. The sensitivity (4.1) is that of a binary sensor with
unit-normal response noise w: the response is z = m + w over a target and z = w elsewhere, and
the sensor reports a detection when z exceeds the criterion c = -z(P_f) (then a target is
reported with probability P(m + w > c) = P_d and a false alarm with probability P_f). A reported
detection therefore carries a response drawn from N(m, 1) (or N(0, 1) for a false alarm)
conditioned on z > c, and "no detection" a response from N(0, 1) conditioned on z < c. The
criterion lies below m / 2 exactly when z(P_d) > -z(P_f), that is P_d + P_f > 1 (the text's
0.95 and 0.10: c = 1.28 < m / 2 = 1.46); then a frame without a detection never raises any cell's
P, while a detection usually lowers the temperature. For P_d + P_f < 1 a
response in (m / 2, c) raises its cells, by at most m (c - m / 2) / N per frame (P_d = 0.8,
P_f = 0.1: 0.47 / N), as a continuous response just below the criterion should: it is nearer m
than 0. Its mean updates per frame for 0.95 / 0.10 are 4.60 (true detection), 0.85 (false
alarm) and -4.85 (no report): the tracker learns from the truth of a report, which a binary
camera does not tell it. ``sensor_responses`` draws either model's responses; the env uses
``responses_of_uniforms``, the same draws from its uniforms.

Predict: the random-walk target model (the heat equation of 4.2.2) diffuses probability, not its
logarithm (docs/ARCHITECTURE.md): the map is exponentiated after subtracting its maximum
(range), diffused by the ADI scheme of ``estimation.diffusion`` with Neumann boundaries,
floored at exp(-700) and returned to the log domain.

Declaration: a target is declared when the coldest cell's temperature is below T_0, at the
centre of the cold region around it (see ``declare``). The declared disc of radius
``reset_radius`` is then reset to the map's mean (no information: the mean is 0 after
normalisation), and for ``ignore_time`` s detections within ``ignore_radius`` of the declared
point are ignored (4.4.1 ignores them within 0.5 m; the text keeps the zone for the experiment,
a continuing search needs it to expire). The reset also clears the cells colder than T_0 within
``reset_radius + rho_target`` (the rest of the same cluster of detection discs), and a cold spot
inside an active zone is reset without a new declaration.

Grid convention: ``P[i, j]`` is the cell centred at x = x_min + (i + 1/2) dx,
y = y_min + (j + 1/2) dx (i along x, j along y).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit, prange
from scipy.special import ndtr, ndtri

from marl_sampling._validation import as_array, one_of, positive, positive_int
from marl_sampling._vecmath import EXP_MIN, exp_normal, log_normal
from marl_sampling.estimation.diffusion import (
    ADIDiffuser,
    adi_shifted,
    column_minima,
    lowest,
)

LOG_FLOOR = -700.0  # exp(LOG_FLOOR) is the smallest likelihood ratio kept by the predict step
MAX_DECLARATIONS = 4  # targets declared per step at most (``declare``)


def z_transform(p):
    """z(p) = sqrt(2) erf^-1(2 p - 1), the standard-normal quantile of 4.2.1."""
    return ndtri(np.asarray(p, dtype=np.float64))


def sensitivity(p_d: float, p_f: float) -> float:
    """m = z(P_d) - z(P_f) (4.1); 0.95 / 0.10 gives 2.926."""
    if not (0.0 < p_f < p_d < 1.0):
        raise ValueError(f"need 0 < P_f < P_d < 1, got P_d = {p_d!r}, P_f = {p_f!r}")
    return float(z_transform(p_d) - z_transform(p_f))


def log_likelihood_ratio(z, m: float):
    """log L(z | theta) = m (z - m / 2) (4.4)."""
    return m * (np.asarray(z, dtype=np.float64) - 0.5 * m)


SENSOR_MODELS = ("report_conditioned", "text")  # the first is the default (module docstring)
TRUE_HIT, FALSE_HIT, MISS = 0, 1, 2  # the kinds of ``responses_of_uniforms``


def sensor_responses(
    rng: np.random.Generator,
    p_f: float,
    m: float,
    n_hit_true: int,
    n_hit_false: int,
    n_miss: int,
    sensor_model: str = SENSOR_MODELS[0],
):
    """Responses z for reported true detections, false alarms and no-detection regions.

    Drawn by inverse-CDF from one uniform each (``responses_of_uniforms``) under
    ``sensor_model`` (module docstring). Returns three arrays of lengths ``n_hit_true``,
    ``n_hit_false``, ``n_miss``.
    """
    a, b = n_hit_true, n_hit_true + n_hit_false
    kind = np.full(b + n_miss, MISS, np.int8)
    kind[:a] = TRUE_HIT
    kind[a:b] = FALSE_HIT
    z = responses_of_uniforms(rng.random(b + n_miss), kind, p_f, m, sensor_model)
    return z[:a], z[a:b], z[b:]


def responses_of_uniforms(
    u: np.ndarray, kind: np.ndarray, p_f: float, m: float, sensor_model: str = SENSOR_MODELS[0]
) -> np.ndarray:
    """The responses z of uniforms u, each of ``kind`` ``TRUE_HIT``, ``FALSE_HIT`` or ``MISS``:
    its quantile in its range, shifted. ``"report_conditioned"``: N(m, 1) given z > c, N(0, 1)
    given z > c and N(0, 1) given z < c; ``"text"``: m + N(0, 1) for both kinds of report and
    N(0, 1) for the rest of a footprint. Elementwise, so the batched env transforms every copy's
    draws at once."""
    lo, span, shift = _kind_tables(p_f, m, one_of(sensor_model, "sensor_model", SENSOR_MODELS))
    z = ndtri(lo[kind] + u * span[kind])  # one quantile call for all three kinds
    z += shift[kind]
    return z


@functools.lru_cache(maxsize=64)
def _kind_tables(p_f: float, m: float, sensor_model: str):
    """Per kind (``TRUE_HIT``, ``FALSE_HIT``, ``MISS``): the lower end and the width of the
    uniform's range in the standard normal's CDF, and the shift of the response."""
    if sensor_model == "text":
        return np.zeros(3), np.ones(3), np.array([m, m, 0.0])
    c = -float(z_transform(p_f))  # the criterion
    lo_t, lo_f = float(ndtr(c - m)), float(ndtr(c))  # P(m + w < c), P(w < c)
    return (
        np.array([lo_t, lo_f, 0.0]),
        np.array([1.0 - lo_t, 1.0 - lo_f, lo_f]),
        np.array([m, 0.0, 0.0]),
    )


def expected_information_gain(q, p_d: float, p_f: float):
    """Mutual information (nats) between a binary report and the target location, (4.7)–(4.10).

    q : prior probability that the target is inside the footprint. The report is positive with
    probability P_f + (P_d - P_f) q; the information is the entropy of the report minus its
    expected conditional entropy. Increasing in q while q is small (Theorem 4.3.1).
    """
    q = np.clip(np.asarray(q, dtype=np.float64), 0.0, 1.0)

    def h(p):
        p = np.clip(p, 1e-300, 1.0)
        r = np.clip(1.0 - p, 1e-300, 1.0)
        return -(p * np.log(p) + r * np.log(r))

    return h(p_f + (p_d - p_f) * q) - q * h(p_d) - (1.0 - q) * h(p_f)


@njit(cache=True)
def footprint_update(
    P, x0, y0, dx, centres, radii, det_xy, det_owner, z_det, z_miss, m, scale, rho_target, seen
):
    """Add the (4.4) updates of every vehicle's frame to P in place; mark footprint cells in seen.

    centres (N, 2) m, radii (N,) m: footprints. det_xy (K, 2) m, det_owner (K,) vehicle index,
    z_det (K,) responses of the detections; z_miss (N,) response of each footprint's remainder.
    A cell inside a detection disc of its vehicle takes that detection's update (the first one if
    discs overlap); every other cell of the footprint takes the no-detection update.
    """
    n0, n1 = P.shape
    r2 = rho_target * rho_target
    mine = np.empty(det_xy.shape[0], np.int64)  # this vehicle's detections, in report order
    ey2 = np.empty(n1)  # (y - cy)^2 of the cells' centres
    for j in range(centres.shape[0]):
        cx, cy, rad = centres[j, 0], centres[j, 1], radii[j]
        miss = scale * m * (z_miss[j] - 0.5 * m)
        # cells of the footprint and of this vehicle's detection discs
        reach = rad
        n_mine = 0
        for d in range(det_xy.shape[0]):
            if det_owner[d] == j:
                mine[n_mine] = d
                n_mine += 1
                e = math.hypot(det_xy[d, 0] - cx, det_xy[d, 1] - cy) + rho_target
                if e > reach:
                    reach = e
        i_lo = max(0, int(math.floor((cx - reach - x0) / dx)))
        i_hi = min(n0 - 1, int(math.floor((cx + reach - x0) / dx)))
        j_lo = max(0, int(math.floor((cy - reach - y0) / dx)))
        j_hi = min(n1 - 1, int(math.floor((cy + reach - y0) / dx)))
        if n_mine == 0:  # most frames: the footprint's cells only, without branches
            for b in range(j_lo, j_hi + 1):
                ey = y0 + (b + 0.5) * dx - cy
                ey2[b] = ey * ey
            for a in range(i_lo, i_hi + 1):
                ex = x0 + (a + 0.5) * dx - cx
                ex2 = ex * ex
                for b in range(j_lo, j_hi + 1):
                    inside = ex2 + ey2[b] <= rad * rad
                    v = P[a, b]
                    P[a, b] = v + miss if inside else v
                    seen[a, b] = seen[a, b] | inside
            continue
        for a in range(i_lo, i_hi + 1):
            x = x0 + (a + 0.5) * dx
            for b in range(j_lo, j_hi + 1):
                y = y0 + (b + 0.5) * dx
                ex = x - cx
                ey = y - cy
                inside = ex * ex + ey * ey <= rad * rad
                if inside:
                    seen[a, b] = True
                upd = miss
                hit = False
                for q in range(n_mine):
                    d = mine[q]
                    ex = x - det_xy[d, 0]
                    ey = y - det_xy[d, 1]
                    if ex * ex + ey * ey <= r2:
                        upd = scale * m * (z_det[d] - 0.5 * m)
                        hit = True
                        break
                if hit or inside:
                    P[a, b] += upd


@njit(cache=True)
def outside_zones(det_xy, zones, t, radius, keep):
    """keep[d] = detection d (K, 2) m lies farther than ``radius`` from every zone (x, y,
    expiry) of ``zones`` still active at time t (expiry > t)."""
    for d in range(det_xy.shape[0]):
        keep[d] = True
        for q in range(zones.shape[0]):
            if zones[q, 2] > t:
                ex = det_xy[d, 0] - zones[q, 0]
                ey = det_xy[d, 1] - zones[q, 1]
                if not math.sqrt(ex * ex + ey * ey) > radius:
                    keep[d] = False
                    break


def normalise_maps(P: np.ndarray) -> np.ndarray:
    """Subtract its mean from each of B maps P (B, n, n), in place (Algorithm 1 line 8);
    returns each map's maximum after it (B,), which the declaration and predict steps need."""
    return _subtract_max(P, P.reshape(len(P), -1).mean(axis=1))


@njit(cache=True)
def _subtract_max(P, means):
    """P[b] -= means[b] for each map, in place; returns each map's maximum after it (B,), as
    a row-major scan of ``max`` finds it. The running maxima of the columns alternate between two
    rows (``estimation.diffusion.column_minima``'s way, which vectorises; the scan's chain of
    compare-and-selects was most of this pass). A tie is told apart only by a zero's sign, so a
    zero maximum is found again by the scan. For finite maps (the tracker's always are)."""
    B, nx, ny = P.shape
    tops = np.empty(B)
    lanes = np.empty((2, ny))
    for b in range(B):
        Pb = P[b]
        mean = means[b]
        for j in range(ny):
            lanes[0, j] = Pb[0, j] - mean
        for i in range(nx):
            src = i & 1
            dst = 1 - src
            for j in range(ny):
                v = Pb[i, j] - mean
                Pb[i, j] = v
                m = lanes[src, j]
                lanes[dst, j] = v if v > m else m
        last = nx & 1
        top = lanes[last, 0]
        for j in range(1, ny):
            top = max(top, lanes[last, j])
        if top == 0.0:
            top = Pb[0, 0]
            for i in range(nx):
                for j in range(ny):
                    top = max(top, Pb[i, j])
        tops[b] = top
    return tops


def predict_maps(P: np.ndarray, diffuser: ADIDiffuser, tops=None, threads: bool = False) -> None:
    """The predict step (4.2.2) of B maps P (B, n, n) in place: the likelihood ratio, scaled by
    its maximum, diffused by ``diffuser``, floored at exp(LOG_FLOOR), back to the log domain.
    One fused kernel per map (the exponentials and logarithms are most of a batched step; the
    map stays in cache between the passes), the arithmetic of the NumPy passes it replaced
    with vectorised exp and log (``marl_sampling._vecmath``, within 1 ulp of NumPy's;
    ``tests/estimation/test_lrt.py`` checks the maps against the NumPy passes). ``tops`` (B,):
    the maps' maxima when the caller has them (``normalise_maps`` returns them). ``threads``:
    spread the maps over numba's threads (``numba.set_num_threads``); the same maps."""
    d = diffuser
    known = tops is not None
    tops = np.asarray(tops, dtype=np.float64) if known else np.empty(len(P))
    kernel = _predict_kernel_threads if threads else _predict_kernel
    bad = kernel(
        tops,
        known,
        P,
        d._work,
        d.diffusivity > 0.0,
        d._m_x,
        d._g_x,
        d._s_x,
        d._m_y,
        d._g_y,
        d._s_y,
        math.exp(LOG_FLOOR),
    )
    if bad >= 0:
        raise ValueError(f"the likelihood map of copy {bad} is not finite")


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _predict_one(Pb, top, known, ratio, work, diffuse, m_x, g_x, s_x, m_y, g_y, s_y, floor):
    """One map of ``predict_maps``; False if it holds a non-finite value.

    The exponentials and logarithms are ``_vecmath``'s (this function's flags, NumPy's error
    model and fused multiply-adds, let LLVM vectorise their loops); the rare cells more than
    708 below the maximum (a normal exp_normal's range) take the C library's exp. The ADI step
    is ``estimation.diffusion.adi_shifted``, inlined (with this function's fused multiply-adds,
    as the recorded episodes have them, whatever the order of compilation), and ``_adi_step``'s
    two other passes are its own (``column_minima``, the minimum of the ratio and its finite
    check) and fused into this function's logarithm pass (adding the minimum back).
    """
    nx, ny = Pb.shape
    if not known:
        top = Pb[0, 0]
        for i in range(nx):
            for j in range(ny):
                top = max(top, Pb[i, j])
    if not math.isfinite(top):
        return False
    # each pass runs over the map as one line of cells (a row's 50 cells left a scalar rest)
    cells = nx * ny
    flat, rflat = Pb.reshape(cells), ratio.reshape(cells)
    below = 0  # a count, not a min: a min's branches would keep the loop scalar
    for q in range(cells):
        x = flat[q] - top
        rflat[q] = exp_normal(x)
        below += x < EXP_MIN
    if below:
        for q in range(cells):
            if flat[q] - top < EXP_MIN:
                rflat[q] = math.exp(flat[q] - top)
    lo = 0.0  # the ratio is >= +0, so r + 0.0 is r bit for bit
    if diffuse:
        lanes = work[:2]  # before the ADI step uses work
        if column_minima(ratio, lanes):
            return False
        lo = lowest(lanes[nx & 1])
        adi_shifted(ratio, ratio, work, lo, m_x, g_x, s_x, m_y, g_y, s_y)
    nonfinite = 0  # a count: a flag's reduction vectorises worse
    for q in range(cells):
        r = rflat[q] + lo
        nonfinite += (r - r) != 0.0  # 0 for finite r, NaN otherwise
        flat[q] = log_normal(r if r > floor else floor) + top
    return nonfinite == 0


@njit(cache=True)
def _predict_kernel(tops, known, P, work, diffuse, m_x, g_x, s_x, m_y, g_y, s_y, floor):
    """``predict_maps``' loop: -1, or the first copy whose map has a non-finite value."""
    ratio = np.empty(P.shape[1:])
    for b in range(P.shape[0]):
        if not _predict_one(
            P[b], tops[b], known, ratio, work, diffuse, m_x, g_x, s_x, m_y, g_y, s_y, floor
        ):
            return b
    return -1


@njit(cache=True, parallel=True)
def _predict_kernel_threads(tops, known, P, work, diffuse, m_x, g_x, s_x, m_y, g_y, s_y, floor):
    """``_predict_kernel`` with the copies spread over numba's threads (each copy's arithmetic
    is the serial kernel's, so the maps are the same bit for bit at any thread count)."""
    ok = np.ones(P.shape[0], np.bool_)
    for b in prange(P.shape[0]):
        ratio = np.empty(P.shape[1:])
        scratch = np.empty(P.shape[1:])
        ok[b] = _predict_one(
            P[b], tops[b], known, ratio, scratch, diffuse, m_x, g_x, s_x, m_y, g_y, s_y, floor
        )
    for b in range(P.shape[0]):
        if not ok[b]:
            return b
    return -1


@njit(cache=True)
def update_batch(
    P,
    seen,
    x0,
    y0,
    dx,
    centres,
    radii,
    crashed,
    det_xy,
    det_owner,
    det_target,
    n_det,
    z,
    z_off,
    zones,
    n_zones,
    t,
    ignore_radius,
    m,
    scale,
    rho_target,
):
    """One frame of every vehicle of B copies, (4.4) as ``LikelihoodRatioTracker.update`` does it
    (without the normalisation; ``normalise_maps`` follows), after the tracker's filters.

    P, seen (B, n, n); centres (B, N, 2), radii (B, N), crashed (B, N); the frames of
    ``camera.frames_batch``: det_xy (B, K, 2), det_owner, det_target (B, K), n_det (B,) reports;
    z : every copy's responses one after another, copy b's from z_off[b]: its true reports' (in
    report order), its false alarms', then its N footprints' remainders (``sensor_responses``'
    order); zones (B, Z, 3) with n_zones (B,) rows each, t (B,) s: a report within
    ``ignore_radius`` of a zone still active at t is dropped, and so is a crashed vehicle's (its
    footprint has radius 0).
    """
    B, N = radii.shape
    K = det_xy.shape[1]
    xy = np.empty((K, 2))
    own = np.empty(K, np.int64)
    zd = np.empty(K)
    keep = np.empty(K, np.bool_)
    rad = np.empty(N)
    for b in range(B):
        k = n_det[b]
        n_t = 0
        for d in range(k):
            if det_target[b, d] >= 0:
                n_t += 1
        i_t, i_f = 0, 0
        for d in range(k):
            if det_target[b, d] >= 0:
                zd[d] = z[z_off[b] + i_t]
                i_t += 1
            else:
                zd[d] = z[z_off[b] + n_t + i_f]
                i_f += 1
        miss = z[z_off[b] + k : z_off[b] + k + N]
        outside_zones(det_xy[b, :k], zones[b, : n_zones[b]], t[b], ignore_radius, keep[:k])
        q = 0
        for d in range(k):
            if keep[d] and not crashed[b, det_owner[b, d]]:
                xy[q, 0] = det_xy[b, d, 0]
                xy[q, 1] = det_xy[b, d, 1]
                own[q] = det_owner[b, d]
                zd[q] = zd[d]
                q += 1
        for j in range(N):
            rad[j] = 0.0 if crashed[b, j] else radii[b, j]
        footprint_update(
            P[b],
            x0,
            y0,
            dx,
            centres[b],
            rad,
            xy[:q],
            own[:q],
            zd[:q],
            miss,
            m,
            scale,
            rho_target,
            seen[b],
        )


class LikelihoodRatioTracker:
    """The LRT map over a square domain; see the module docstring.

    n : cells per side. bounds : (x_min, x_max, y_min, y_max) m, square cells of side
    (x_max - x_min) / n. p_d, p_f : detection and false-alarm probabilities. rho_target : m,
    radius of a detection's disc. diffusivity : m^2/s of the random-walk target model. dt : s per
    predict. n_vehicles : N of the 1/N update scaling. threshold : T_0 (temperature, < 0).
    reset_radius, ignore_radius : m. ignore_time : s.
    """

    def __init__(
        self,
        n: int = 50,
        bounds=(-5.0, 5.0, -5.0, 5.0),
        p_d: float = 0.95,
        p_f: float = 0.10,
        rho_target: float = 0.5,
        diffusivity: float = 0.5,
        dt: float = 0.03,
        n_vehicles: int = 1,
        threshold: float = -15.0,
        reset_radius: float = 0.5,
        ignore_radius: float = 0.5,
        ignore_time: float = 10.0,
        arrays=None,
    ):
        """``arrays`` : optional ``(P, seen)``, the (n, n) float64 and bool arrays the tracker
        keeps its map in (a batched env passes views of its (B, n, n) arrays)."""
        self.n = positive_int(n, "n")
        if self.n < 3:
            raise ValueError(f"n must be at least 3, got {n}")
        x_min, x_max, y_min, y_max = (float(v) for v in bounds)
        if not (x_max > x_min and y_max > y_min):
            raise ValueError(
                f"bounds must be (x_min, x_max, y_min, y_max) increasing, got {bounds}"
            )
        if not math.isclose(x_max - x_min, y_max - y_min):
            raise ValueError(f"bounds must be square (square cells), got {bounds}")
        self.bounds = (x_min, x_max, y_min, y_max)
        self.dx = (x_max - x_min) / self.n
        self.m = sensitivity(p_d, p_f)
        self.p_d, self.p_f = float(p_d), float(p_f)
        self.rho_target = positive(rho_target, "rho_target")
        self.scale = 1.0 / positive_int(n_vehicles, "n_vehicles")
        if threshold >= 0:
            raise ValueError(f"threshold T_0 must be negative, got {threshold}")
        self.threshold = float(threshold)
        self.reset_radius = positive(reset_radius, "reset_radius")
        self.ignore_radius = positive(ignore_radius, "ignore_radius")
        self.ignore_time = positive(ignore_time, "ignore_time")
        self.dt = positive(dt, "dt")
        self._diffuser = ADIDiffuser((self.n, self.n), diffusivity, self.dt, self.dx)
        centres = x_min + (np.arange(self.n) + 0.5) * self.dx
        self.x_centres = centres
        self.y_centres = y_min + (np.arange(self.n) + 0.5) * self.dx
        self._X, self._Y = np.meshgrid(self.x_centres, self.y_centres, indexing="ij")
        if arrays is None:
            arrays = (np.zeros((self.n, self.n)), np.zeros((self.n, self.n), np.bool_))
        self.P, self.seen = arrays
        if self.P.shape != (self.n, self.n) or self.P.dtype != np.float64:
            raise ValueError(f"arrays[0] must be a float64 ({self.n}, {self.n}) array")
        if self.seen.shape != (self.n, self.n) or self.seen.dtype != np.bool_:
            raise ValueError(f"arrays[1] must be a bool ({self.n}, {self.n}) array")
        self.reset()

    def reset(self) -> None:
        """Uniform prior P = 0, no declared targets (in place)."""
        self.P[...] = 0.0
        self.seen[...] = False
        self.ignore_zones = np.zeros((0, 3))  # x, y, expiry time (s)

    @property
    def temperature(self) -> np.ndarray:
        """T = -P (n, n)."""
        return -self.P

    def active_zones(self, t: float) -> np.ndarray:
        z = self.ignore_zones
        return z[z[:, 2] > t]

    def filter_detections(self, det_xy, det_owner, z_det, t: float):
        """Drop detections within ``ignore_radius`` of a declared target still in its zone."""
        zones = self.active_zones(t)
        if len(zones) == 0 or len(det_xy) == 0:
            return det_xy, det_owner, z_det
        keep = np.empty(len(det_xy), np.bool_)
        outside_zones(
            np.ascontiguousarray(det_xy, dtype=np.float64), zones, t, self.ignore_radius, keep
        )
        return det_xy[keep], det_owner[keep], z_det[keep]

    @property
    def coverage(self) -> float:
        """Fraction of cells that have been inside a footprint since ``reset``."""
        return float(np.count_nonzero(self.seen)) / self.seen.size

    def update(self, centres, radii, det_xy, det_owner, z_det, z_miss, normalise=True) -> None:
        """One frame of every vehicle: (4.4) scaled by 1/N, then (by default) mean normalisation.

        centres (N, 2) m and radii (N,) m of the footprints; det_xy (K, 2) m, det_owner (K,),
        z_det (K,) the reported detections and their responses; z_miss (N,) the responses of
        the footprints' remainders.
        """
        x0, _, y0, _ = self.bounds
        footprint_update(
            self.P,
            x0,
            y0,
            self.dx,
            centres,
            radii,
            det_xy,
            det_owner,
            z_det,
            z_miss,
            self.m,
            self.scale,
            self.rho_target,
            self.seen,
        )
        if normalise:
            normalise_maps(self.P[None])  # Algorithm 1 line 8

    def predict(self) -> None:
        """Diffuse the likelihood ratio over ``dt`` (4.2.2), in the probability domain."""
        predict_maps(self.P[None], self._diffuser)

    def declare(
        self, t: float, max_declarations: int = MAX_DECLARATIONS
    ) -> list[tuple[float, float]]:
        """Declare targets where T < T_0; reset and zone each (see the module docstring).

        The declared point starts at the coldest cell and moves (three mean-shift steps) to the
        P-weighted centroid of the cells colder than T_0 within ``reset_radius`` of it: a
        detection disc is a plateau, whose coldest cell is arbitrary but whose centre is the
        reported target.
        """
        out = []
        level = -self.threshold
        for _ in range(max_declarations):
            k = int(np.argmax(self.P))
            if self.P.flat[k] <= level:
                break
            i, j = divmod(k, self.n)
            x, y = float(self.x_centres[i]), float(self.y_centres[j])
            for _ in range(3):
                near = (self._X - x) ** 2 + (self._Y - y) ** 2 <= self.reset_radius**2
                w = np.where(near, np.maximum(self.P - level, 0.0), 0.0)
                x, y = float((w * self._X).sum() / w.sum()), float((w * self._Y).sum() / w.sum())
            d2 = (self._X - x) ** 2 + (self._Y - y) ** 2
            # the disc, and the cold fringe of the same cluster of detection discs
            fringe = (d2 <= (self.reset_radius + self.rho_target) ** 2) & (self.P > level)
            reset = (d2 <= self.reset_radius**2) | fringe
            reset.flat[k] = True  # the coldest cell is always reset, so the loop ends
            self.P[reset] = 0.0
            self.P -= self.P.mean()
            zones = self.active_zones(t)
            if len(zones) and np.any(
                np.hypot(zones[:, 0] - x, zones[:, 1] - y) <= self.ignore_radius
            ):
                self.ignore_zones = zones  # a declared target's leftovers: reset, not declared
                continue
            self.ignore_zones = np.vstack([zones, [x, y, t + self.ignore_time]])
            out.append((x, y))
        return out

    def temperature_at(self, points) -> np.ndarray:
        """Bilinear interpolation of T between cell centres at (k, 2) points (m), edge-clamped."""
        pts = as_array(points, "points", (-1, 2))
        x0, _, y0, _ = self.bounds
        fx = np.clip((pts[:, 0] - x0) / self.dx - 0.5, 0.0, self.n - 1.0)
        fy = np.clip((pts[:, 1] - y0) / self.dx - 0.5, 0.0, self.n - 1.0)
        i = np.minimum(fx.astype(np.int64), self.n - 2)
        j = np.minimum(fy.astype(np.int64), self.n - 2)
        ax, ay = fx - i, fy - j
        T = -self.P
        return (
            (1 - ax) * (1 - ay) * T[i, j]
            + ax * (1 - ay) * T[i + 1, j]
            + (1 - ax) * ay * T[i, j + 1]
            + ax * ay * T[i + 1, j + 1]
        )

    def cell_of(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Indices (i, j) of the cells holding (k, 2) points, clamped to the grid."""
        pts = np.asarray(points, dtype=np.float64)
        x0, _, y0, _ = self.bounds
        i = np.clip(np.floor((pts[:, 0] - x0) / self.dx).astype(np.int64), 0, self.n - 1)
        j = np.clip(np.floor((pts[:, 1] - y0) / self.dx).astype(np.int64), 0, self.n - 1)
        return i, j

    def footprint_mass(self, centres, radii) -> np.ndarray:
        """Prior probability q_j that a target lies in each footprint, p proportional to exp(P)."""
        p = np.exp(self.P - self.P.max())
        p /= p.sum()
        c = np.asarray(centres)
        out = np.empty(len(c))
        for k in range(len(c)):
            inside = (self._X - c[k, 0]) ** 2 + (self._Y - c[k, 1]) ** 2 <= radii[k] ** 2
            out[k] = p[inside].sum()
        return out


@njit(cache=True)
def _block_sum(a, lo, n):
    """NumPy's float64 ``pairwise_sum`` of a[lo : lo + n] for n <= 128: a plain loop below 8
    values, else eight partial sums combined as a tree, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def _pairwise_sum(a, lo, n):
    """NumPy's pairwise summation of a[lo : lo + n] (above 128 values it sums two halves, the
    first a multiple of 8 long, and adds them), so that the result equals ``a[lo : lo + n].sum()``
    bit for bit. The recursion runs on an explicit stack (a recursive kernel called from
    another cached kernel crashed numba)."""
    if n <= 128:
        return _block_sum(a, lo, n)
    depth = 64
    s_lo = np.empty(depth, np.int64)
    s_n = np.empty(depth, np.int64)
    phase = np.zeros(depth, np.int64)
    left = np.zeros(depth)
    top = 0
    s_lo[0], s_n[0], phase[0] = lo, n, 0
    ret = 0.0
    while top >= 0:
        fl, fn = s_lo[top], s_n[top]
        if fn <= 128:
            ret = _block_sum(a, fl, fn)
            top -= 1
            continue
        half = fn // 2
        half -= half % 8
        if phase[top] == 0:  # sum the first half
            phase[top] = 1
            top += 1
            s_lo[top], s_n[top], phase[top] = fl, half, 0
        elif phase[top] == 1:  # first half done: sum the second
            left[top] = ret
            phase[top] = 2
            top += 1
            s_lo[top], s_n[top], phase[top] = fl + half, fn - half, 0
        else:
            ret = left[top] + ret
            top -= 1
    return ret


@njit(cache=True)
def _footprint_masses_kernel(p, x0, y0, dx, X, Y, centres, radii, out):
    """out[b, k] = the sum of p[b] over the cells whose centre (X, Y) lies in disc k of copy b,
    in row-major order and NumPy's pairwise order (``p[b][inside].sum()``); only the rows and
    columns of the disc's bounding box (one cell wider) are visited."""
    B, n0, n1 = p.shape
    buf = np.empty(n0 * n1)
    for b in range(B):
        pb = p[b]
        for k in range(centres.shape[1]):
            cx, cy, r = centres[b, k, 0], centres[b, k, 1], radii[b, k]
            r2 = r * r
            i0 = min(max(int(math.floor((cx - r - x0) / dx)) - 1, 0), n0)
            i1 = min(max(int(math.floor((cx + r - x0) / dx)) + 2, 0), n0)
            j0 = min(max(int(math.floor((cy - r - y0) / dx)) - 1, 0), n1)
            j1 = min(max(int(math.floor((cy + r - y0) / dx)) + 2, 0), n1)
            m = 0
            for i in range(i0, i1):
                for j in range(j0, j1):
                    ex = X[i, j] - cx
                    ey = Y[i, j] - cy
                    if ex * ex + ey * ey <= r2:
                        buf[m] = pb[i, j]
                        m += 1
            out[b, k] = _pairwise_sum(buf, 0, m)


def footprint_masses(P, tracker, centres, radii) -> np.ndarray:
    """``LikelihoodRatioTracker.footprint_mass`` of B maps on ``tracker``'s grid at once, bit
    for bit: P (B, n, n) log maps, centres (B, K, 2) m, radii (B, K) m; returns q (B, K). The
    normalised maps exp(P - max P) / sum are formed by NumPy as there; the footprints' cells are
    gathered and summed in one kernel (NumPy's pairwise order) instead of a whole-grid mask per
    vehicle."""
    P = np.asarray(P, dtype=np.float64)
    p = np.exp(P - P.reshape(len(P), -1).max(axis=1)[:, None, None])
    for b in range(len(p)):
        p[b] /= p[b].sum()
    out = np.empty(np.shape(radii))
    x0, _, y0, _ = tracker.bounds
    _footprint_masses_kernel(
        p,
        float(x0),
        float(y0),
        float(tracker.dx),
        tracker._X,
        tracker._Y,
        np.ascontiguousarray(centres, dtype=np.float64),
        np.ascontiguousarray(radii, dtype=np.float64),
        out,
    )
    return out
