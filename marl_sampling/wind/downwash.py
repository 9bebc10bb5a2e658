"""Downwash of rotors: the momentum-theory streamtube (2.22)-(2.23) and the Gaussian jet (3.49).

``RotorDownwash`` (2.22)-(2.23). The text writes, for a point at height ``z`` below a rotor at
height ``z_r``, ``w_c = v_i + v_i tanh(-k (z_r - z) / h)`` inside the radius
``R / sqrt(1 + tanh(-k (z_r - z) / h))``. With z up, ``z_r - z > 0`` below the rotor, so read
literally the wake would slow from ``v_i`` to 0 and widen without bound, the opposite of momentum
theory. The signs are read here with the distance *below* the rotor positive: for a rotor with hub
``x_r`` and thrust axis ``n`` (unit, the rotor's ``b_z`` in the inertial frame), let

    s   = (x_r - x) . n          distance below the rotor plane, along the axis,
    rho = |(x_r - x) - s n|      distance from the axis,
    f   = 1 + tanh(k s / h).

For ``s > 0`` and ``rho < R / sqrt(f)`` the air moves at ``-v_i f n`` (down the axis); elsewhere,
including at and above the rotor plane (``s <= 0``), the rotor adds nothing. So the wake speed is
``v_i`` at the rotor and tends to ``2 v_i`` far below, where its radius tends to ``R / sqrt(2)``
(mass conservation: ``v_i f pi R^2 / f`` is constant). There is no radial velocity (the text's
assumption, valid beyond 1-2 rotor radii). The fields of several rotors add.

Owner masking: each rotor carries an owner id (the vehicle it belongs to, -1 for none). A rotor
adds nothing at a point whose ``owners[i]`` equals its owner id when that id is >= 0, so a
vehicle never sits in its own wake. ``velocity()`` passes owners = -1: every rotor acts.

``JetDownwash`` (3.49). An idealised hovering rotorcraft at ``x_s`` makes, at downstream distance
``zeta = z_s - z > 0`` and lateral distance ``r = |(x, y) - (x_s, y_s)|``, the vertical velocity

    w = -(C / zeta) W0 exp(-W0 r^2 rho / (4 zeta mu))                                 (3.49)

(down). ``zeta`` is floored at ``C`` everywhere in (3.49), so the centreline speed ``C W0 / zeta``
is capped at ``W0`` and the field stays finite near the source (a column of constant Gaussian
profile for ``0 < zeta <= C``). Nothing at and above the source (``zeta <= 0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from marl_sampling._validation import as_array, finite_scalar, non_negative, positive
from marl_sampling.wind.base import KIND_JET, KIND_ROTOR_DOWNWASH, KernelWind

_ROTOR_STRIDE = 8  # x, y, z, n_x, n_y, n_z, v_i, owner
_ROTOR_HEAD = 4  # n_rotors, R, k, h


_GROUP = 8  # at most this many consecutive points share a bounding sphere


@njit(cache=True)
def _point_groups(points, owners):
    """Runs of consecutive points with one owner (at most ``_GROUP`` long; a vehicle's five
    sample points are one): (starts (g + 1,), centres (g, 3), radii (g,)), each run's first
    point its centre and its radius the largest distance from it to a point of the run."""
    n = points.shape[0]
    starts = np.empty(n + 1, np.int64)
    g = 0
    i = 0
    while i < n:
        starts[g] = i
        j = i + 1
        while j < n and j - i < _GROUP and owners[j] == owners[i]:
            j += 1
        g += 1
        i = j
    starts[g] = n
    centres = np.empty((g, 3))
    radii = np.empty(g)
    for k in range(g):
        a = starts[k]
        r2 = 0.0
        for i in range(a + 1, starts[k + 1]):
            dx = points[i, 0] - points[a, 0]
            dy = points[i, 1] - points[a, 1]
            dz = points[i, 2] - points[a, 2]
            r2 = max(r2, dx * dx + dy * dy + dz * dz)
        for c in range(3):
            centres[k, c] = points[a, c]
        radii[k] = np.sqrt(r2)
    return starts[: g + 1], centres, radii


@njit(cache=True)
def rotor_downwash_add(params, points, owners, t, out):
    """Add the streamtubes of all rotors (see the module docstring) to every point.

    ``params`` = [n_rotors, R, k, h, then per rotor x, y, z, n_x, n_y, n_z, v_i, owner].
    Consecutive points of one owner (``_point_groups``: a vehicle's hubs and centre) are tested
    together first: s and the distance from the axis change by at most the distance between two
    points (|n| = 1), so a run whose first point lies more than its radius (and a margin of
    1e-9 m for rounding) above the rotor plane or outside the tube's radius R holds no point in
    the wake and is skipped. Consecutive rotors of one owner with the same axis (a vehicle's
    four) are tested against a run of points together before that, the same way with the
    rotors' spread added to the run's radius. The points of the runs left are tested one by
    one as always, each rotor's contribution added in rotor order (the same sums as without
    the tests).
    """
    n_rotors = int(params[0])
    radius = params[1]
    r2 = radius * radius
    kh = params[2] / params[3]
    starts, centres, radii = _point_groups(points, owners)
    r0 = 0
    while r0 < n_rotors:  # a run of rotors r0 .. r1 - 1: one owner, one axis
        b0 = 4 + 8 * r0
        own = int(params[b0 + 7])
        r1 = r0 + 1
        spread2 = 0.0
        while r1 < n_rotors and r1 - r0 < _GROUP:
            b = 4 + 8 * r1
            if (
                int(params[b + 7]) != own
                or params[b + 3] != params[b0 + 3]
                or params[b + 4] != params[b0 + 4]
                or params[b + 5] != params[b0 + 5]
            ):
                break
            dx = params[b] - params[b0]
            dy = params[b + 1] - params[b0 + 1]
            dz = params[b + 2] - params[b0 + 2]
            spread2 = max(spread2, dx * dx + dy * dy + dz * dz)
            r1 += 1
        spread = math.sqrt(spread2)
        for g in range(radii.shape[0]):
            a = starts[g]
            if own >= 0 and owners[a] == own:  # the whole run is the rotors' own vehicle
                continue
            if r1 - r0 > 1 and _clear_of_tube(params, b0, centres[g], radii[g] + spread, radius):
                continue
            for r in range(r0, r1):
                _rotor_into_run(params, 4 + 8 * r, points, owners, a, starts[g + 1],
                                centres[g], radii[g], radius, r2, kh, out)  # fmt: skip
        r0 = r1


@njit(cache=True, inline="always")
def _clear_of_tube(params, b, centre, extent, radius):
    """Whether every point within ``extent`` (m, plus 1e-9 m for rounding) of ``centre`` lies
    above the plane of rotor b (its block offset in params) or outside its tube of ``radius``,
    so that no point there is in its wake."""
    margin = extent + 1e-9
    nx = params[b + 3]
    ny = params[b + 4]
    nz = params[b + 5]
    dx = params[b] - centre[0]
    dy = params[b + 1] - centre[1]
    dz = params[b + 2] - centre[2]
    s = dx * nx + dy * ny + dz * nz
    if s <= -margin:
        return True
    ex = dx - s * nx
    ey = dy - s * ny
    ez = dz - s * nz
    reach = radius + margin
    return ex * ex + ey * ey + ez * ez >= reach * reach


@njit(cache=True, inline="always")
def _rotor_into_run(params, b, points, owners, a, end, centre, run_radius, radius, r2, kh, out):
    """Rotor b's (its block offset in params) wake at points a .. end - 1, a run of one owner
    with the given centre and radius (``rotor_downwash_add``)."""
    hx = params[b]
    hy = params[b + 1]
    hz = params[b + 2]
    nx = params[b + 3]
    ny = params[b + 4]
    nz = params[b + 5]
    vi = params[b + 6]
    own = int(params[b + 7])
    if vi == 0.0:
        return
    if _clear_of_tube(params, b, centre, run_radius, radius):
        return
    for i in range(a, end):
        if own >= 0 and owners[i] == own:
            continue
        dx = hx - points[i, 0]
        dy = hy - points[i, 1]
        dz = hz - points[i, 2]
        s = dx * nx + dy * ny + dz * nz
        if s <= 0.0:
            continue
        ex = dx - s * nx
        ey = dy - s * ny
        ez = dz - s * nz
        rho2 = ex * ex + ey * ey + ez * ez
        if rho2 >= r2:  # outside even the uncontracted tube (f >= 1)
            continue
        f = 1.0 + math.tanh(kh * s)
        if rho2 * f >= r2:
            continue
        w = vi * f
        out[i, 0] -= w * nx
        out[i, 1] -= w * ny
        out[i, 2] -= w * nz


@njit(cache=True)
def jet_add(params, points, owners, t, out):
    """Add the Gaussian jet (3.49) to every point.

    ``params`` = [x_s, y_s, z_s, W0, C, nu_eff = mu / rho].
    """
    xs = params[0]
    ys = params[1]
    zs = params[2]
    w0 = params[3]
    c = params[4]
    nu = params[5]
    for i in range(points.shape[0]):
        zeta = zs - points[i, 2]
        if zeta <= 0.0:
            continue
        if zeta < c:
            zeta = c
        dx = points[i, 0] - xs
        dy = points[i, 1] - ys
        out[i, 2] -= c / zeta * w0 * math.exp(-w0 * (dx * dx + dy * dy) / (4.0 * zeta * nu))


def _rot321(phi: float, theta: float, psi: float) -> np.ndarray:
    """``R = Rz(psi) Ry(theta) Rx(phi)``, body to inertial, eq. (3.5)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
            [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
            [-st, sf * ct, cf * ct],
        ]
    )


def _owner_ids(value, n: int, name: str) -> np.ndarray:
    arr = np.asarray(value)
    if arr.ndim == 0:
        arr = np.full(n, arr)
    if arr.shape != (n,):
        raise ValueError(f"{name} must be an integer or have shape ({n},), got {arr.shape}")
    if arr.size and not (
        np.issubdtype(arr.dtype, np.integer)
        or (np.issubdtype(arr.dtype, np.floating) and np.all(arr == np.round(arr)))
    ):
        raise ValueError(f"{name} must hold integers, got {value!r}")
    arr = arr.astype(np.int64)
    if np.any(arr < -1):
        raise ValueError(f"{name} must be -1 (no owner) or a vehicle index >= 0, got {value!r}")
    return arr


@dataclass(frozen=True)
class RotorDownwash(KernelWind):
    """Momentum-theory downwash of a set of rotors, summed, (2.22)-(2.23) (signs read as in the
    module docstring).

    hubs : (n, 3) hub positions, m (a single (3,) is one rotor).
    induced_velocity : ``v_i`` per rotor, (n,) or a scalar for all, m/s, >= 0.
    axes : (n, 3) thrust axes (the rotor's ``b_z`` in the inertial frame), or one (3,) for all;
        normalised here (must be non-zero). Default ``None``: all vertical, (0, 0, 1).
    owners : (n,) owner vehicle ids or a scalar for all, ints >= -1; default ``None``: all -1.
    rotor_radius : ``R``, m, > 0. Default 0.127 (a 10-inch propeller).
    k : shaping parameter, dimensionless, >= 0. Default 1.0 (assumed).
    h : shaping length, m, > 0. Default 0.127 = R (assumed: the tube contracts within 1-2 radii).

    The per-rotor data are stored as tuples (``hubs`` and ``axes`` as tuples of 3-tuples,
    ``induced_velocity`` and ``owners`` as tuples), so the dataclass stays hashable and ``==``
    compares values; the ``*_array`` properties give them as arrays.
    """

    hubs: tuple
    induced_velocity: float | tuple = 4.0
    axes: tuple | None = None
    owners: int | tuple | None = None
    rotor_radius: float = 0.127
    k: float = 1.0
    h: float = 0.127

    _kind = KIND_ROTOR_DOWNWASH
    _add = staticmethod(rotor_downwash_add)

    def __post_init__(self):
        hubs = as_array(self.hubs, "RotorDownwash.hubs", (-1, 3))
        n = len(hubs)
        if n == 0:
            raise ValueError("RotorDownwash.hubs must hold at least one rotor, got shape (0, 3)")
        vi = np.asarray(self.induced_velocity, dtype=np.float64)
        if vi.ndim == 0:
            vi = np.full(n, vi)
        if vi.shape != (n,):
            raise ValueError(
                f"RotorDownwash.induced_velocity must be a scalar or have shape ({n},), "
                f"got {vi.shape}"
            )
        vi = np.array([non_negative(v, "RotorDownwash.induced_velocity") for v in vi])
        if self.axes is None:
            axes = np.tile([0.0, 0.0, 1.0], (n, 1))
        else:
            axes = np.asarray(self.axes, dtype=np.float64)
            if axes.shape == (3,):
                axes = np.tile(axes, (n, 1))
            axes = as_array(axes, "RotorDownwash.axes", (n, 3))
            norm = np.linalg.norm(axes, axis=1)
            if np.any(norm < 1e-12):
                raise ValueError(f"RotorDownwash.axes must be non-zero vectors, got {self.axes!r}")
            axes = axes / norm[:, None]
        owners = np.full(n, -1, np.int64) if self.owners is None else self.owners
        owners = _owner_ids(owners, n, "RotorDownwash.owners")
        set_ = object.__setattr__
        set_(self, "hubs", tuple(tuple(map(float, p)) for p in hubs))
        set_(self, "induced_velocity", tuple(map(float, vi)))
        set_(self, "axes", tuple(tuple(map(float, a)) for a in axes))
        set_(self, "owners", tuple(map(int, owners)))
        set_(self, "rotor_radius", positive(self.rotor_radius, "RotorDownwash.rotor_radius"))
        set_(self, "k", non_negative(self.k, "RotorDownwash.k"))
        set_(self, "h", positive(self.h, "RotorDownwash.h"))

    @classmethod
    def quadrotor(
        cls,
        position,
        attitude=(0.0, 0.0, 0.0),
        arm_length: float = 0.21,
        rotor_offset: float = 0.03,
        induced_velocity=4.0,
        owner: int = -1,
        **shared,
    ) -> RotorDownwash:
        """The four rotors of a quadrotor at ``position`` (3,), m, with 3-2-1 Euler ``attitude``
        ``(phi, theta, psi)``, rad.

        The hubs sit at ``r_k/G`` = (L, 0, -d), (-L, 0, -d), (0, L, -d), (0, -L, -d) in the body
        frame (rotors 1-4 in the moment arms of (3.11)-(3.12)), ``L = arm_length`` (default
        0.21 m) and ``d = rotor_offset`` (default 0.03 m), rotated by ``R = Rz(psi) Ry(theta)
        Rx(phi)`` of (3.5); every axis is ``R e_z``. ``induced_velocity`` is a scalar or (4,),
        default 4.0 m/s (Fig. 2.2). ``owner`` is the vehicle id (default -1); ``shared`` passes
        ``rotor_radius``, ``k``, ``h``.
        """
        pos = as_array(position, "RotorDownwash.quadrotor position", (3,))
        att = as_array(attitude, "RotorDownwash.quadrotor attitude", (3,))
        arm = positive(arm_length, "RotorDownwash.quadrotor arm_length")
        d = finite_scalar(rotor_offset, "RotorDownwash.quadrotor rotor_offset")
        rot = _rot321(*att)
        body = np.array([[arm, 0.0, -d], [-arm, 0.0, -d], [0.0, arm, -d], [0.0, -arm, -d]])
        hubs = pos + body @ rot.T
        return cls(
            hubs=hubs,
            induced_velocity=induced_velocity,
            axes=rot[:, 2],
            owners=owner,
            **shared,
        )

    @property
    def n_rotors(self) -> int:
        return len(self.hubs)

    @property
    def hubs_array(self) -> np.ndarray:
        """(n, 3) hub positions, m."""
        return np.array(self.hubs, dtype=np.float64)

    @property
    def axes_array(self) -> np.ndarray:
        """(n, 3) unit thrust axes."""
        return np.array(self.axes, dtype=np.float64)

    @property
    def induced_velocity_array(self) -> np.ndarray:
        """(n,) induced velocities, m/s."""
        return np.array(self.induced_velocity, dtype=np.float64)

    @property
    def owners_array(self) -> np.ndarray:
        """(n,) owner ids (int64)."""
        return np.array(self.owners, dtype=np.int64)

    def contracted_radius(self, distance_below) -> np.ndarray:
        """Streamtube radius ``R / sqrt(1 + tanh(k s / h))`` at ``s`` = ``distance_below`` > 0."""
        s = np.asarray(distance_below, dtype=np.float64)
        return self.rotor_radius / np.sqrt(1.0 + np.tanh(self.k * s / self.h))

    def _params(self) -> np.ndarray:
        rows = np.column_stack(
            (self.hubs_array, self.axes_array, self.induced_velocity_array, self.owners_array)
        )
        head = [float(self.n_rotors), self.rotor_radius, self.k, self.h]
        return np.concatenate((head, rows.ravel()))


# Effective (eddy) viscosity default: the half-velocity radius of (3.49) at depth zeta is
# r_half = sqrt(4 ln2 zeta mu / (rho W0)); r_half = 0.3 m at zeta = 1 m with W0 = 4 m/s and
# rho = 1.225 kg/m^3 needs mu = 0.159 Pa s, rounded to 0.16 (r_half = 0.301 m).
_JET_MU = 0.16


@dataclass(frozen=True)
class JetDownwash(KernelWind):
    """Gaussian jet below an idealised hovering rotorcraft, (3.49) (see the module docstring).

    source : ``(x_s, y_s, z_s)``, m, the rotorcraft centre. Default (0, 0, 0). Stored as a tuple.
    W0 : peak (linearisation) velocity, m/s, >= 0. Default 4.0 (the v_i of Fig. 2.2, assumed).
    C : length scale of the 1/zeta decay, m, > 0; also the floor on zeta. Default 0.5 (assumed).
    rho : air density, kg/m^3, > 0. Default 1.225.
    mu : *effective* (turbulent eddy) dynamic viscosity, Pa s, > 0. The molecular 1.8e-5 would
        give a jet a few mm wide. Default 0.16, chosen so that with the default W0 and rho the
        half-velocity radius 1 m below the source is 0.30 m
        (``r_half = sqrt(4 ln2 zeta mu / (rho W0))``).
    """

    source: tuple[float, float, float] = (0.0, 0.0, 0.0)
    W0: float = 4.0
    C: float = 0.5
    rho: float = 1.225
    mu: float = _JET_MU

    _kind = KIND_JET
    _add = staticmethod(jet_add)

    def __post_init__(self):
        src = as_array(self.source, "JetDownwash.source", (3,))
        object.__setattr__(self, "source", tuple(map(float, src)))
        object.__setattr__(self, "W0", non_negative(self.W0, "JetDownwash.W0"))
        object.__setattr__(self, "C", positive(self.C, "JetDownwash.C"))
        object.__setattr__(self, "rho", positive(self.rho, "JetDownwash.rho"))
        object.__setattr__(self, "mu", positive(self.mu, "JetDownwash.mu"))

    @property
    def nu_eff(self) -> float:
        """Effective kinematic viscosity ``mu / rho``, m^2/s."""
        return self.mu / self.rho

    def half_width(self, depth) -> np.ndarray:
        """Half-velocity radius, m, at ``depth`` = zeta below the source (zeta floored at C)."""
        zeta = np.maximum(np.asarray(depth, dtype=np.float64), self.C)
        return np.sqrt(4.0 * math.log(2.0) * zeta * self.nu_eff / self.W0)

    def _params(self) -> np.ndarray:
        return np.array([*self.source, self.W0, self.C, self.nu_eff])
