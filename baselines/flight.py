"""Analytic flight controllers for ``quadrotor_wind_v0`` (single agent, a ``gymnasium.Env``).

Unlike the multi-agent baselines, these take the env's plain observation array (22,) and return
its action array (4,) float32: ``action = policy.act(obs)``. Each reconstructs the vehicle's
state from the observation (``decode_observation``) and reads only the env's published
configuration (``env.cfg``), except where marked privileged.

| name                  | action   | dissertation           | wind the controller uses  | priv. |
|-----------------------|----------|------------------------|---------------------------|-------|
| ``fl_nominal``        | rotor    | 3.1.2, Fig. 3.4 dashed | none: the nominal model   | no    |
|                       |          |                        | (no flapping, drag, thrust|       |
|                       |          |                        | change)                   |       |
| ``fl_true_wind``      | rotor    | 3.1.2, Fig. 3.4 solid  | the true wind at the hubs | yes   |
|                       |          |                        | and centre of mass        |       |
| ``fl_estimated_wind`` | rotor    | 3.1.3, 3.1.4,          | MAP of a grid Bayes       | no    |
|                       |          | (2.26)-(2.27)          | estimator fed the pitot   |       |
| ``attitude_pid``      | attitude | -                      | none (PID on position)    | no    |

The layered controller is ``control.feedback_linearization.FeedbackLinearization`` (waypoint
mode, holding the heading of the episode's first observation), run once per env step
(``env.cfg.dt``) with the gains ``FLIGHT_GAINS``; its rotor forces become the normalised
rotor action. The estimator of ``fl_estimated_wind`` follows the task: a
``UniformWindEstimator`` (hover, waypoint: the mean wind; the gusts average out), an
``AirwakeEstimator`` (ship landing: the free-stream speed and the vortex location of the known
ship geometry) or a ``DownwashEstimator`` (proximity: the other vehicle's induced velocity and
``k``; the env publishes that vehicle's place, ``proximity_separation`` above the target). It is
updated with every observation's position, velocity, attitude and pitot reading.

Ship landing: every policy flies to ``approach_height`` (1 m) above the pad, descends once within
``capture`` (0.1 m) of it horizontally, and climbs back to the approach height if it drifts more
than ``landing_tolerance`` from it; the other tasks fly straight to the target.
"""

from __future__ import annotations

import math

import numpy as np

from baselines.base import Policy
from marl_sampling.control.feedback_linearization import FeedbackLinearization, FLGains
from marl_sampling.dynamics.quadrotor import sample_wind
from marl_sampling.envs.quadrotor_wind import QuadrotorWindConfig, decode_observation
from marl_sampling.estimation.wind_estimator import (
    AirwakeEstimator,
    DownwashEstimator,
    UniformWindEstimator,
)
from marl_sampling.wind.airwake import ShipAirwake

# The layered controller's gains for the 50 Hz env step: the FLGains defaults (attitude w_n =
# 15 rad/s, yaw w_n = 5 rad/s, tilt 0.6 rad) are tuned for 200 Hz; run once per 0.02 s they
# saturate the rotors on a 2-3 m step (the yaw row needs large differential forces, c_m being
# small) and lose the attitude. Attitude w_n = 10 rad/s, yaw w_n = 2 rad/s (zeta = 0.8) and a
# 0.35 rad tilt limit fly every task; the outer loops keep their defaults.
FLIGHT_GAINS = FLGains(attitude_kp=100.0, attitude_kd=16.0, yaw_kp=4.0, yaw_kd=3.2, max_tilt=0.35)


class _FlightPolicy(Policy):
    """Common part: checks the env, decodes observations, plans the landing approach."""

    envs = ("quadrotor_wind_v0",)
    action_mode = "rotor"

    def __init__(self, env, approach_height: float = 1.0, capture: float = 0.1):
        super().__init__(env)
        cfg = getattr(env, "cfg", None)
        if not isinstance(cfg, QuadrotorWindConfig):
            raise ValueError(f"{type(self).__name__} needs a quadrotor_wind_v0 env, got {env!r}")
        if cfg.action_mode != self.action_mode:
            raise ValueError(
                f"{type(self).__name__} needs action_mode={self.action_mode!r}, got "
                f"{cfg.action_mode!r}"
            )
        self.cfg = cfg
        self.params = cfg.quadrotor
        self.approach_height = float(approach_height)
        self.capture = float(capture)
        self._descending = False
        self._yaw = None

    def reset(self, seed=None) -> None:
        super().reset(seed)
        self._descending = False
        self._yaw = None

    def _heading(self, d) -> float:
        """The heading to hold (rad): the one of the episode's first observation."""
        if self._yaw is None:
            self._yaw = float(d["attitude"][2])
        return self._yaw

    def _goal(self, d) -> np.ndarray:
        """The waypoint (3,) m to fly to now (the landing approach for ``ship_landing``)."""
        target = d["target"]
        if self.cfg.task != "ship_landing":
            return target
        off = math.hypot(*(d["position"][:2] - target[:2]))
        if off <= self.capture:
            self._descending = True
        elif off > self.cfg.landing_tolerance:
            self._descending = False
        if self._descending:
            return target
        return target + np.array([0.0, 0.0, self.approach_height])

    def _action_from_forces(self, forces) -> np.ndarray:
        p = self.params
        a = 2.0 * (np.asarray(forces)[0] - p.force_min) / (p.force_max - p.force_min) - 1.0
        return np.clip(a, -1.0, 1.0).astype(np.float32)


class _FLPolicy(_FlightPolicy):
    """The layered feedback-linearization controller of 3.1.2 on the rotor action mode."""

    aero = True

    def __init__(self, env, gains: FLGains | None = None, **kwargs):
        super().__init__(env, **kwargs)
        gains = FLIGHT_GAINS if gains is None else gains
        self.controller = FeedbackLinearization(self.params, gains, aero=self.aero)

    def reset(self, seed=None) -> None:
        super().reset(seed)
        self.controller.reset(1)

    def _wind_estimate(self, d, state):
        return None

    def act(self, obs) -> np.ndarray:
        d = decode_observation(obs, self.cfg)
        state = np.concatenate([d["position"], d["velocity"], d["attitude"], d["body_rates"]])
        wind = self._wind_estimate(d, state[None])
        forces = self.controller.waypoint(
            state[None], self._goal(d), self._heading(d), dt=self.cfg.dt, wind_estimate=wind
        )
        return self._action_from_forces(forces)


class FLNominalPolicy(_FLPolicy):
    """Layered FL with the nominal model and no wind: the uncompensated vehicle of Fig. 3.4."""

    name = "fl_nominal"
    aero = False


class FLTrueWindPolicy(_FLPolicy):
    """Layered FL with the aerodynamic model and the true wind at its hubs and centre of mass
    (read from ``env.wind_field`` at ``env.time``: privileged)."""

    name = "fl_true_wind"
    privileged = True

    def _wind_estimate(self, d, state):
        return sample_wind(state, self.env.wind_field, self.env.time, self.params)


class FLEstimatedWindPolicy(_FLPolicy):
    """Layered FL with the aerodynamic model and the MAP wind of a grid Bayes estimator that the
    observation's pitot readings update (2.26)-(2.27); see the module docstring.

    sigma : m/s, the likelihood's noise of (2.27) (default: the env's ``pitot_sigma``, at least
    0.05). The estimator is rebuilt at every ``reset`` (a flat prior).
    """

    name = "fl_estimated_wind"

    def __init__(self, env, sigma: float | None = None, **kwargs):
        super().__init__(env, **kwargs)
        self.sigma = max(self.cfg.pitot_sigma, 0.05) if sigma is None else float(sigma)
        self.estimator = None
        self.reset()

    def _make_estimator(self, target):
        c = self.cfg
        if c.task in ("hover", "waypoint"):
            top = max(3.0, c.wind_speed_range[1] + 1.0)
            speeds = np.linspace(0.0, top, int(round(top / 0.05)) + 1)
            return UniformWindEstimator(speeds=speeds, sigma=self.sigma)
        if c.task == "ship_landing":
            return AirwakeEstimator(ShipAirwake(step_height=c.step_height), sigma=self.sigma)
        q = self.params
        source = np.asarray(target) + np.array([0.0, 0.0, c.proximity_separation])
        return DownwashEstimator(
            source,
            sigma=self.sigma,
            arm_length=q.arm_length,
            rotor_offset=q.rotor_offset,
            rotor_radius=q.rotor_radius,
        )

    def reset(self, seed=None) -> None:
        super().reset(seed)
        self.estimator = None  # built at the first observation, which gives the target

    def _wind_estimate(self, d, state):
        if self.estimator is None:
            self.estimator = self._make_estimator(d["target"])
        self.estimator.update(d["position"], d["velocity"], d["attitude"], d["airspeed"])
        return sample_wind(state, self.estimator.wind_field("map"), 0.0, self.params)


class AttitudePIDPolicy(_FlightPolicy):
    """A plain PID on position for the attitude action mode (roll, pitch, yaw rate, thrust).

    Desired acceleration a = kp e + kd e' + ki int e per axis (planar w_n = 1.5 rad/s, vertical
    3 rad/s, zeta = 0.8, integrators clamped at ``integral_limit`` m s), turned into the
    small-angle roll and pitch of (3.9) with the rigid-body thrust only,
    theta_d = (cos psi a_x + sin psi a_y) / g, phi_d = (sin psi a_x - cos psi a_y) / g, the
    collective thrust m (g + a_z) / (cos phi cos theta) and the yaw rate -yaw_kp (psi - psi_0),
    psi_0 the heading of the episode's first observation.
    """

    name = "attitude_pid"
    action_mode = "attitude"

    def __init__(
        self,
        env,
        planar=(2.25, 2.4, 0.5),
        vertical=(9.0, 4.8, 2.0),
        yaw_kp: float = 2.0,
        integral_limit: float = 2.0,
        **kwargs,
    ):
        super().__init__(env, **kwargs)
        self.planar = tuple(map(float, planar))
        self.vertical = tuple(map(float, vertical))
        self.yaw_kp = float(yaw_kp)
        self.integral_limit = float(integral_limit)
        self.reset()

    def reset(self, seed=None) -> None:
        super().reset(seed)
        self._integral = np.zeros(3)

    def act(self, obs) -> np.ndarray:
        c, p = self.cfg, self.params
        d = decode_observation(obs, c)
        e = self._goal(d) - d["position"]
        lim = self.integral_limit
        self._integral = np.clip(self._integral + e * c.dt, -lim, lim)
        gains = np.array([self.planar, self.planar, self.vertical])  # (3, [kp, kd, ki])
        acc = gains[:, 0] * e - gains[:, 1] * d["velocity"] + gains[:, 2] * self._integral
        phi, theta, psi = d["attitude"]
        dpsi = psi - self._heading(d)
        g = p.gravity
        sp, cp = math.sin(psi), math.cos(psi)
        theta_d = (cp * acc[0] + sp * acc[1]) / g
        phi_d = (sp * acc[0] - cp * acc[1]) / g
        tilt = max(math.cos(phi) * math.cos(theta), 0.5)
        thrust = p.mass * (g + acc[2]) / tilt
        f = thrust / 4.0
        return np.clip(
            np.array(
                [
                    phi_d / c.max_tilt,
                    theta_d / c.max_tilt,
                    -self.yaw_kp * math.atan2(math.sin(dpsi), math.cos(dpsi)) / c.max_yaw_rate,
                    2.0 * (f - p.force_min) / (p.force_max - p.force_min) - 1.0,
                ]
            ),
            -1.0,
            1.0,
        ).astype(np.float32)
