"""The flight experiments of chapter 3 as functions that return trajectories.

Each function runs the 6-DOF model of ``marl_sampling.dynamics.quadrotor`` under the layered
controller of ``marl_sampling.control.feedback_linearization`` and returns a ``FlightRecord``
plus figures of merit; the figures live in ``eval/reproduce/figures`` and the assertions in
``tests``. Each is split into its reference (the path asked for), its simulation loop and its
merits, the parts named after it (``landing_reference``, ``_fly_landing``, ``landing_merits``, ...).

* ``waypoint_hold_in_wind``: section 3.1.2, Fig. 3.4.
* ``ship_landing``: section 3.1.3, Fig. 3.5.
* ``proximity_flight``: section 3.1.4, Fig. 3.6.
* ``downwash_avoidance``: section 3.3.2, Fig. 3.10 (the planar vehicle (3.51)-(3.52) with a
  ``SourceLocator``; the planner is passed in, since it lives in ``baselines.potential_field``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from marl_sampling._validation import as_array, as_points, non_negative, positive
from marl_sampling.control.feedback_linearization import FeedbackLinearization, FLGains
from marl_sampling.dynamics.quadrotor import QuadrotorParams, hover_state, rk4_step, sample_wind
from marl_sampling.estimation.source_locator import SourceLocator, probe_measurement
from marl_sampling.estimation.wind_estimator import (
    AirwakeEstimator,
    DownwashEstimator,
    pitot_measurement,
)
from marl_sampling.fleet import Fleet, FleetConfig
from marl_sampling.wind.airwake import ShipAirwake
from marl_sampling.wind.base import WindField
from marl_sampling.wind.downwash import JetDownwash, RotorDownwash
from marl_sampling.wind.turbulence import DrydenGusts


@dataclass
class FlightRecord:
    """Trajectories of a few vehicles: t (T,) s, states (T, n, 12), forces (T, n, 4) N.

    estimates : histories of the estimators an experiment runs, by name (see the experiment).
    """

    t: np.ndarray
    states: np.ndarray
    forces: np.ndarray
    labels: tuple
    estimates: dict = field(default_factory=dict)

    def error(self, target) -> np.ndarray:
        """Distance (T, n) m of each vehicle from ``target`` (3,) m."""
        return np.linalg.norm(self.states[:, :, :3] - np.asarray(target, float), axis=-1)


class CosineShearWind(WindField):
    """The wind of Fig. 3.4: u = 2, v = 2, w = -2 (1 - cos x) m/s (x in m).

    A Python-only field: the dynamics call it at every RK4 stage.
    """

    def __init__(self, u: float = 2.0, v: float = 2.0, amplitude: float = 2.0):
        self.u, self.v, self.amplitude = float(u), float(v), float(amplitude)

    def velocity(self, points, t: float = 0.0) -> np.ndarray:
        pts = as_points(points)
        out = np.empty_like(pts)
        out[:, 0] = self.u
        out[:, 1] = self.v
        out[:, 2] = -self.amplitude * (1.0 - np.cos(pts[:, 0]))
        return out


def settling_time(t, error, band) -> float:
    """First time after which ``error`` stays within ``band`` (``t[-1]`` if it never settles)."""
    outside = np.nonzero(error > band)[0]
    if len(outside) == 0:
        return float(t[0])
    return float(t[min(outside[-1] + 1, len(t) - 1)])


def waypoint_hold_in_wind(
    duration: float = 12.0,
    dt: float = 0.005,
    band: float = 0.005,
    params: QuadrotorParams | None = None,
    gains: FLGains | None = None,
):
    """Fig. 3.4: two vehicles hold the waypoint at the origin in the wind of ``CosineShearWind``.

    Both start at rest at the waypoint (0, 0, 0) m. The first controller accounts for the
    aerodynamic loads with the true wind at its hubs and centre of mass; the second uses the
    nominal model (no flapping, drag or thrust change). PID on both loops, control and RK4 at
    ``dt`` s. Returns (record, merits): merits holds, per vehicle, the overshoot (largest distance
    from the waypoint, m) and the settling time (s) into ``band`` m.
    """
    params = params or QuadrotorParams()
    wind = CosineShearWind()
    waypoint = np.zeros(3)
    controllers = (
        FeedbackLinearization(params, gains, aero=True),
        FeedbackLinearization(params, gains, aero=False),
    )
    steps = int(round(duration / dt))
    state = np.stack([hover_state(waypoint), hover_state(waypoint)])
    t = np.arange(steps + 1) * dt
    states = np.empty((steps + 1, 2, 12))
    forces = np.empty((steps + 1, 2, 4))
    states[0] = state
    for k in range(steps):
        known = sample_wind(state[:1], wind, t[k], params)
        f = np.empty((2, 4))
        f[0] = controllers[0].waypoint(state[0], waypoint, dt=dt, wind_estimate=known)[0]
        f[1] = controllers[1].waypoint(state[1], waypoint, dt=dt)[0]
        forces[k] = f
        state = rk4_step(state, f, wind, t[k], dt, params)
        states[k + 1] = state
    forces[-1] = forces[-2]
    record = FlightRecord(t, states, forces, ("aerodynamic model", "nominal model"))
    err = record.error(waypoint)
    merits = {}
    for j, key in enumerate(("aero", "nominal")):
        merits[f"{key}_overshoot_m"] = float(err[:, j].max())
        merits[f"{key}_settling_s"] = settling_time(t, err[:, j], band)
    return record, merits


# ----------------------------------------------------------------------------- helpers


def _min_jerk(p0, p1, duration: float, t: float):
    """Position and velocity (3,) of the minimum-jerk path from ``p0`` to ``p1`` in ``duration``
    s, at time ``t`` (held at the ends)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    s = min(max(t / duration, 0.0), 1.0)
    shape = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
    rate = 30.0 * s * s * (1.0 - s) ** 2 / duration
    return p0 + (p1 - p0) * shape, (p1 - p0) * rate


def _rng(seed) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)


# ----------------------------------------------------------------------------- 3.1.3, Fig. 3.5


def ship_surface(airwake: ShipAirwake, x) -> np.ndarray:
    """Height (m) of the ship's surface at ship-frame ``x`` (m): the deck (``origin``) for
    ``x >= 0``, the hangar roof (``step_height`` above it) for ``x < 0``."""
    x = np.asarray(x, dtype=np.float64)
    return airwake.origin[2] + np.where(x < 0.0, airwake.step_height, 0.0)


def ship_landing(
    start=(4.0, 0.0, 2.0),
    pad=(2.0, 0.0, 0.0),
    *,
    airwake: ShipAirwake | None = None,
    gust_sigma: float = 0.3,
    seed=0,
    approach_height: float = 1.0,
    approach_time: float = 5.0,
    hold_time: float = 1.0,
    descent_time: float = 5.0,
    gear_height: float = 0.05,
    timeout: float = 4.0,
    pitot_sigma: float = 0.1,
    estimator_sigma: float = 0.5,
    rate_hz: float = 20.0,
    dt: float = 0.005,
    tolerance: float = 0.15,
    params: QuadrotorParams | None = None,
    gains: FLGains | None = None,
):
    """Fig. 3.5: a landing on the deck behind a ship's hangar, in its air wake plus gusts.

    The vehicle flies from ``start`` (default (4, 0, 2) m, the text's) to the pad ``pad`` (default
    (2, 0, 0) m) in the wind ``airwake`` (default ``ShipAirwake()``: U_inf = 3 m/s, a 1 m step at
    x = 0, the deck z = 0 for x > 0) plus frozen Dryden gusts (``DrydenGusts(gust_sigma, seed)``,
    the 1-10 rad/s band of 3.1.3; ``gust_sigma`` 0.3 m/s, assumed). Reference (assumed: the text
    gives only the end points), minimum-jerk segments flown in waypoint mode with velocity feed
    forward: to ``approach_height`` (1 m) above the pad in ``approach_time`` (5 s), a hold of
    ``hold_time`` (1 s), a descent to the pad in ``descent_time`` (5 s). Touchdown is the first
    instant the centre of mass is within ``gear_height`` (0.05 m, the skids' height, assumed) of
    the deck; the run ends there, or ``timeout`` s after the descent.

    Estimation: an ``AirwakeEstimator`` (prevailing speed, vortex p and s, default grids, the
    ship geometry known) assimilates pitot readings (``pitot_sigma`` 0.1 m/s noise, as Fig. 2.3)
    at ``rate_hz`` (20 Hz) with the likelihood's ``estimator_sigma`` (0.5 m/s: the gusts are not
    in its model, so the likelihood is widened to cover them; assumed), and the controller
    (aerodynamic model) uses the MAP wake at its hubs and centre of mass. RK4 and control at
    ``dt`` (5 ms).

    Returns (record, merits). ``record.estimates``: ``t`` (U,) s, ``speed_marginal`` (U, S),
    ``speeds`` (S,) m/s, ``map`` (U, 3) MAP (speed, p, s) after each update. merits:
    ``landing_error_m`` (distance from the touchdown point, the centre of mass less
    ``gear_height``, to the pad), ``landed`` (touched down within ``tolerance``, 0.15 m),
    ``touchdown_time_s``, ``touchdown_speed_m_s`` (vertical), ``min_clearance_m`` (smallest
    height of the centre of mass above the ship's surface below it, over the run),
    ``speed_estimate_m_s`` (final MAP) and ``true_speed_m_s``.
    """
    airwake = ShipAirwake() if airwake is None else airwake
    if not isinstance(airwake, ShipAirwake):
        raise ValueError(f"airwake must be a ShipAirwake, got {type(airwake).__name__}")
    for name, v in (("approach_time", approach_time), ("descent_time", descent_time),
                    ("gear_height", gear_height), ("rate_hz", rate_hz), ("dt", dt),
                    ("estimator_sigma", estimator_sigma), ("tolerance", tolerance)):  # fmt: skip
        positive(v, name)
    non_negative(hold_time, "hold_time")
    non_negative(timeout, "timeout")
    non_negative(pitot_sigma, "pitot_sigma")
    start = as_array(start, "start", (3,))
    pad = as_array(pad, "pad", (3,))
    params = params or QuadrotorParams()
    rng = _rng(seed)
    gust_seed = int(rng.integers(0, 2**63 - 1)) if isinstance(seed, np.random.Generator) else seed
    wind = airwake + DrydenGusts(sigma=gust_sigma, seed=gust_seed)
    est = AirwakeEstimator(template=airwake, sigma=estimator_sigma)
    reference, end = landing_reference(
        start, pad, approach_height, approach_time, hold_time, descent_time
    )
    record, touchdown = _fly_landing(
        start, reference, end + timeout, airwake, wind, est, rng, pitot_sigma, rate_hz, dt,
        gear_height, params, gains,
    )  # fmt: skip
    return record, landing_merits(record, airwake, pad, touchdown, gear_height, tolerance)


def landing_reference(start, pad, approach_height, approach_time, hold_time, descent_time):
    """The reference of ``ship_landing``: ``(reference, end)``, ``reference(t)`` the position and
    velocity (3,) of minimum-jerk segments (to ``approach_height`` m above ``pad`` in
    ``approach_time`` s, a hold of ``hold_time`` s, a descent to the pad in ``descent_time`` s),
    ``end`` (s) the end of the descent."""
    above = pad + (0.0, 0.0, approach_height)
    t1 = approach_time
    t2 = t1 + hold_time
    t3 = t2 + descent_time

    def reference(t):
        if t < t1:
            return _min_jerk(start, above, approach_time, t)
        if t < t2:
            return above, np.zeros(3)
        return _min_jerk(above, pad, descent_time, t - t2)

    return reference, t3


def _fly_landing(start, reference, until, airwake, wind, est, rng, pitot_sigma, rate_hz, dt,
                 gear_height, params, gains):  # fmt: skip
    """The simulation loop of ``ship_landing``: from rest at ``start``, RK4 and control at
    ``dt`` until touchdown or ``until`` s, pitot readings assimilated by ``est`` at ``rate_hz``;
    ``(record, touchdown)``, ``touchdown`` the record's row of touchdown (None if the run timed
    out)."""
    ctrl = FeedbackLinearization(params, gains, aero=True)
    steps = int(math.ceil(until / dt))
    every = max(1, int(round(1.0 / (rate_hz * dt))))
    state = hover_state(start)[None]
    ts, xs, fs = [0.0], [state[0].copy()], []
    est_t, est_m, est_map = [0.0], [est.marginal(0)], [est.parameters("map")]
    touchdown = None
    for k in range(steps):
        t = k * dt
        if k % every == 0 and k > 0:
            x = state[0]
            z = pitot_measurement(wind.velocity(x[None, :3], t), x[3:6], x[6:9], pitot_sigma, rng)
            est.update(x[:3], x[3:6], x[6:9], z)
            est_t.append(t)
            est_m.append(est.marginal(0))
            est_map.append(est.parameters("map"))
        pos, vel = reference(t)
        known = sample_wind(state, est.wind_field("map"), t, params)
        f = ctrl.waypoint(state, pos, dt=dt, wind_estimate=known, velocity=vel)
        fs.append(f[0])
        state = rk4_step(state, f, wind, t, dt, params)
        ts.append(t + dt)
        xs.append(state[0].copy())
        x_ship, _ = airwake.ship_frame(state[:, :3])
        if state[0, 2] - ship_surface(airwake, x_ship)[0] <= gear_height:
            touchdown = len(ts) - 1
            break
    fs.append(fs[-1])
    record = FlightRecord(
        np.array(ts),
        np.array(xs)[:, None, :],
        np.array(fs)[:, None, :],
        ("airwake estimate",),
        {
            "t": np.array(est_t),
            "speeds": np.array(est.axes[0]),
            "speed_marginal": np.array(est_m),
            "map": np.array(est_map),
        },
    )
    return record, touchdown


def landing_merits(record, airwake, pad, touchdown, gear_height, tolerance) -> dict:
    """The merits of ``ship_landing`` (its docstring lists them) from its record."""
    states = record.states
    x_ship, _ = airwake.ship_frame(states[:, 0, :3])
    clearance = states[:, 0, 2] - ship_surface(airwake, x_ship)
    end = states[-1, 0]
    error = float(np.linalg.norm(end[:3] - (0.0, 0.0, gear_height) - pad))
    return {
        "landing_error_m": error,
        "landed": bool(touchdown is not None and error <= tolerance),
        "tolerance_m": float(tolerance),
        "touchdown_time_s": float(record.t[-1]) if touchdown is not None else math.inf,
        "touchdown_speed_m_s": float(-end[5]),
        "min_clearance_m": float(clearance.min()),
        "speed_estimate_m_s": float(record.estimates["map"][-1][0]),
        "true_speed_m_s": float(airwake.speed),
    }


# ----------------------------------------------------------------------------- 3.1.4, Fig. 3.6


def induced_velocities(params: QuadrotorParams, forces) -> np.ndarray:
    """Momentum-theory induced velocity of each rotor at force F, v_h sqrt(F / F_hover) (m/s),
    the fleet's rule for the wake it sheds."""
    f = np.maximum(np.asarray(forces, dtype=np.float64), 0.0)
    return params.hover_induced_velocity * np.sqrt(f / params.hover_force)


def rotor_wake(params: QuadrotorParams, state, forces, owner: int = -1, k: float = 1.0,
               h: float = 0.127) -> RotorDownwash:  # fmt: skip
    """The streamtube downwash (2.22)-(2.23) of a vehicle in ``state`` (12,) with rotor forces
    ``forces`` (4,) N: ``RotorDownwash.quadrotor`` at its hubs, induced velocities by
    ``induced_velocities``."""
    return RotorDownwash.quadrotor(
        state[:3],
        state[6:9],
        arm_length=params.arm_length,
        rotor_offset=params.rotor_offset,
        induced_velocity=induced_velocities(params, forces),
        owner=owner,
        rotor_radius=params.rotor_radius,
        k=k,
        h=h,
    )


def proximity_flight(
    duration: float = 12.0,
    *,
    hover=(0.0, 0.0, 1.0),
    start=(-2.5, 0.0, 0.0),
    goal=(0.0, 0.0, 0.0),
    gust_sigma: float = 0.2,
    seed=0,
    pitot_sigma: float = 0.1,
    estimator_sigma: float = 0.3,
    rate_hz: float = 50.0,
    dt: float = 0.005,
    params: QuadrotorParams | None = None,
    gains: FLGains | None = None,
):
    """Fig. 3.6: a quadrotor flies under a hovering one, estimating and compensating its wake.

    Vehicle 0 hovers at ``hover`` (0, 0, 1) m (waypoint mode, aerodynamic model, true wind);
    vehicles 1 and 2 fly from ``start`` ((-2.5, 0, 0) m, assumed: about 3 s out, as the text's
    flat first seconds suggest) to ``goal``, the origin, 1 m beneath it. Vehicle 1 runs a
    ``DownwashEstimator`` (induced velocity and k, default grids; vehicle 0's position and
    attitude known) on pitot readings at its centre (``pitot_sigma`` 0.1 m/s, ``rate_hz`` 50 Hz,
    likelihood ``estimator_sigma`` 0.3 m/s to cover the gusts) and its controller uses the MAP
    wake at its hubs and centre; vehicle 2, the text's virtual one, uses the nominal model (no
    flapping, drag or thrust change) and no estimate. Vehicle 0's wake acts on both lower
    vehicles (``rotor_wake``, rebuilt every step from its state and rotor forces: the induced
    velocity v_h sqrt(F / F_hover) of the fleet); they shed none (the third is virtual). Dryden
    gusts (``gust_sigma`` 0.2 m/s, assumed) on all three. RK4 and control at ``dt``.

    Vehicle: ``QuadrotorParams(force_max=12.0)`` by default (thrust-to-weight 2.97). With the
    default 9 N limit no controller can hold station under a hovering Pelican in this model:
    1 m below it the far wake moves at 2 v_h = 11.3 m/s, each rotor's thrust per unit force drops
    to v_h / (v_i + V_c) = 0.415, and hover would need 9.75 N per rotor.

    Returns (record, merits). ``record.estimates``: ``t`` (U,) s, ``induced_velocities`` (V,),
    ``vi_marginal`` (U, V), ``k_values``, ``k_marginal`` (U, K), ``map`` (U, 3). merits, for
    ``compensated`` and ``nominal``: ``*_drop_m`` (largest fall below the goal's altitude after
    passing x = -0.5 m), ``*_final_error_m`` (distance from the goal at the end), and
    ``vi_estimate_m_s``, ``vi_true_m_s`` (vehicle 0's mean rotor induced velocity at the end).
    """
    params = params or QuadrotorParams(force_max=12.0)
    positive(duration, "duration")
    positive(dt, "dt")
    positive(rate_hz, "rate_hz")
    hover = as_array(hover, "hover", (3,))
    start = as_array(start, "start", (3,))
    goal = as_array(goal, "goal", (3,))
    rng = _rng(seed)
    gust_seed = int(rng.integers(0, 2**63 - 1)) if isinstance(seed, np.random.Generator) else seed
    gusts = DrydenGusts(sigma=gust_sigma, seed=gust_seed)
    est = DownwashEstimator(
        hover,
        sigma=estimator_sigma,
        arm_length=params.arm_length,
        rotor_offset=params.rotor_offset,
        rotor_radius=params.rotor_radius,
    )
    record, forces = _fly_proximity(
        hover, start, goal, duration, gusts, est, rng, pitot_sigma, rate_hz, dt, params, gains
    )
    return record, proximity_merits(record, goal, induced_velocities(params, forces[0]))


def _fly_proximity(hover, start, goal, duration, gusts, est, rng, pitot_sigma, rate_hz, dt,
                   params, gains):  # fmt: skip
    """The simulation loop of ``proximity_flight`` (references: the fixed waypoints ``hover`` and
    ``goal``): ``(record, forces)``, the last rotor forces (3, 4) N."""
    ctrls = (
        FeedbackLinearization(params, gains, aero=True),
        FeedbackLinearization(params, gains, aero=True),
        FeedbackLinearization(params, gains, aero=False),
    )
    state = np.stack([hover_state(hover), hover_state(start), hover_state(start)])
    forces = np.full((3, 4), params.hover_force)
    steps = int(round(duration / dt))
    every = max(1, int(round(1.0 / (rate_hz * dt))))
    t = np.arange(steps + 1) * dt
    states = np.empty((steps + 1, 3, 12))
    rec_f = np.empty((steps + 1, 3, 4))
    states[0] = state
    est_t, vi_m, k_m, est_map = [0.0], [est.marginal(0)], [est.marginal(1)], [est.parameters()]
    for n in range(steps):
        wind = gusts + rotor_wake(params, state[0], forces[0], owner=0)
        true = sample_wind(state, wind, t[n], params)
        if n % every == 0 and n > 0:
            x = state[1]
            z = pitot_measurement(true[1, 4], x[3:6], x[6:9], pitot_sigma, rng)
            est.update(x[:3], x[3:6], x[6:9], z, source_position=state[0, :3],
                       source_attitude=state[0, 6:9])  # fmt: skip
            est_t.append(t[n])
            vi_m.append(est.marginal(0))
            k_m.append(est.marginal(1))
            est_map.append(est.parameters())
        known = sample_wind(state[1:2], est.wind_field("map"), t[n], params)
        forces[0] = ctrls[0].waypoint(state[0:1], hover, dt=dt, wind_estimate=true[0:1])[0]
        forces[1] = ctrls[1].waypoint(state[1:2], goal, dt=dt, wind_estimate=known)[0]
        forces[2] = ctrls[2].waypoint(state[2:3], goal, dt=dt)[0]
        rec_f[n] = forces
        state = rk4_step(state, forces, wind, t[n], dt, params)
        states[n + 1] = state
    rec_f[-1] = rec_f[-2]
    record = FlightRecord(
        t,
        states,
        rec_f,
        ("hovering", "compensated (estimated wake)", "nominal model"),
        {
            "t": np.array(est_t),
            "induced_velocities": np.array(est.axes[0]),
            "vi_marginal": np.array(vi_m),
            "k_values": np.array(est.axes[1]),
            "k_marginal": np.array(k_m),
            "map": np.array(est_map),
        },
    )
    return record, forces


def proximity_merits(record, goal, source_induced) -> dict:
    """The merits of ``proximity_flight`` (its docstring lists them); ``source_induced`` (4,)
    m/s, the hovering vehicle's rotor induced velocities at the end."""
    states = record.states
    merits = {}
    for j, key in ((1, "compensated"), (2, "nominal")):
        under = states[:, j, 0] > -0.5
        drop = goal[2] - states[under, j, 2].min() if under.any() else 0.0
        merits[f"{key}_drop_m"] = float(drop)
        merits[f"{key}_final_error_m"] = float(np.linalg.norm(states[-1, j, :3] - goal))
    merits["vi_estimate_m_s"] = float(record.estimates["map"][-1][0])
    merits["vi_true_m_s"] = float(source_induced.mean())
    return merits


# ----------------------------------------------------------------------------- 3.3.2, Fig. 3.10

#: Starts of ``downwash_avoidance`` (m): every straight line from them to the goal (2, 0) crosses
#: the significant downwash of a source at the origin (assumed; 3.3.3 flew five starts).
AVOIDANCE_STARTS = ((-2.0, -0.4), (-2.0, -0.15), (-2.0, 0.15), (-2.0, 0.4), (-1.8, 0.7))


def straight_line(position, goal, locator, altitude, v_max: float = 0.5) -> np.ndarray:
    """The nominal planner: straight to the goal at ``v_max`` m/s, slowing within 0.1 m."""
    d = np.asarray(goal, float) - np.asarray(position, float)
    dist = float(np.hypot(*d))
    return d / max(dist, 1e-12) * v_max * min(1.0, dist / 0.1)


def downwash_avoidance(
    planner=None,
    starts=AVOIDANCE_STARTS,
    goal=(2.0, 0.0),
    *,
    source=(0.0, 0.0),
    source_altitude: float = 2.5,
    altitude: float = 1.5,
    jet: JetDownwash | None = None,
    probe_offsets=((0.25, 0.0, 0.0), (-0.25, 0.0, 0.0), (0.0, 0.25, 0.0), (0.0, -0.25, 0.0)),
    sigma: float = 0.1,
    grid=None,
    process_noise: float = 0.005,
    v_max: float = 0.5,
    dt: float = 0.05,
    duration: float = 30.0,
    significant: float = 0.5,
    goal_radius: float = 0.1,
    seed=0,
    snapshots=(0.0, 4.0, 8.0, 30.0),
):
    """Fig. 3.10: an instrumented vehicle at ``altitude`` (1.5 m) flies to ``goal`` ((2, 0) m) past
    a rotorcraft hovering at ``source`` ((0, 0) m, 3.3.3's) and ``source_altitude`` (2.5 m).

    The vehicle is the planar integrator (3.51)-(3.52) (a kinematic ``Fleet``, speed saturated at
    ``v_max`` 0.5 m/s, assumed) stepped at ``dt`` (0.05 s, 20 Hz). Its downwash is the jet (3.49)
    ``jet`` (default ``JetDownwash()`` at the source: 2 m/s on the axis 1 m below, half width
    0.3 m), read by vertical probes at ``probe_offsets`` (four, 0.25 m out on the body axes,
    assumed) with noise ``sigma`` (0.1 m/s) and assimilated by a ``SourceLocator`` on ``grid``
    (default 61 points over [-3, 3] m on both axes: 0.1 m, a third of the jet's half
    width) with the same jet and sigma, after a
    ``process_noise`` predict (5 mm per step, 3.3.3's collapse guard). ``planner(position (2,),
    goal (2,), locator, altitude) -> (2,)`` m/s gives the command, e.g.
    ``baselines.potential_field.potential_field_velocity``; default ``straight_line`` (the
    dashed nominal path of Fig. 3.11). One run per start in ``starts``, each ``duration`` s.

    Significant downwash: where the true jet at the vehicle's altitude exceeds ``significant``
    (0.5 m/s: a disc of radius 0.43 m about the source with the defaults; the text's "dashed
    circle" is given no value). Returns (record, merits). ``record.estimates``: ``map`` (T, n, 2)
    the MAP source estimate, ``posteriors`` {time: (n, nx, ny)} at ``snapshots`` s, ``grid``,
    ``significant_radius_m``. merits per run ``r``: ``run{r}_min_distance_m`` (closest approach to
    the source), ``run{r}_entered`` (entered the significant region), ``run{r}_reached``
    (within ``goal_radius`` of the goal at the end), ``run{r}_arrival_s``, ``run{r}_map_error_m``
    (final MAP error), and ``straight_line_crosses`` (every start's straight path crosses the
    region).
    """
    planner = straight_line if planner is None else planner
    starts = as_array(starts, "starts", (-1, 2))
    goal = as_array(goal, "goal", (2,))
    source_xy = as_array(source, "source", (2,))
    positive(duration, "duration")
    positive(significant, "significant")
    positive(goal_radius, "goal_radius")
    base = JetDownwash() if jet is None else jet
    src = (*source_xy, float(source_altitude))
    truth = JetDownwash(source=src, W0=base.W0, C=base.C, rho=base.rho, mu=base.mu)
    grid = np.linspace(-3.0, 3.0, 61) if grid is None else grid
    rng = _rng(seed)
    locators = [
        SourceLocator(grid, grid, source_altitude, probe_offsets, sigma, base, process_noise)
        for _ in range(len(starts))
    ]
    record = _fly_avoidance(
        planner, starts, goal, truth, locators, altitude, sigma, v_max, dt, duration, snapshots,
        rng,
    )  # fmt: skip
    radius = significant_radius(truth, source_xy, source_altitude, altitude, significant)
    record.estimates["grid"] = np.asarray(grid, float)
    record.estimates["significant_radius_m"] = radius
    return record, avoidance_merits(record, starts, goal, source_xy, radius, goal_radius)


def _fly_avoidance(planner, starts, goal, truth, locators, altitude, sigma, v_max, dt, duration,
                   snapshots, rng):  # fmt: skip
    """The simulation loop of ``downwash_avoidance``: the kinematic fleet flies the ``planner``'s
    commands (the reference) for ``duration`` s, each vehicle's ``locators`` entry assimilating
    its probes; the record holds ``map`` and ``posteriors`` (at ``snapshots`` s)."""
    n = len(starts)
    fleet = Fleet(FleetConfig(n_vehicles=n, max_speed=v_max, altitude=altitude))
    fleet.reset(starts)
    steps = int(round(duration / dt))
    t = np.arange(steps + 1) * dt
    states = np.empty((steps + 1, n, 12))
    maps = np.empty((steps + 1, n, 2))
    states[0] = fleet.state
    maps[0] = [loc.estimate() for loc in locators]
    shots = {}
    want = sorted(float(s) for s in snapshots)
    for k in range(steps + 1):
        if want and t[k] >= want[0] - 1e-9:
            shots[want.pop(0)] = np.array([loc.posterior() for loc in locators])
        if k == steps:
            break
        cmd = np.empty((n, 2))
        for i, loc in enumerate(locators):
            pos = fleet.state[i, :3]
            probes = loc.probe_positions(pos)
            loc.predict()
            loc.update(probes, probe_measurement(truth, probes, sigma, rng))
            cmd[i] = planner(pos[:2].copy(), goal.copy(), loc, altitude)
        fleet.advance(cmd, dt)
        states[k + 1] = fleet.state
        maps[k + 1] = [loc.estimate() for loc in locators]
    return FlightRecord(
        t,
        states,
        np.full((steps + 1, n, 4), fleet.config.quadrotor.hover_force),
        tuple(f"start ({x:g}, {y:g})" for x, y in starts),
        {"map": maps, "posteriors": shots},
    )


def significant_radius(truth, source_xy, source_altitude, altitude, significant) -> float:
    """Radius (m) of the region where the jet ``truth`` at ``altitude`` exceeds ``significant``
    m/s downward (0 if it nowhere does): the Gaussian profile of (3.49) solved for |w|."""
    probe = truth.velocity([[source_xy[0], source_xy[1], altitude]])[0, 2]
    if not -probe > significant:
        return 0.0
    depth = max(source_altitude - altitude, truth.C)
    ell2 = 4.0 * depth * truth.nu_eff / truth.W0
    return math.sqrt(ell2 * math.log(-probe / significant))


def avoidance_merits(record, starts, goal, source_xy, radius, goal_radius) -> dict:
    """The merits of ``downwash_avoidance`` (its docstring lists them) from its record."""
    t, states, maps = record.t, record.states, record.estimates["map"]
    rel = states[:, :, :2] - source_xy
    dist = np.hypot(rel[..., 0], rel[..., 1])
    merits = {"significant_radius_m": radius}
    crosses = []
    for r in range(len(starts)):
        to_goal = np.hypot(*(states[:, r, :2] - goal).T)
        arrived = np.nonzero(to_goal <= goal_radius)[0]
        merits[f"run{r}_min_distance_m"] = float(dist[:, r].min())
        merits[f"run{r}_entered"] = bool(dist[:, r].min() < radius)
        merits[f"run{r}_reached"] = bool(to_goal[-1] <= goal_radius)
        merits[f"run{r}_arrival_s"] = float(t[arrived[0]]) if len(arrived) else math.inf
        merits[f"run{r}_map_error_m"] = float(np.hypot(*(maps[-1, r] - source_xy)))
        crosses.append(_segment_distance(source_xy, starts[r], goal) < radius)
    merits["straight_line_crosses"] = bool(all(crosses))
    return merits


def _segment_distance(point, a, b) -> float:
    """Distance (m) from ``point`` to the segment from ``a`` to ``b`` (all (2,))."""
    ab = b - a
    s = np.clip(np.dot(point - a, ab) / max(np.dot(ab, ab), 1e-300), 0.0, 1.0)
    return float(np.hypot(*(a + s * ab - point)))
