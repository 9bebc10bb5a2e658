"""The flight experiments of chapter 3 as functions that return trajectories.

Each function runs the 6-DOF model of ``dynamics.quadrotor`` under the layered controller of
``control.feedback_linearization`` and returns a ``FlightRecord`` plus figures of merit; the
figures live in ``eval/figures`` and the assertions in ``tests``.

* ``waypoint_hold_in_wind``: section 3.1.2, Fig. 3.4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from marl_sampling._validation import as_points
from marl_sampling.control.feedback_linearization import FeedbackLinearization, FLGains
from marl_sampling.dynamics.quadrotor import QuadrotorParams, hover_state, rk4_step, sample_wind
from marl_sampling.wind.base import WindField


@dataclass
class FlightRecord:
    """Trajectories of a few vehicles: t (T,) s, states (T, n, 12), forces (T, n, 4) N."""

    t: np.ndarray
    states: np.ndarray
    forces: np.ndarray
    labels: tuple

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
