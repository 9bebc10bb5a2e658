"""Ship air wake: the separated potential flow over a backward step (2.4, eqs. (2.12)-(2.21)).

The flow is built in an auxiliary half plane, the Z-domain (``Z = X + iY``, ``Y >= 0``), as a
uniform flow plus a vortex pair at ``p +- is`` (2.12),

    Omega(Z) = U/(2 pi) {Z - p - i K log[(Z - p + is)/(Z - p - is)]},   K = ((p + 1)^2 + s^2)/(2s),

and carried to the physical plane of the ship (complex ``z = x + i z_up``, m) by the backward-step
map (2.13),

    z = F(Z) = (h/pi) {sqrt(Z^2 - 1) + log[Z + sqrt(Z^2 - 1)]}.

Geometry. With ``Z = cosh(W)``, ``sqrt(Z^2 - 1) = sinh(W)`` and ``log[Z + sqrt(Z^2 - 1)] = W``, so
(2.13) reads ``zeta = pi z / h = sinh(W) + W`` and the upper half Z-plane is the half strip
``S = {Re W >= 0, 0 <= Im W <= pi}``. Its edges map to the ship: ``W`` real to the lower deck
(``z_up = 0``, ``x >= 0``), ``W = ib`` to the vertical step face (``x = 0``, ``0 <= z_up <= h``) and
``W = i pi + a`` to the upper level (hangar roof, ``z_up = h``, ``x <= 0``). The air is
``{x > 0, z_up > 0} U {x <= 0, z_up > h}``; it arrives from ``-x`` over the roof, separates at the
corner (``x = 0``, ``z_up = h``: ``Z = -1``, ``W = i pi``) and reattaches on the deck at
``Z = 2p + 1``. The square roots of (2.13) and (2.16) are therefore the branch
``sqrt(Z - 1) sqrt(Z + 1)`` (principal roots; ``~ Z`` at infinity, ``Im >= 0`` in the upper half
plane) and the logarithm is the principal one.

Velocity. ``dOmega/dZ = U/(2 pi) (Z - 2p - 1)(Z + 1)/((Z - p)^2 + s^2)`` (the strength ``K`` is
the one that makes the flow finite at the corner) and ``dF/dZ = (h/pi)(Z + 1)/sqrt(Z^2 - 1)``, so
the complex velocity ``u - i w = dOmega/dz`` is (2.16),

    u - i w = U_inf (Z - 2p - 1) sinh(W) / ((Z - p)^2 + s^2).

Normalisation: (2.12) as printed gives a far-field speed ``U/(2h)``; the constant ``2h`` (which
(2.16) omits) is folded in so that the far-field speed is ``U_inf`` (``speed``). The modulus and
minus the argument of this expression are exactly the magnitude ``q`` (2.17) and direction
``theta`` (2.18) of the dissertation (times ``U_inf``); the complex form is used because it needs
no quadrant bookkeeping. The ship-frame wind is then (2.19)-(2.21): ``w_x = q cos(theta) = Re``,
``w_z = q sin(theta) = -Im`` and ``w_y = 0`` (uniform along the deck's span). Stagnation points:
the foot of the step ``Z = 1`` (``W = 0``), the reattachment point ``Z = 2p + 1``, and the
separation corner ``Z = -1``, where the speed vanishes like ``r^(1/3)``.

Inverse map. Points arrive in the physical plane, so ``sinh(W) + W = zeta`` is solved for ``W`` in
``S`` by Newton's method (``f' = cosh(W) + 1``, zero only at the corner ``W = i pi``), damped by
step halving and projected back into ``S`` (``Re W >= 0``, ``0 <= Im W <= pi``) after each step,
to ``|f| < 1e-13 (1 + |zeta|)``. Starting guesses:

* near the corner (``|zeta - i pi| < 1.5``): ``zeta - i pi ~ -delta^3/6`` for ``W = i pi + delta``;
  ``delta`` is the cube root of ``-6 (zeta - i pi)`` on the branch with ``Re delta >= 0`` and
  ``Im delta <= 0`` (the strip near its corner): with ``arg(-6 (zeta - i pi))`` taken in
  ``[pi/2, 2 pi]`` (the image of the air near the corner), ``arg delta = (arg - 2 pi)/3`` lies in
  ``[-pi/2, 0]``;
* near the foot of the step (``|zeta| < 1``): ``sinh(W) + W ~ 2W``, so ``W = zeta/2``;
* elsewhere ``sinh(W) ~ e^W/2`` dominates: ``W = log(2 zeta)`` (principal log, ``Im`` in
  ``[0, pi]`` for air points).

Points with ``|zeta| > 1e16`` get the free stream (the relative deviation there is ``~1/|Z|``,
below the float64 resolution). Points inside the ship (``z_up < 0``, or ``x < 0`` and
``z_up < h``) get zero wind; points exactly on its surface count as air.

Vortex core (an addition, on by default). The vortex at ``p + is`` is a point vortex, whose speed
grows like ``1/r`` at its centre. ``vortex_core = r_c > 0`` (Z units) multiplies the velocity by
``r^2/(r^2 + r_c^2)`` with ``r = |Z - p - is|``: a real positive factor, so the directions, the
stagnation points and the no-through-flow surfaces are untouched, and the speed goes to zero at
the centre like a Scully vortex core. ``ShipAirwake``'s default is ``r_c = 1.0``, which bounds
the speed near the vortex (and lowers it a little everywhere: the factor is below 1 at every
finite r); ``vortex_core=0`` gives exactly (2.12): the centre itself gets zero wind (the
``r_c -> 0`` limit), every other point the point-vortex value.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from marl_sampling._validation import as_array, as_points, finite_scalar, non_negative, positive
from marl_sampling.wind.base import KIND_AIRWAKE, KernelWind

_PI = math.pi
_CORNER_RADIUS = 1.5  # |zeta - i pi| below which the cube-root guess is used
_FOOT_RADIUS = 1.0  # |zeta| below which W = zeta/2 is used
_FAR = 1.0e16  # |zeta| beyond which the free stream is returned
_MAX_ITER = 60
_MAX_HALVINGS = 40


@njit(cache=True)
def _sinh_cosh(w):
    """``(sinh(w), cosh(w))`` for complex ``w`` from four real functions."""
    a = w.real
    b = w.imag
    sa = math.sinh(a)
    ca = math.cosh(a)
    sb = math.sin(b)
    cb = math.cos(b)
    return complex(sa * cb, ca * sb), complex(ca * cb, sa * sb)


@njit(cache=True)
def _to_strip(w):
    """Project ``w`` onto the half strip ``Re >= 0, 0 <= Im <= pi``."""
    return complex(max(w.real, 0.0), min(max(w.imag, 0.0), _PI))


@njit(cache=True)
def _initial_guess(zeta):
    """Starting ``W`` for ``sinh(W) + W = zeta`` (branches in the module docstring)."""
    d = zeta - complex(0.0, _PI)
    if abs(d) < _CORNER_RADIUS:
        m = -6.0 * d
        ang = math.atan2(m.imag, m.real)  # (-pi, pi]
        if ang < 0.5 * _PI:
            ang += 2.0 * _PI  # air points land in [pi/2, 2 pi]
        ang = min(max((ang - 2.0 * _PI) / 3.0, -0.5 * _PI), 0.0)
        r = abs(m) ** (1.0 / 3.0)
        return _to_strip(complex(r * math.cos(ang), _PI + r * math.sin(ang)))
    if abs(zeta) < _FOOT_RADIUS:
        return _to_strip(0.5 * zeta)
    return _to_strip(cmath.log(2.0 * zeta))


@njit(cache=True)
def _solve_strip(zeta):
    """``(W, sinh(W), cosh(W))`` with ``sinh(W) + W = zeta`` and ``W`` in the half strip."""
    w = _initial_guess(zeta)
    sw, cw = _sinh_cosh(w)
    f = sw + w - zeta
    fa = abs(f)
    tol = 1.0e-13 * (1.0 + abs(zeta))
    for _ in range(_MAX_ITER):
        if fa <= tol:
            break
        fp = cw + 1.0
        if abs(fp) < 1.0e-300:  # sitting on the corner W = i pi while zeta is not there
            w = _to_strip(w + complex(1.0e-6, -1.0e-6))
            sw, cw = _sinh_cosh(w)
            f = sw + w - zeta
            fa = abs(f)
            continue
        step = f / fp
        lam = 1.0
        wn = w
        sn = sw
        cn = cw
        fn = f
        fna = fa
        for _h in range(_MAX_HALVINGS):
            wn = _to_strip(w - lam * step)
            sn, cn = _sinh_cosh(wn)
            fn = sn + wn - zeta
            fna = abs(fn)
            if fna < fa:
                break
            lam *= 0.5
        if fna >= fa:  # no descent left: converged to rounding
            break
        w = wn
        sw = sn
        cw = cn
        f = fn
        fa = fna
    return w, sw, cw


@njit(cache=True)
def invert_step_map(zeta):
    """``W`` in the half strip with ``sinh(W) + W = zeta`` for each entry of a complex array.

    ``zeta = pi (x + i z_up) / h`` must be an air point (see the module docstring).
    """
    out = np.empty(zeta.shape[0], np.complex128)
    for i in range(zeta.shape[0]):
        w, _s, _c = _solve_strip(zeta[i])
        out[i] = w
    return out


@njit(cache=True)
def _complex_velocity(zeta, p, s, core):
    """``(u - i w)/U_inf`` at the air point ``zeta = pi z / h`` (2.16), normalised."""
    if abs(zeta) > _FAR:
        return complex(1.0, 0.0)
    _w, sw, cw = _solve_strip(zeta)
    zp = cw - p
    den = zp * zp + s * s
    if den == 0.0:  # the centre of the point vortex
        return complex(0.0, 0.0)
    v = (cw - (2.0 * p + 1.0)) * sw / den
    if core > 0.0:
        r2 = zp.real * zp.real + (zp.imag - s) * (zp.imag - s)
        v = v * (r2 / (r2 + core * core))
    return v


@njit(cache=True)
def airwake_add(params, points, owners, t, out):
    """Add the ship air wake at each ``points[i]`` (m) to ``out[i]`` (m/s); steady, so ``t`` unused.

    ``params = [U_inf, h, p, s, r_c, x0, y0, z0, cos(heading), sin(heading)]``.
    """
    speed = params[0]
    h = params[1]
    p = params[2]
    s = params[3]
    core = params[4]
    x0 = params[5]
    y0 = params[6]
    z0 = params[7]
    c = params[8]
    sn = params[9]
    scale = _PI / h
    for i in range(points.shape[0]):
        dx = points[i, 0] - x0
        dy = points[i, 1] - y0
        zu = points[i, 2] - z0
        x = dx * c + dy * sn
        if zu < 0.0 or (x < 0.0 and zu < h):
            continue  # inside the ship
        v = _complex_velocity(complex(scale * x, scale * zu), p, s, core)
        u = speed * v.real
        out[i, 0] += u * c
        out[i, 1] += u * sn
        out[i, 2] += -speed * v.imag


def step_map(z_domain: complex, step_height: float) -> complex:
    """The physical point ``x + i z_up`` (m) of the Z-domain point ``z_domain`` (2.13)."""
    root = cmath.sqrt(z_domain - 1.0) * cmath.sqrt(z_domain + 1.0)
    return step_height / math.pi * (root + cmath.log(z_domain + root))


@dataclass(frozen=True)
class ShipAirwake(KernelWind):
    """Mean air wake behind a ship's hangar: potential flow over a backward step (2.12)-(2.21).

    The ship frame has ``x`` along ``heading`` from ``origin``, ``z_up`` vertical from ``origin``;
    its solid is ``z_up < 0`` (below the deck) and ``x < 0, z_up < step_height`` (the hangar).
    The flow is uniform along the span (horizontal, perpendicular to ``heading``) and steady.
    Defaults are assumed (the dissertation gives none).

    speed : free-stream speed ``U_inf``, m/s (default 3.0).
    step_height : height ``h`` of the step (hangar over deck), m (default 1.0).
    vortex_p, vortex_s : the vortex at ``p + is`` of (2.12), Z-domain units (defaults 2.0 and 4.0:
        reattachment 2.29 h behind the step, vortex centre at (1.32, 1.66) h, reversed flow on
        the deck up to 0.35 U_inf); ``p > -1`` puts the reattachment point ``Z = 2p + 1``
        downstream of the separation corner.
    origin : inertial position (m) of the foot of the step at deck level (default (0, 0, 0)).
    heading : direction the free stream blows towards, rad from +x counter-clockwise (default 0:
        along +x, so the deck lies at ``x > 0`` downstream of the step).
    vortex_core : core radius ``r_c`` of the vortex, Z units (default 1.0, which bounds the speed
        near the centre to below 2 U_inf; 0 is the point vortex of (2.12), singular at its
        centre); see the module docstring.
    """

    speed: float = 3.0
    step_height: float = 1.0
    vortex_p: float = 2.0
    vortex_s: float = 4.0
    origin: tuple = (0.0, 0.0, 0.0)
    heading: float = 0.0
    vortex_core: float = 1.0

    _kind = KIND_AIRWAKE
    _add = staticmethod(airwake_add)

    def __post_init__(self):
        non_negative(self.speed, "ShipAirwake.speed")
        positive(self.step_height, "ShipAirwake.step_height")
        p = finite_scalar(self.vortex_p, "ShipAirwake.vortex_p")
        if p <= -1.0:
            raise ValueError(
                "ShipAirwake.vortex_p must be greater than -1 (the reattachment point Z = 2p + 1 "
                f"must lie downstream of the separation corner Z = -1), got {self.vortex_p!r}"
            )
        positive(self.vortex_s, "ShipAirwake.vortex_s")
        origin = as_array(self.origin, "ShipAirwake.origin", (3,))
        object.__setattr__(self, "origin", tuple(float(v) for v in origin))
        finite_scalar(self.heading, "ShipAirwake.heading")
        non_negative(self.vortex_core, "ShipAirwake.vortex_core")

    @property
    def direction(self) -> np.ndarray:
        """Unit vector (3,) of the free stream (the ship frame's ``x`` axis)."""
        return np.array([math.cos(self.heading), math.sin(self.heading), 0.0])

    @property
    def vortex_xz(self) -> tuple[float, float]:
        """Ship-frame position ``(x, z_up)`` (m) of the vortex centre ``Z = p + is``."""
        z = step_map(complex(self.vortex_p, self.vortex_s), self.step_height)
        return float(z.real), float(z.imag)

    @property
    def reattachment_xz(self) -> tuple[float, float]:
        """Ship-frame position ``(x, z_up)`` (m) of the reattachment point ``Z = 2p + 1``.

        On the deck (``z_up = 0``) for ``p > 0``; on the step face (``x = 0``) for ``-1 < p <= 0``.
        """
        z = step_map(complex(2.0 * self.vortex_p + 1.0, 0.0), self.step_height)
        return max(float(z.real), 0.0), max(float(z.imag), 0.0)

    def ship_frame(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Ship-frame coordinates ``(x, z_up)`` (m) of inertial ``points`` ``(n, 3)``."""
        d = as_points(points) - np.asarray(self.origin)
        x = d[:, 0] * math.cos(self.heading) + d[:, 1] * math.sin(self.heading)
        return x, d[:, 2]

    def to_inertial(self, x, z_up, span=0.0) -> np.ndarray:
        """Inertial points ``(n, 3)`` (m) of ship-frame ``x``, ``z_up``, ``span`` (m, leftwards)."""
        x, z_up, span = np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (x, z_up, span)))
        c, s = math.cos(self.heading), math.sin(self.heading)
        o = self.origin
        pts = np.stack([o[0] + c * x - s * span, o[1] + s * x + c * span, o[2] + z_up], axis=-1)
        return pts.reshape(-1, 3)

    def _params(self) -> np.ndarray:
        return np.array(
            [
                self.speed,
                self.step_height,
                self.vortex_p,
                self.vortex_s,
                self.vortex_core,
                *self.origin,
                math.cos(self.heading),
                math.sin(self.heading),
            ],
            dtype=np.float64,
        )
