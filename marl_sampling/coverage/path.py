"""Path coordinates and path-following control of section 5.4, (5.22)–(5.26), Fig. 5.5.

A closed path (the STC path of the R-domain, or any closed polyline) is stored as a polyline in
counterclockwise order with its arc length s in [0, L). The path variable is the text's
nondimensional theta = 2 pi s / L in [0, 2 pi) (section 5.2 normalises a closed path to length
2 pi), so that f(theta), g(theta) (X^p, Y^p of the path point) have |(f', g')| = L / (2 pi).

Corners. The text assumes f and g differentiable everywhere; an STC path has right-angle
corners. ``ClosedPath(..., corner_radius=r)`` rounds every corner with a circular arc of radius r
(smaller where the neighbouring segments are too short, so that two successive corners of a
U-turn meet at most half way), discretised into ``arc_points`` chords per right angle. The
tangent angle psi is stored exactly at every vertex and interpolated linearly along each chord
(exact on arcs in the limit, constant on straight segments), which makes the tangent continuous
and gives the curvature kappa = dpsi/ds (0 on straight parts, 1/r on arcs). With r = 0 the
polyline is kept as it is and each segment has its chord's direction.

Frame (Fig. 5.5, (5.24)): e_n = (-g', f') / |(f', g')| is the left normal (towards the inside of
a counterclockwise path), alpha its angle (alpha = psi + pi / 2); l is the signed distance to the
nearest path point along e_n: X = X^p + l cos alpha, Y = Y^p + l sin alpha (5.24).

Coordinates of a point (``coordinates``). theta is the path variable of the nearest point and l
the signed distance. The continuity rule of 5.4: where two or more parts of the path are (about)
equally near, as on the lines half way between two lanes of an STC path, the one whose theta is
closest to the vehicle's previous theta is used. "About equally": every contiguous stretch of the
path whose distance is within ``tie_tolerance`` of the minimum is a candidate (its own nearest
point), and the candidate nearest the previous theta (circular distance) wins. The default
tolerance, a quarter of ``lane`` (assumed; the lane spacing is 1 in the R-domain, one
decorrelation scale), keeps a vehicle on its lane until it is clearly nearer another one. Without
a previous theta the nearest point is used. The text's rule needs no coordinates to be refused:
(l, theta) exist for every point of the plane (Theorem 5.4.1 only assumes them unique, which the
rule enforces). ``max_distance``, if given, turns a point farther than it into a ``ValueError``
(for callers that want to catch a vehicle that has lost its path).

Control (``velocity``): (5.25)–(5.26) map the path-coordinate controls (u_l, u_theta) = (dl/dT,
dtheta/dT) to the R-domain velocity

    dX/dT = f' u_theta + u_l cos alpha - l alpha' u_theta sin alpha,                  (5.25)
    dY/dT = g' u_theta + u_l sin alpha + l alpha' u_theta cos alpha,                  (5.26)

with alpha' = d alpha / d theta = (f' g'' - g' f'') / (f'^2 + g'^2) = (L / 2 pi) kappa. (The
printed d alpha / d theta has (1 + f')^-1 for (1 + (f'/g')^2)^-1, a slip; the form here is the
derivative of alpha = atan2(f', -g').) ``follow`` composes them with the gradient controls
(5.23): u_l = -k_l l and u_theta = s_0 (2 pi / L) - dS/dtheta, see ``follow``.

The nearest-point search is the hot loop of the path-following baselines: it runs in one numba
kernel, ``nearest_kernel``; its NumPy twin is ``tests/twins/coverage.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from marl_sampling._validation import as_array, non_negative, positive, positive_int

TWO_PI = 2.0 * math.pi
ARC_POINTS = 12  # chords per right angle of a rounded corner (assumed)
TIE_FRACTION = 0.25  # tie tolerance of the continuity rule, fraction of the lane (assumed)


@njit(cache=True)
def nearest_kernel(points, starts, chords, lengths, s_start, total, previous, tie, out):
    """Nearest path point of each point with the continuity rule (module docstring).

    points (n, 2); segment k runs from starts[k] along chords[k] (length lengths[k], arc length
    s_start[k] at its start); total = L; previous (n,) previous arc lengths, NaN for none; tie
    the tolerance. Writes out[p] = (segment, fraction along it, arc length, signed distance).
    """
    m = starts.shape[0]
    dist = np.empty(m)
    frac = np.empty(m)
    for p in range(points.shape[0]):
        px = points[p, 0]
        py = points[p, 1]
        best = np.inf
        kb = 0
        for k in range(m):
            cx = chords[k, 0]
            cy = chords[k, 1]
            ex = px - starts[k, 0]
            ey = py - starts[k, 1]
            u = (ex * cx + ey * cy) / (lengths[k] * lengths[k])
            u = min(1.0, max(0.0, u))
            dx = ex - u * cx
            dy = ey - u * cy
            d = math.sqrt(dx * dx + dy * dy)
            dist[k] = d
            frac[k] = u
            if d < best:
                best = d
                kb = k
        chosen = kb
        prev = previous[p]
        if not math.isnan(prev):
            thr = best + tie
            start = -1
            for k in range(m):
                if dist[k] > thr:
                    start = k
                    break
            if start >= 0:
                best_gap = np.inf
                in_run = False
                run_best = np.inf
                run_k = 0
                for q in range(1, m + 1):
                    k = (start + q) % m
                    inside = dist[k] <= thr
                    if inside:
                        if not in_run:
                            in_run = True
                            run_best = np.inf
                        if dist[k] < run_best:
                            run_best = dist[k]
                            run_k = k
                    if in_run and not inside:
                        s = s_start[run_k] + frac[run_k] * lengths[run_k]
                        gap = abs(s - prev) % total
                        gap = min(gap, total - gap)
                        if gap < best_gap:
                            best_gap = gap
                            chosen = run_k
                        in_run = False
        u = frac[chosen]
        cx = chords[chosen, 0]
        cy = chords[chosen, 1]
        ex = px - starts[chosen, 0] - u * cx
        ey = py - starts[chosen, 1] - u * cy
        side = cx * ey - cy * ex
        d = dist[chosen]
        out[p, 0] = chosen
        out[p, 1] = u
        out[p, 2] = s_start[chosen] + u * lengths[chosen]
        out[p, 3] = d if side >= 0.0 else -d


def _clean(vertices: np.ndarray) -> np.ndarray:
    """Drop repeated and collinear vertices of a closed polyline."""
    v = vertices
    if len(v) > 1 and np.allclose(v[0], v[-1]):
        v = v[:-1]
    keep = np.linalg.norm(v - np.roll(v, 1, axis=0), axis=1) > 1e-12 * (1 + np.abs(v).max())
    v = v[keep]
    changed = True
    while changed and len(v) > 3:
        a, b = v - np.roll(v, 1, axis=0), np.roll(v, -1, axis=0) - v
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        dot = (a * b).sum(axis=1)
        scale = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
        straight = (np.abs(cross) <= 1e-12 * scale) & (dot > 0)
        changed = bool(straight.any())
        v = v[~straight]
    return v


def _round_corners(v: np.ndarray, radius: float, arc_points: int):
    """Vertices and exact tangent angles of the polyline with circular corners."""
    n = len(v)
    seg = np.roll(v, -1, axis=0) - v  # segment k: v[k] -> v[k+1]
    seg_len = np.linalg.norm(seg, axis=1)
    heading = np.arctan2(seg[:, 1], seg[:, 0])
    pts, psi = [], []
    for k in range(n):
        h_in, h_out = heading[k - 1], heading[k]
        turn = (h_out - h_in + math.pi) % TWO_PI - math.pi
        if radius <= 0.0 or abs(turn) < 1e-12:
            pts.append(v[k])
            psi.append(h_out)
            continue
        room = 0.5 * min(seg_len[k - 1], seg_len[k])
        r = min(radius, room / math.tan(0.5 * abs(turn)))
        cut = r * math.tan(0.5 * abs(turn))
        d_in = np.array([math.cos(h_in), math.sin(h_in)])
        n_in = np.array([-d_in[1], d_in[0]]) * math.copysign(1.0, turn)
        centre = v[k] - cut * d_in + r * n_in
        count = max(2, int(math.ceil(arc_points * abs(turn) / (0.5 * math.pi))) + 1)
        for a in np.linspace(0.0, turn, count):
            h = h_in + a
            radial = -np.array([-math.sin(h), math.cos(h)]) * math.copysign(1.0, turn)
            pts.append(centre + r * radial)
            psi.append(h)
    pts, psi = np.array(pts), np.array(psi)
    # where two corners meet half way along a segment, their end points coincide: keep one
    gap = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
    keep = gap > 1e-12 * (1.0 + np.abs(pts).max())
    return pts[keep], psi[keep]


class ClosedPath:
    """A closed path with arc-length lookup, frame and coordinates (see the module docstring).

    vertices : (n, 2) a closed polyline (first vertex not repeated; a repeated last vertex is
        dropped), n >= 3 distinct, non-collinear points. Made counterclockwise if it is not.
    corner_radius : radius of the arcs that round the corners (path units), >= 0. Default 0.
    arc_points : chords per right angle of an arc. Default 12 (assumed).
    lane : the spacing of the path's lanes (path units), sets the default tie tolerance
        ``TIE_FRACTION * lane``. Default 1.0 (the R-domain's decorrelation scale).
    """

    def __init__(
        self, vertices, corner_radius: float = 0.0, arc_points: int = ARC_POINTS, lane: float = 1.0
    ):
        v = _clean(as_array(vertices, "vertices", (-1, 2)))
        x, y = v[:, 0], v[:, 1]
        area2 = float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
        if len(v) < 3 or abs(area2) <= 1e-12 * (1.0 + np.abs(v).max()) ** 2:
            raise ValueError(f"a closed path needs at least 3 non-collinear vertices, got {len(v)}")
        if area2 < 0:
            v = v[::-1].copy()
        radius = non_negative(corner_radius, "corner_radius")
        pts, psi = _round_corners(v, radius, positive_int(arc_points, "arc_points"))
        if radius <= 0.0:
            seg = np.roll(pts, -1, axis=0) - pts
            psi = np.arctan2(seg[:, 1], seg[:, 0])
            psi_end = psi.copy()
        else:
            psi_next = np.roll(psi, -1)
            psi_end = psi + (psi_next - psi + math.pi) % TWO_PI - math.pi
        self.vertices = pts
        self._starts = np.ascontiguousarray(pts)
        self._chords = np.ascontiguousarray(np.roll(pts, -1, axis=0) - pts)
        self._lengths = np.hypot(self._chords[:, 0], self._chords[:, 1])
        if np.any(self._lengths <= 0):
            raise ValueError("the path has a segment of zero length")
        self._s = np.concatenate([[0.0], np.cumsum(self._lengths)])
        self.length = float(self._s[-1])
        self._psi0 = psi
        self._psi1 = psi_end
        self._kappa = (psi_end - psi) / self._lengths
        self.corner_radius = radius
        self.tie_tolerance = TIE_FRACTION * positive(lane, "lane")
        self._out = np.empty((0, 4))

    # ----------------------------------------------------------------------------- lookup
    def _at(self, theta):
        th = np.mod(np.asarray(theta, dtype=np.float64), TWO_PI)
        s = th * (self.length / TWO_PI)
        k = np.searchsorted(self._s, s, side="right") - 1
        k = np.minimum(np.maximum(k, 0), len(self._lengths) - 1)
        u = (s - self._s[k]) / self._lengths[k]
        return k, u

    def point(self, theta) -> np.ndarray:
        """(f(theta), g(theta)): the path points (..., 2) at ``theta``."""
        k, u = self._at(theta)
        return self._starts[k] + u[..., None] * self._chords[k]

    def point_normal(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """(``point(theta)``, ``normal(theta)``) from one lookup."""
        k, u = self._at(theta)
        psi = self._psi0[k] + u * (self._psi1[k] - self._psi0[k])
        return self._starts[k] + u[..., None] * self._chords[k], np.stack(
            [-np.sin(psi), np.cos(psi)], axis=-1
        )

    def heading(self, theta) -> np.ndarray:
        """psi, the tangent's angle (rad), at ``theta``."""
        k, u = self._at(theta)
        return self._psi0[k] + u * (self._psi1[k] - self._psi0[k])

    def tangent(self, theta) -> np.ndarray:
        """Unit tangents (..., 2) at ``theta`` (direction of increasing theta)."""
        psi = self.heading(theta)
        return np.stack([np.cos(psi), np.sin(psi)], axis=-1)

    def derivative(self, theta) -> np.ndarray:
        """(df/dtheta, dg/dtheta) (..., 2): the tangent times L / (2 pi)."""
        return self.tangent(theta) * (self.length / TWO_PI)

    def normal(self, theta) -> np.ndarray:
        """e_n (..., 2), the unit left normal (-g', f') / |(f', g')| of (5.24)."""
        t = self.tangent(theta)
        return np.stack([-t[..., 1], t[..., 0]], axis=-1)

    def curvature(self, theta) -> np.ndarray:
        """kappa = dpsi/ds (1 / path units) at ``theta``."""
        k, _ = self._at(theta)
        return self._kappa[k]

    def alpha(self, theta) -> np.ndarray:
        """alpha of (5.24): the angle of e_n with e_x (psi + pi / 2)."""
        return self.heading(theta) + 0.5 * math.pi

    def alpha_rate(self, theta) -> np.ndarray:
        """d alpha / d theta = (L / 2 pi) kappa (module docstring)."""
        return self.curvature(theta) * (self.length / TWO_PI)

    # ----------------------------------------------------------------------------- coordinates
    def coordinates(
        self,
        points,
        previous=None,
        tie_tolerance: float | None = None,
        max_distance: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(l, theta) (n,), (n,) of ``points`` (n, 2) with the continuity rule of 5.4.

        previous : the previous theta of each point (n,) (NaN or None: none).
        tie_tolerance : default ``TIE_FRACTION * lane``.
        max_distance : if given, a point with |l| above it raises ``ValueError``.
        """
        p = as_array(points, "points", (-1, 2))
        n = len(p)
        if previous is None:
            prev = np.full(n, np.nan)
        else:
            prev = np.asarray(previous, dtype=np.float64).reshape(-1)
            if prev.shape != (n,):
                raise ValueError(f"previous must have shape ({n},), got {prev.shape}")
            prev = np.mod(prev, TWO_PI) * (self.length / TWO_PI)
        tie = (
            self.tie_tolerance
            if tie_tolerance is None
            else non_negative(tie_tolerance, "tie_tolerance")
        )
        if self._out.shape[0] != n:
            self._out = np.empty((n, 4))
        nearest_kernel(
            p, self._starts, self._chords, self._lengths, self._s, self.length, prev, tie, self._out
        )
        l = self._out[:, 3].copy()
        theta = self._out[:, 2] * (TWO_PI / self.length)
        if max_distance is not None:
            limit = positive(max_distance, "max_distance")
            far = np.abs(l) > limit
            if np.any(far):
                i = int(np.argmax(far))
                raise ValueError(
                    f"point {tuple(p[i])} is {abs(l[i]):.4g} from the path, beyond max_distance "
                    f"{limit:g}"
                )
        return l, np.mod(theta, TWO_PI)

    # ----------------------------------------------------------------------------- control
    def velocity(self, l, theta, u_l, u_theta) -> np.ndarray:
        """(u_X, u_Y) (n, 2) of (5.25)–(5.26) from the path-coordinate controls."""
        l = np.asarray(l, dtype=np.float64)
        k, u = self._at(theta)
        psi = self._psi0[k] + u * (self._psi1[k] - self._psi0[k])
        scale = self.length / TWO_PI
        fp, gp = scale * np.cos(psi), scale * np.sin(psi)  # f', g'
        ca, sa = -np.sin(psi), np.cos(psi)  # cos alpha, sin alpha
        rate = scale * self._kappa[k]  # alpha'
        u_l = np.asarray(u_l, dtype=np.float64)
        u_theta = np.asarray(u_theta, dtype=np.float64)
        ux = fp * u_theta + u_l * ca - l * rate * u_theta * sa  # (5.25)
        uy = gp * u_theta + u_l * sa + l * rate * u_theta * ca  # (5.26)
        return np.stack([ux, uy], axis=-1)

    def follow(self, points, previous, speed, gain_l: float = 1.0, along=None):
        """One step of the gradient control (5.23) through (5.25)–(5.26).

        points (n, 2) path units; previous (n,) previous theta (NaN or None: none); speed: s_0,
        the along-path speed in path units per unit time (a number or (n,)), converted to
        dtheta/dT = s_0 2 pi / L; gain_l: k_l of u_l = -k_l l (V = k_l/2 sum l^2; Theorem
        5.4.1's V has k_l = 1, any k_l > 0 keeps it); along: an extra dtheta/dT per vehicle
        (n,), e.g. the splay term -dS/dtheta of ``formation.splay_control``.

        Returns (velocity (n, 2), l (n,), theta (n,)).
        """
        l, theta = self.coordinates(points, previous)
        u_theta = np.asarray(speed, dtype=np.float64) * (TWO_PI / self.length)
        if along is not None:
            u_theta = u_theta + np.asarray(along, dtype=np.float64)
        u_l = -positive(gain_l, "gain_l") * l
        return self.velocity(l, theta, u_l, u_theta), l, theta
