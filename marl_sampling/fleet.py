"""The fleet: N vehicles commanded by desired planar velocity, the one motion layer of every env.

``Fleet(FleetConfig(...))`` advances N vehicles over an env step of ``dt`` s:

* ``dynamics="kinematic"`` (default, the single integrator xdot = u of the sampling chapters
  4 and 5, e.g. (3.51)–(3.52)): each vehicle moves at its commanded velocity, saturated in norm
  at ``max_speed`` (the saturation docs/ARCHITECTURE.md asks for in place of the speed factor
  of (4.6)), at a fixed altitude.
* ``dynamics="quadrotor"``: the 6-DOF model of ``dynamics.quadrotor`` at a fixed inner step
  ``physics_dt``, each vehicle flown by the velocity-tracking mode of the layered controller
  (``control.feedback_linearization``) at the commanded velocity (same saturation) and altitude,
  in the wind ``wind`` (any sum of ``KernelWind`` fields: uniform, airwake, Dryden, ...) plus, if
  ``mutual_downwash``, the momentum-theory downwash (2.22)–(2.23) of every other vehicle's
  rotors, rebuilt at every inner step from their hubs, axes and thrusts. A rotor's induced
  velocity in that wake is the momentum-theory hover value at its thrust,
  v_h sqrt(F_k / F_hover). The whole inner loop (controller, wake, RK4) runs in one numba call.

A vehicle that flips past 90 degrees in roll or pitch, drops below ``ground_altitude`` or whose
state stops being finite is reported as crashed: it keeps its last finite position, its
velocities are zeroed, it receives no commands and stops producing a wake. Nothing returns NaN.

Reported per vehicle: positions (N, 3) m, velocities (N, 3) m/s, attitudes (N, 3) rad
(phi, theta, psi), the wind at its centre of mass (N, 3) m/s, crashed (N,) bool, and the pairs
closer than ``safety_distance``.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass, field, fields

import numpy as np
from numba import njit, prange

from marl_sampling._validation import (
    as_array,
    documented_fields,
    finite_scalar,
    flag,
    positive,
    positive_int,
)
from marl_sampling.control.feedback_linearization import (
    MODE_VELOCITY,
    FLGains,
    fl_control,
    fl_workspace,
)
from marl_sampling.dynamics.quadrotor import (
    P_G,
    P_MASS,
    P_VH,
    POINTS_PER_VEHICLE,
    UPSET_NONE,
    QuadrotorParams,
    hub_position,
    rk4_into,
    rk4_workspace,
    rotation_matrix,
    sample_points,
    upset,
    vehicle_owners,
)
from marl_sampling.wind.base import KIND_ROTOR_DOWNWASH, KernelSpec, spec_of
from marl_sampling.wind.kernel import new_memo, wind_batch, wind_batch_memo
from marl_sampling.wind.turbulence import no_gust_table

DYNAMICS = ("kinematic", "quadrotor")
COMPENSATION = ("oracle", "none", "nominal")
# the controller's wind estimate as the kernels take it: COMPENSATION's indices
EST_ORACLE, EST_NONE, EST_NOMINAL = (COMPENSATION.index(c) for c in ("oracle", "none", "nominal"))
_DOWNWASH_HEADER = 4  # n_rotors, R, k, h (layout of marl_sampling.wind.downwash)
_DOWNWASH_STRIDE = 8  # x, y, z, n_x, n_y, n_z, v_i, owner


@documented_fields
@dataclass(frozen=True)
class FleetConfig:
    """Configuration of a ``Fleet`` (an env's ``fleet_overrides`` set these fields). Every
    field's own text is in the ``Fields`` section below."""

    n_vehicles: int = 10
    """N, the vehicles."""
    max_speed: float = 0.3
    """v_max, m/s: the norm limit of the commanded planar velocity."""
    altitude: float = 1.0
    """m, the commanded flight altitude (and the kinematic vehicles' altitude)."""
    dynamics: str = "kinematic"
    """one of ``DYNAMICS``: ``"kinematic"`` or ``"quadrotor"`` (6-DOF in wind)."""
    physics_dt: float = 0.005
    """s, the inner step of control and RK4 in quadrotor mode (200 Hz)."""
    wind: object = None
    """quadrotor mode: the wind field (``None``: still air); it must have a ``kernel_spec``."""
    mutual_downwash: bool = True
    """quadrotor mode: add every other vehicle's rotor downwash."""
    downwash_k: float = 1.0
    """the downwash's shaping parameter k of (2.22)-(2.23)."""
    downwash_h: float = 0.127
    """m, the downwash's shaping parameter h of (2.22)-(2.23)."""
    compensation: str = "oracle"
    """the controller's wind estimate, one of ``COMPENSATION``: ``"oracle"`` (the true wind at
    its hubs and centre of mass, refreshed every inner step, with the aerodynamic model),
    ``"none"`` (aerodynamic model, zero wind estimate) or ``"nominal"`` (the nominal model of
    Fig. 3.4); the kernels take its index (``EST_ORACLE``, ``EST_NONE``, ``EST_NOMINAL``)."""
    quadrotor: QuadrotorParams = field(default_factory=QuadrotorParams)
    """the vehicle's parameters."""
    gains: FLGains = field(default_factory=FLGains)
    """the controller's gains."""
    safety_distance: float = 0.3
    """m: pairs of vehicles closer than this are reported (``Fleet.collisions``)."""
    ground_altitude: float = 0.0
    """m, the ground's height (quadrotor mode: a vehicle below it has crashed)."""

    def __post_init__(self):
        positive_int(self.n_vehicles, "FleetConfig.n_vehicles")
        positive(self.max_speed, "FleetConfig.max_speed")
        finite_scalar(self.altitude, "FleetConfig.altitude")
        if self.dynamics not in DYNAMICS:
            raise ValueError(
                f"FleetConfig.dynamics must be one of {DYNAMICS}, got {self.dynamics!r}"
            )
        positive(self.physics_dt, "FleetConfig.physics_dt")
        if self.compensation not in COMPENSATION:
            raise ValueError(
                f"FleetConfig.compensation must be one of {COMPENSATION}, got {self.compensation!r}"
            )
        positive(self.downwash_k, "FleetConfig.downwash_k")
        positive(self.downwash_h, "FleetConfig.downwash_h")
        positive(self.safety_distance, "FleetConfig.safety_distance")
        finite_scalar(self.ground_altitude, "FleetConfig.ground_altitude")
        flag(self.mutual_downwash, "FleetConfig.mutual_downwash")
        if not isinstance(self.quadrotor, QuadrotorParams):
            raise ValueError(
                f"FleetConfig.quadrotor must be a QuadrotorParams, got {self.quadrotor!r}"
            )
        if not isinstance(self.gains, FLGains):
            raise ValueError(f"FleetConfig.gains must be an FLGains, got {self.gains!r}")
        if self.dynamics == "quadrotor":
            if self.altitude <= self.ground_altitude:
                raise ValueError(
                    f"FleetConfig.altitude ({self.altitude} m) must be above ground_altitude "
                    f"({self.ground_altitude} m) in quadrotor mode"
                )
            if self.wind is not None and spec_of(self.wind) is None:
                raise ValueError(
                    "FleetConfig.wind must be built from marl_sampling.wind fields (it needs a "
                    f"kernel_spec for the numba fleet), got {type(self.wind).__name__}"
                )


def config_with_overrides(overrides, reserved=(), **env_kwargs) -> FleetConfig:
    """The ``FleetConfig`` an env builds from ``env_kwargs`` and its ``fleet_overrides``.

    ``ValueError`` naming ``fleet_overrides`` for anything but a mapping of ``FleetConfig``
    fields, for a key the env sets itself (a key of ``env_kwargs`` or of ``reserved``), or for a
    value ``FleetConfig`` rejects.
    """
    if not isinstance(overrides, dict):
        raise ValueError(f"fleet_overrides must be a dict of FleetConfig fields, got {overrides!r}")
    known = {f.name for f in fields(FleetConfig)}
    unknown = sorted(str(k) for k in overrides if k not in known)
    if unknown:
        raise ValueError(f"fleet_overrides has unknown FleetConfig field(s) {unknown}")
    taken = sorted(k for k in overrides if k in env_kwargs or k in reserved)
    if taken:
        raise ValueError(f"fleet_overrides may not set {taken}: the env sets them from its config")
    try:
        return FleetConfig(**env_kwargs, **overrides)
    except ValueError as err:
        raise ValueError(f"fleet_overrides: {err}") from None


@njit(cache=True)
def _fill_downwash(state, forces, crashed, params, block):
    """Write every vehicle's four rotors into a RotorDownwash parameter block (in place)."""
    R = np.empty((3, 3))
    hub = np.empty(3)
    hover = params[P_MASS] * params[P_G] / 4.0
    vh = params[P_VH]
    for i in range(state.shape[0]):
        rotation_matrix(state[i, 6], state[i, 7], state[i, 8], R)
        for k in range(4):
            hub_position(state[i], R, k, params, hub)
            j = _DOWNWASH_HEADER + _DOWNWASH_STRIDE * (4 * i + k)
            for a in range(3):
                block[j + a] = hub[a]
                block[j + 3 + a] = R[a, 2]
            f = forces[i, k] if forces[i, k] > 0.0 else 0.0
            block[j + 6] = 0.0 if crashed[i] else vh * math.sqrt(f / hover)
            block[j + 7] = i


#: B quadrotor fleets' arrays, fleet b in row b, as the fleet kernels read and write them (the
#: caller passes a plain tuple in this order; the kernels name them): states (B, N, 12), the
#: controller's integrators (B, N, 3) and last forces (B, N, 4), crashed (B, N), the targets
#: (B, N, 7) of ``fl_control``, each fleet's wind parameters (B, P) and gust memo (B, C, 4), its
#: clock t0 (B,) s, and the wind at its centres of mass (B, N, 3) out
FleetArrays = namedtuple(
    "FleetArrays", "state integ f_prev crashed targets wparams memo t0 wind_cm"
)
#: what the fleets share: the wind estimate (EST_*), the wind layout (codes, offsets, the start
#: of the downwash block or -1), the inner step dt (s) and their number, the ``as_array()`` of
#: ``QuadrotorParams`` and ``FLGains``, and the ground altitude (m)
FleetSetup = namedtuple(
    "FleetSetup", "est_mode codes offsets dw_start dt n_sub params gains ground"
)


@njit(cache=True, inline="always")
def _fleet_substeps(f, s, b):
    """Advance fleet b of ``FleetArrays`` f by ``s.n_sub`` inner steps of ``s.dt`` (``FleetSetup``
    s; its arrays in place): the controller, the wake of the others, the RK4 step
    (``rk4_into``) and the crash rule, then the wind at the centres of mass."""
    state, integ, f_prev, crashed = f.state[b], f.integ[b], f.f_prev[b], f.crashed[b]
    codes, offsets, wparams, memo, params = s.codes, s.offsets, f.wparams[b], f.memo[b], s.params
    n = state.shape[0]
    owners = vehicle_owners(n)
    cm_owners = np.arange(n)
    forces = np.zeros((n, 4))
    new = np.empty_like(state)
    cm = np.empty((n, 3))
    points = np.empty((n * POINTS_PER_VEHICLE, 3))
    est = np.zeros((n * POINTS_PER_VEHICLE, 3))
    ws = rk4_workspace(n)
    gusts = no_gust_table()
    ctrl = fl_workspace()
    aero = s.est_mode != EST_NOMINAL
    t = f.t0[b]
    for _ in range(s.n_sub):
        if s.dw_start >= 0:
            _fill_downwash(state, f_prev, crashed, params, wparams[s.dw_start :])
        if s.est_mode == EST_ORACLE:  # the true wind at the hubs and centres of mass
            sample_points(state, params, points)
            wind_batch_memo(codes, offsets, wparams, points, owners, t, est, memo, gusts)
        est3 = est.reshape((n, POINTS_PER_VEHICLE, 3))
        fl_control(state, f.targets[b], MODE_VELOCITY, est3, aero, s.gains, s.dt, params, integ,
                   f_prev, forces, ctrl)  # fmt: skip
        for i in range(n):
            if crashed[i]:
                for k in range(4):
                    forces[i, k] = 0.0
        rk4_into(state, forces, codes, offsets, wparams, owners, t, s.dt, params, ws, memo, gusts,
                 new)  # fmt: skip
        for i in range(n):
            if crashed[i]:
                continue
            if upset(new[i]) == UPSET_NONE and not new[i, 2] < s.ground:
                for a in range(12):
                    state[i, a] = new[i, a]
            else:
                crashed[i] = True
                for a in range(3, 6):
                    state[i, a] = 0.0
                for a in range(9, 12):
                    state[i, a] = 0.0
                for k in range(4):
                    f_prev[i, k] = 0.0
        t += s.dt
    for i in range(n):
        cm[i, 0] = state[i, 0]
        cm[i, 1] = state[i, 1]
        cm[i, 2] = state[i, 2]
    wind_batch_memo(codes, offsets, wparams, cm, cm_owners, t, f.wind_cm[b], memo, gusts)


@njit(cache=True)
def fleets_substeps(fleets, setup):
    """``_fleet_substeps`` for each of B fleets of one wind layout in one call (a batched env's
    copies; ``Fleet.advance`` is B = 1): fleets and setup the tuples of ``FleetArrays`` and
    ``FleetSetup``, fleet b with its own wind parameters, gust memo and clock."""
    f, s = FleetArrays(*fleets), FleetSetup(*setup)
    for b in range(f.state.shape[0]):
        _fleet_substeps(f, s, b)


@njit(cache=True)
def _fleet_lane(fleets, setup, b):
    """``_fleet_substeps`` of fleet b, a call of its own for ``fleets_substeps_threads``:
    inside a ``prange`` body numba's parallel lowering drops the writes into arrays reached
    through a named tuple's fields (numba issues #5872, #7135), so that body must not see
    ``FleetArrays``."""
    _fleet_substeps(FleetArrays(*fleets), FleetSetup(*setup), b)


@njit(cache=True, parallel=True)
def fleets_substeps_threads(fleets, setup):
    """``fleets_substeps`` with the fleets spread over numba's threads (each fleet's arithmetic
    is the serial kernel's, so the states are the same bit for bit at any thread count)."""
    for b in prange(fleets[0].shape[0]):
        _fleet_lane(fleets, setup, b)


@njit(cache=True)
def _close_pairs(state, distance):
    """(k, 2) index pairs i < j whose positions are closer than ``distance``."""
    n = state.shape[0]
    out = np.empty((n * (n - 1) // 2, 2), np.int64)
    k = 0
    d2 = distance * distance
    for i in range(n):
        for j in range(i + 1, n):
            dx = state[i, 0] - state[j, 0]
            dy = state[i, 1] - state[j, 1]
            dz = state[i, 2] - state[j, 2]
            if dx * dx + dy * dy + dz * dz < d2:
                out[k, 0] = i
                out[k, 1] = j
                k += 1
    return out[:k]


@njit(cache=True)
def count_close_pairs(states, distance):
    """(B,) numbers of vehicle pairs closer than ``distance`` in each of B fleets (B, N, 12)."""
    out = np.zeros(states.shape[0], np.int64)
    for b in range(states.shape[0]):
        out[b] = _close_pairs(states[b], distance).shape[0]
    return out


def confine(states: np.ndarray, bounds) -> None:
    """``Fleet.confine`` for states (..., 12) of any leading shape (in place)."""
    _confine(states.reshape(-1, 12), *(float(b) for b in bounds))


@njit(cache=True)
def _confine(state, x0, x1, y0, y1):
    for i in range(state.shape[0]):
        for a, lo, hi in ((0, x0, x1), (1, y0, y1)):
            if state[i, a] < lo:
                state[i, a] = lo
                if state[i, 3 + a] < 0.0:
                    state[i, 3 + a] = 0.0
            elif state[i, a] > hi:
                state[i, a] = hi
                if state[i, 3 + a] > 0.0:
                    state[i, 3 + a] = 0.0


def saturate_commands(v: np.ndarray, max_speed: float) -> np.ndarray:
    """Planar commands (..., N, 2) m/s with every norm limited to ``max_speed`` (in place), the
    rows of a team (the axis before the last) rescaled together when one of them exceeds it;
    ``ValueError`` for a non-finite command. The batched envs pass (B, N, 2)."""
    n2 = v[..., 0] ** 2 + v[..., 1] ** 2
    if not np.isfinite(n2).all():
        bad = np.argwhere(~np.isfinite(n2))[0]
        raise ValueError(
            f"velocity_commands has a non-finite value in row {bad[-1]}: {v[tuple(bad)]}"
        )
    vmax = max_speed
    exceed = n2 > vmax * vmax
    if exceed.any():
        scale = np.minimum(1.0, vmax / np.sqrt(np.maximum(n2, 1e-300)))
        if v.ndim > 2:
            # a team with no row above the limit stays as a single fleet leaves it (at the
            # limit the factor can round below 1)
            scale = np.where(exceed.any(axis=-1)[..., None], scale, 1.0)
        v *= scale[..., None]
    return v


def kinematic_advance(state: np.ndarray, v: np.ndarray, dt: float) -> None:
    """The single integrator: positions += dt v, planar velocities = v, for states (..., N, 12)
    and commands (..., N, 2) (in place)."""
    state[..., 0:2] += dt * v
    state[..., 3:5] = v


class Fleet:
    """N vehicles in kinematic or quadrotor mode; see the module docstring.

    >>> fleet = Fleet(FleetConfig(n_vehicles=3))
    >>> fleet.reset([[0, 0], [1, 0], [0, 1]])
    >>> fleet.advance([[0.1, 0], [0, 0.1], [0, 0]], dt=0.03)
    """

    def __init__(self, config: FleetConfig | None = None, state: np.ndarray | None = None):
        """``state`` : optional (N, 12) float64 array the fleet keeps its state in (a batched env
        passes a view of its (B, N, 12) array)."""
        self.config = config if config is not None else FleetConfig()
        c = self.config
        self.n = c.n_vehicles
        if state is not None and (state.shape != (self.n, 12) or state.dtype != np.float64):
            raise ValueError(f"state must be a float64 array of shape ({self.n}, 12)")
        self.state = np.zeros((self.n, 12)) if state is None else state
        self._p = c.quadrotor.as_array()
        self._g = c.gains.as_array()
        self._est_mode = COMPENSATION.index(c.compensation)
        ext = spec_of(c.wind)
        self._dw_start = -1
        if c.dynamics == "quadrotor" and c.mutual_downwash and self.n > 1:
            block = np.zeros(_DOWNWASH_HEADER + _DOWNWASH_STRIDE * 4 * self.n)
            block[:4] = (4 * self.n, c.quadrotor.rotor_radius, c.downwash_k, c.downwash_h)
            self._dw_start = int(ext.offsets[-1])
            ext = KernelSpec.concat([ext, KernelSpec.single(KIND_ROTOR_DOWNWASH, block)])
        self._spec = ext
        self._wparams = ext.params.copy()
        self._memo = new_memo(len(ext.codes))  # the gusts last computed (rk4_into)
        self.reset(np.zeros((self.n, 2)))

    # ------------------------------------------------------------------ state
    def reset(self, positions, t0: float = 0.0, yaw=None) -> None:
        """Place the vehicles at ``positions`` (N, 2) m (at the configured altitude) or (N, 3) m.

        Quadrotor mode starts each vehicle in hover (rotor forces m g / 4, integrators zeroed).
        """
        pos = np.asarray(positions, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[0] != self.n or pos.shape[1] not in (2, 3):
            raise ValueError(
                f"positions must have shape ({self.n}, 2) or ({self.n}, 3), got {pos.shape}"
            )
        pos = as_array(pos, "positions", (self.n, pos.shape[1]))
        self.time = finite_scalar(t0, "t0")
        self.state[...] = 0.0
        self.state[:, :2] = pos[:, :2]
        self.state[:, 2] = pos[:, 2] if pos.shape[1] == 3 else self.config.altitude
        if yaw is not None:
            self.state[:, 8] = np.broadcast_to(as_array(yaw, "yaw", (-1,)), (self.n,))
        self._yaw_ref = self.state[:, 8].copy()
        self.crashed = np.zeros(self.n, dtype=np.bool_)
        self._integ = np.zeros((self.n, 3))
        self._f_prev = np.full((self.n, 4), self.config.quadrotor.hover_force)
        if self._dw_start >= 0:  # the wake of the new hover, not the last episode's
            _fill_downwash(
                self.state, self._f_prev, self.crashed, self._p, self._wparams[self._dw_start :]
            )
        self.wind = self._wind_now()

    def _wind_now(self) -> np.ndarray:
        if self.config.dynamics == "kinematic":
            return np.zeros((self.n, 3))
        return self.wind_at(self.state[:, :3], np.arange(self.n))

    def wind_at(self, points, owners=None, downwash_only: bool = False) -> np.ndarray:
        """The wind (n, 3) m/s at ``points`` (n, 3) m now: the configured field plus, with
        ``mutual_downwash``, every vehicle's rotor wake as of the last inner step (zeros in
        kinematic mode). ``owners`` (n,) ints: the vehicle each point rides on (its own wake is
        left out), default -1 (free points). ``downwash_only``: the mutual downwash alone."""
        pts = as_array(points, "points", (-1, 3))
        out = np.zeros_like(pts)
        if self.config.dynamics == "kinematic" or (downwash_only and self._dw_start < 0):
            return out
        own = np.full(len(pts), -1, np.int64) if owners is None else np.asarray(owners, np.int64)
        if own.shape != (len(pts),):
            raise ValueError(f"owners must have shape ({len(pts)},), got {own.shape}")
        codes, offsets, params = self._spec.codes, self._spec.offsets, self._wparams
        if downwash_only:
            params = params[self._dw_start :]
            codes, offsets = codes[-1:], np.array([0, len(params)], np.int64)
        wind_batch(codes, offsets, params, pts, own, self.time, out)
        return out

    @property
    def positions(self) -> np.ndarray:
        return self.state[:, 0:3].copy()

    @property
    def xy(self) -> np.ndarray:
        return self.state[:, 0:2].copy()

    @property
    def velocities(self) -> np.ndarray:
        return self.state[:, 3:6].copy()

    @property
    def attitudes(self) -> np.ndarray:
        return self.state[:, 6:9].copy()

    @property
    def rotor_forces(self) -> np.ndarray:
        """Last rotor forces (N, 4) N (hover forces in kinematic mode)."""
        return self._f_prev.copy()

    def collisions(self) -> list[tuple[int, int]]:
        """Pairs (i, j), i < j, of vehicles closer than ``safety_distance``, crashed included."""
        pairs = _close_pairs(self.state, self.config.safety_distance)
        return [(int(a), int(b)) for a, b in pairs]

    def confine(self, bounds) -> None:
        """Keep every vehicle inside ``bounds`` = (x_min, x_max, y_min, y_max) m: a vehicle past
        a wall is put back on it and its velocity into the wall is zeroed."""
        confine(self.state, bounds)

    # ------------------------------------------------------------------ motion
    def saturate(self, velocity_commands) -> np.ndarray:
        """Commands (N, 2) m/s, each norm limited to ``max_speed``; checks shape and values."""
        v = np.array(velocity_commands, dtype=np.float64)
        if v.shape != (self.n, 2):
            raise ValueError(f"velocity_commands must have shape ({self.n}, 2), got {v.shape}")
        return saturate_commands(v, self.config.max_speed)

    def advance(self, velocity_commands, dt: float, altitude=None) -> None:
        """Move every vehicle for ``dt`` s at its commanded planar velocity (N, 2) m/s.

        altitude : optional (N,) or scalar commanded altitude (m) for quadrotor mode.
        """
        v = self.saturate(velocity_commands)
        if not dt > 0.0 or not math.isfinite(dt):
            raise ValueError(f"dt must be positive and finite, got {dt!r}")
        c = self.config
        if c.dynamics == "kinematic":
            if self.crashed.any():
                v[self.crashed] = 0.0
            kinematic_advance(self.state, v, dt)
            self.time += dt
            return
        n_sub = max(1, int(round(dt / c.physics_dt)))
        h = dt / n_sub
        targets = np.zeros((self.n, 7))
        targets[:, 4:6] = v
        z = c.altitude if altitude is None else altitude
        targets[:, 2] = np.broadcast_to(np.asarray(z, dtype=np.float64), (self.n,))
        if not np.all(np.isfinite(targets[:, 2])):
            raise ValueError(f"altitude must be finite, got {altitude!r}")
        targets[:, 3] = self._yaw_ref  # hold the heading of reset()
        wind_cm = np.empty((1, self.n, 3))
        fleet = (self.state, self._integ, self._f_prev, self.crashed, targets, self._wparams,
                 self._memo)  # fmt: skip
        setup = (self._est_mode, self._spec.codes, self._spec.offsets, self._dw_start, h, n_sub,
                 self._p, self._g, c.ground_altitude)  # fmt: skip
        fleets_substeps(tuple(a[None] for a in fleet) + (np.array([self.time]), wind_cm), setup)
        self.time += dt
        self.wind = wind_cm[0]


class CopyFleet(Fleet):
    """A ``Fleet`` whose arrays are copy b's rows of a ``FleetStack``'s stacked ones: ``views``
    maps ``"state"`` and the names of ``_BOUND`` to them; every ``reset`` (the env's, or a
    caller's on ``env.fleet``) writes its fresh arrays into them, so that the stack's one kernel
    call for all copies (``fleets_substeps``) steps what this fleet holds."""

    _BOUND = ("crashed", "_integ", "_f_prev", "_yaw_ref", "_wparams", "_memo")

    def __init__(self, config: FleetConfig, views: dict):
        self._views = views
        super().__init__(config, state=views["state"])

    def reset(self, positions, t0: float = 0.0, yaw=None) -> None:
        super().reset(positions, t0, yaw)
        for name in self._BOUND:
            view, value = self._views[name], getattr(self, name)
            if value is view:
                continue
            if value.shape != view.shape:  # a wind whose layout differs from the stack's
                raise ValueError(f"CopyFleet: {name} has shape {value.shape}, not {view.shape}")
            view[...] = value
            setattr(self, name, view)


#: the ``FleetStack`` arrays that hold a copy's state (row b: copy b) and a step writes: a
#: batched task that leaves a copy as it was (``envs.task.copies_kept``) puts these rows back
FLEET_STACK_ARRAYS = ("vehicles", "crashed", "_integ", "_f_prev", "_yaw", "_memo", "_targets")


class FleetStack:
    """B quadrotor fleets of one configuration and one wind layout (a batched env's copies) on
    stacked arrays, advanced by one numba call: ``Fleet.advance``'s arithmetic for each copy,
    bit for bit.

    ``config``'s wind fixes the layout (which fields, how many parameters); each copy's own
    fleet, ``start(b, config)``, may bring its own wind of that layout (e.g. gusts drawn per
    episode). Public arrays, copy b in row b: ``vehicles`` (B, N, 12), ``crashed`` (B, N),
    ``wparams`` (B, P) the wind kernel's parameters (with ``codes``, ``offsets``, ``dw_start``
    the wind layout, ``params`` the vehicle's), and ``fleets`` the B ``CopyFleet`` views.
    ``threaded``: the copies spread over numba's threads (the same bits).
    """

    def __init__(self, config: FleetConfig, num: int, threaded: bool = False):
        if config.dynamics != "quadrotor":
            raise ValueError("FleetStack steps quadrotor fleets (kinematic ones need no stack)")
        template = Fleet(config)
        self.config = config
        self.threaded = flag(threaded, "threaded")
        B, N = positive_int(num, "num"), config.n_vehicles
        self.codes, self.offsets = template._spec.codes, template._spec.offsets
        self.dw_start = template._dw_start
        self.params, self._gains, self._est_mode = template._p, template._g, template._est_mode
        self.vehicles = np.zeros((B, N, 12))
        self.crashed = np.zeros((B, N), np.bool_)
        self._integ = np.zeros((B, N, 3))
        self._f_prev = np.zeros((B, N, 4))
        self._yaw = np.zeros((B, N))
        self.wparams = np.zeros((B, template._wparams.size))
        self._memo = np.zeros((B,) + template._memo.shape)
        self._targets = np.zeros((B, N, 7))  # Fleet.advance's: altitude, yaw, velocity
        self._targets[:, :, 2] = config.altitude
        self.fleets: list = [None] * B

    def views(self, b: int) -> dict:
        """Row b of the stacked arrays, keyed by the ``Fleet`` attribute each stands for."""
        return {
            "state": self.vehicles[b],
            "crashed": self.crashed[b],
            "_integ": self._integ[b],
            "_f_prev": self._f_prev[b],
            "_yaw_ref": self._yaw[b],
            "_wparams": self.wparams[b],
            "_memo": self._memo[b],
        }

    def start(self, b: int, config: FleetConfig | None = None) -> CopyFleet:
        """A new fleet for copy b (``config`` default: the stack's), viewing row b; the caller
        then ``reset``s it."""
        self.fleets[b] = CopyFleet(self.config if config is None else config, self.views(b))
        return self.fleets[b]

    def times(self, lo: int = 0, hi: int | None = None) -> np.ndarray:
        """The clocks (s) of copies lo ... hi - 1."""
        return np.array([f.time for f in self.fleets[lo:hi]])

    def advance(self, velocity_commands: np.ndarray, dt: float, altitude=None) -> np.ndarray:
        """``Fleet.advance`` of every copy: commands (B, N, 2) m/s (saturated here), for ``dt``
        s, at ``altitude`` (N,) m (default the config's). Returns the clocks after the step."""
        c = self.config
        n_sub = max(1, int(round(dt / c.physics_dt)))
        targets = self._targets
        v = np.array(velocity_commands, dtype=np.float64)  # the caller's stays as it is
        targets[:, :, 4:6] = saturate_commands(v, c.max_speed)
        if altitude is not None:
            targets[:, :, 2] = altitude
        targets[:, :, 3] = self._yaw  # hold the heading of reset()
        wind_cm = np.empty(self.vehicles.shape[:2] + (3,))
        times = self.times()
        substeps = fleets_substeps_threads if self.threaded else fleets_substeps
        fleets = (self.vehicles, self._integ, self._f_prev, self.crashed, targets, self.wparams,
                  self._memo, times, wind_cm)  # fmt: skip
        setup = (self._est_mode, self.codes, self.offsets, self.dw_start, dt / n_sub, n_sub,
                 self.params, self._gains, c.ground_altitude)  # fmt: skip
        substeps(fleets, setup)
        times = times + dt  # each fleet's clock, as Fleet.advance moves it
        for b, fleet in enumerate(self.fleets):
            fleet.time = float(times[b])
            fleet.wind = wind_cm[b]
        return times
