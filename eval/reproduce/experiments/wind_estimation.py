"""The experiment of Fig. 2.3: one quadrotor estimates a uniform wind from its pitot readings.

``fig2_3_experiment`` flies the 6-DOF model (3.1)-(3.16) under the layered controller of 3.1.2
on a slow circle (``circle_reference``), assimilates pitot readings with the
``UniformWindEstimator`` of ``marl_sampling.estimation.wind_estimator`` ((2.26)-(2.27)) and
returns a ``WindEstimationRecord``; the figure is ``eval/reproduce/figures/estimation.py``'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from marl_sampling._validation import finite_scalar, non_negative, positive
from marl_sampling.control.feedback_linearization import FeedbackLinearization
from marl_sampling.dynamics.quadrotor import QuadrotorParams, hover_state, rk4_step
from marl_sampling.estimation.wind_estimator import UniformWindEstimator, pitot_measurement
from marl_sampling.wind.uniform import UniformWind


@dataclass
class WindEstimationRecord:
    """A run of ``fig2_3_experiment``: the prior, then the marginals after each update.

    t (T,) s, 0 (the prior) then the measurement times; speeds (S,) m/s and directions (D,) rad,
    the grid; speed_marginal (T, S) and direction_marginal (T, D); map (T, 2) the MAP (speed,
    direction); states (T, 12) the vehicle's state at each row; truth (2,).
    """

    t: np.ndarray
    speeds: np.ndarray
    directions: np.ndarray
    speed_marginal: np.ndarray
    direction_marginal: np.ndarray
    map: np.ndarray
    states: np.ndarray
    truth: np.ndarray

    def errors(self) -> np.ndarray:
        """(T, 2): |MAP speed - truth| (m/s) and the wrapped direction error (rad)."""
        ds = np.abs(self.map[:, 0] - self.truth[0])
        dd = np.abs((self.map[:, 1] - self.truth[1] + math.pi) % (2.0 * math.pi) - math.pi)
        return np.column_stack((ds, dd))

    def converged_time(self, speed_tol: float = 0.05, direction_tol: float = 0.05) -> float:
        """First time after which the MAP stays within the tolerances (``inf`` if never)."""
        e = self.errors()
        bad = np.nonzero((e[:, 0] > speed_tol) | (e[:, 1] > direction_tol))[0]
        if len(bad) == 0:
            return float(self.t[0])
        if bad[-1] == len(self.t) - 1:
            return math.inf
        return float(self.t[bad[-1] + 1])


def fig2_3_experiment(
    seconds: float = 20.0,
    rng: np.random.Generator | None = None,
    *,
    speed: float = 1.0,
    direction: float = math.pi / 2,
    sigma: float = 0.1,
    rate_hz: float = 20.0,
    dt: float = 0.005,
    radius: float = 0.5,
    period: float = 20.0,
    yaw_amplitude: float = 0.5,
    estimator: UniformWindEstimator | None = None,
) -> WindEstimationRecord:
    """Fig. 2.3: one quadrotor estimates a uniform wind of ``speed`` m/s towards ``direction``.

    The 6-DOF model (3.1)-(3.16) flies under the layered controller of 3.1.2, which is given the
    current MAP wind as its estimate (the use the text makes of it). The vehicle flies a slow
    horizontal circle of ``radius`` m (default 0.5) at 1 m altitude, one lap per ``period`` s
    (default 20: 0.16 m/s), while its yaw swings by ``yaw_amplitude`` rad (default 0.5) with
    period ``period / 2``. A uniform wind is observable from one reading even at rest (the reading
    gives ``w = R v_rel + v``); the motion and the yaw make the ground velocity and the body axes
    change, so the run exercises the bookkeeping of (2.26) rather than a fixed reading. Pitot
    readings with noise ``sigma`` m/s (default 0.1, as the text) at ``rate_hz`` (default 20 Hz),
    the ground velocity exact; the dynamics and control step at ``dt`` s (default 0.005).

    rng : ``numpy.random.Generator`` for the pitot noise; default ``None``:
    ``numpy.random.default_rng(0)``. estimator : default ``UniformWindEstimator(sigma=sigma)``.
    Returns a ``WindEstimationRecord`` (the prior at t = 0, then the marginals after each
    update).
    """
    seconds = positive(seconds, "seconds")
    rate_hz = positive(rate_hz, "rate_hz")
    dt = positive(dt, "dt")
    radius = non_negative(radius, "radius")
    period = positive(period, "period")
    yaw_amplitude = finite_scalar(yaw_amplitude, "yaw_amplitude")
    rng = np.random.default_rng(0) if rng is None else rng
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    est = UniformWindEstimator(sigma=sigma) if estimator is None else estimator
    if not isinstance(est, UniformWindEstimator):
        raise ValueError(f"estimator must be a UniformWindEstimator, got {type(est).__name__}")
    wind = UniformWind(speed=speed, heading=direction)
    params = QuadrotorParams()
    ctrl = FeedbackLinearization(params, aero=True)
    reference = circle_reference(radius, period, yaw_amplitude)
    return _fly_estimating(reference, seconds, rate_hz, dt, wind, est, sigma, rng, params, ctrl,
                           truth=(speed, direction))  # fmt: skip


def circle_reference(radius: float, period: float, yaw_amplitude: float):
    """The reference of ``fig2_3_experiment``: ``reference(t)``, the position, velocity (3,) and
    yaw of a horizontal circle of ``radius`` m at 1 m altitude, one lap per ``period`` s, the
    yaw swinging by ``yaw_amplitude`` rad with period ``period / 2``."""
    omega = 2.0 * math.pi / period

    def reference(t):
        pos = (radius * math.cos(omega * t), radius * math.sin(omega * t), 1.0)
        vel = (-radius * omega * math.sin(omega * t), radius * omega * math.cos(omega * t), 0.0)
        return pos, vel, yaw_amplitude * math.sin(2.0 * omega * t)

    return reference


def _fly_estimating(reference, seconds, rate_hz, dt, wind, est, sigma, rng, params, ctrl, truth):
    """The simulation loop of ``fig2_3_experiment``: the controller flies ``reference`` with the
    current MAP wind as its estimate; a pitot reading every ``1 / rate_hz`` s updates ``est``.
    Returns the ``WindEstimationRecord``."""
    steps = int(round(seconds / dt))
    every = max(1, int(round(1.0 / (rate_hz * dt))))
    state = hover_state(reference(0.0)[0])[None]
    rec_t, rec_s, rec_d, rec_map, rec_x = [], [], [], [], []
    for k in range(steps + 1):
        t = k * dt
        if k % every == 0:
            x = state[0]
            if k > 0:  # row 0 is the prior
                w_true = wind.velocity(x[None, :3])
                z = pitot_measurement(w_true, x[3:6], x[6:9], sigma, rng)
                est.update(x[:3], x[3:6], x[6:9], z)
            rec_t.append(t)
            rec_s.append(est.marginal(0))
            rec_d.append(est.marginal(1))
            rec_map.append(est.parameters("map"))
            rec_x.append(x.copy())
        if k == steps:
            break
        pos, vel, yaw = reference(t)
        w_est = est.wind_field("map").vector
        forces = ctrl.waypoint(state, pos, yaw, dt=dt, wind_estimate=w_est, velocity=vel)
        state = rk4_step(state, forces, wind, t, dt, params)
    return WindEstimationRecord(
        t=np.array(rec_t),
        speeds=np.array(est.axes[0]),
        directions=np.array(est.axes[1]),
        speed_marginal=np.array(rec_s),
        direction_marginal=np.array(rec_d),
        map=np.array(rec_map),
        states=np.array(rec_x),
        truth=np.array(truth),
    )
