"""Feedback linearization of the pitch stand, section 3.2.2, (3.38)–(3.45) after (2.10)–(2.11).

Simplified model (the text's assumptions): no rotor inertia (J = 0), equal flap angles
alpha_1 = alpha_2 = alpha, d << l (d dropped), small flap (cos alpha = 1, sin alpha = alpha) and
one induced velocity v_i for both rotors. With the common speed Omega and the differential
input u, Omega_1 = Omega + u, Omega_2 = Omega - u (3.41), the pitch stand of
``marl_sampling.dynamics.pitch_stand`` becomes, with x = (theta, theta_dot) (3.39),

    x_2' = a u^2 + b u + c,                                                          (3.42)
    a = 2 k_s alpha / I,
    b = (4 Omega l k_1 - 2 k_2 l (v_inf sin(x_1 + alpha) + v_i)) / I,
    c = (2 k_s alpha Omega^2 - 2 l^2 k_2 Omega x_2) / I,

the relative-degree-two form of (2.8)–(2.11) (output theta), except that u enters
quadratically. The control that makes x_2' = nu (3.44)–(3.45) is the root of
a u^2 + b u + (c - nu) = 0 that tends to the affine solution (nu - c) / b as a -> 0,

    u = 2 (nu - c) / (b + sgn(b) sqrt(b^2 - 4 a (c - nu))),                           (3.43)

which is finite at alpha = 0 (a = 0, theta = pi/2 or no wind) where the printed form divides by
zero. If b^2 - 4 a (c - nu) < 0 no u reaches nu and the discriminant is taken as 0 (the u of the
largest reachable |x_2'|). Rotor speeds are then clipped to [0, ``speed_max``].

Slips in the printed (3.38)–(3.43) (derived again from (3.37) under the text's assumptions; the
tests check the corrected form against that derivation):

* (3.38)–(3.40): the moment arm l multiplies the whole thrust, l (k_1 Omega_k^2 - k_2 (...)
  Omega_k); the print puts it inside, on the k_2 term only.
* (3.42) and c: the damping term is 2 l^2 k_2 Omega x_2 (theta_dot, from the +-l theta_dot of
  (3.29)–(3.30)); the print has x_1. The structural term of c is 2 k_s alpha Omega^2 (as in
  (3.42)); the printed c drops alpha Omega^2.
* (3.43): the printed root -b/(2a) - sqrt(.)/(2a) is the far root, about -b/a: for the default
  stand |u| ~ 10^4 rad/s, far beyond the rotor speed and of the wrong sign; the root that keeps
  the rotors near Omega (and reduces to the affine feedback linearization as k_s -> 0) is the
  one above.

The induced velocity v_i is the one of (3.31)–(3.32) for a rotor at Omega in the inflow
v_inf sin(theta + alpha) (``dynamics.pitch_stand.induced_velocity``). The simplification holds
v_i fixed, but the true v_i changes with the inflow and with the rotor speed: for the default
stand (3.43) cancels about twice the inflow damping the stand has and overestimates the control
effectiveness d(theta'')/du by about 30 %, so the loop is linear only approximately and part of
the structural moment is left for the integrator. The outer-loop gains (``PitchGains``) are
chosen to stay well damped with these errors.

Outer loop: PID on the linearized double integrator, as in the experiment of Fig. 3.8,
nu = kp (theta_d - theta) - kd theta_dot + ki * integral of (theta_d - theta), with the
integrator clamped and accumulating only near the target (anti-windup).

Wind. The controller takes the wind speed v_inf as an input. The text estimates it with a
recursive Bayesian filter, the wind direction being known (the zero-pitch axis) and only its
magnitude estimated; that estimator is ``marl_sampling.estimation.wind_estimator.WindSpeedFilter``
(it
needs ``marl_sampling.estimation``, a layer above this one). Passing the true wind speed gives the
known-wind controller, passing 0 the wind-blind one.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from marl_sampling._validation import as_array, non_negative, positive
from marl_sampling.dynamics.pitch_stand import PitchStandParams, flap_angle, induced_velocity


@dataclass(frozen=True)
class PitchGains:
    """Gains of the PID outer loop on theta'' = nu (units s^-2, s^-1, s^-3; assumed, the text
    gives none).

    kp = 36, kd = 14, ki = 20: s^3 + kd s^2 + kp s + ki has the roots -10.9, -2.4, -0.8 for the
    exactly linearized plant. For the default stand the simplified model overestimates the
    control effectiveness by about 30 % and cancels about 1.5 s^-1 too much inflow damping
    (module docstring); with those errors the roots move to about -3.8 +- 2.3i and -0.7, still
    well damped. integral_limit (rad s) bounds the integrator; integral_zone (rad): it
    accumulates only while |theta_d - theta| is below it (anti-windup).
    """

    kp: float = 36.0
    kd: float = 14.0
    ki: float = 20.0
    integral_limit: float = 0.5
    integral_zone: float = 0.2

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(
                self, f.name, non_negative(getattr(self, f.name), f"PitchGains.{f.name}")
            )


def fl_coefficients(theta, theta_dot, wind_speed, nominal_speed, params: PitchStandParams):
    """(a, b, c) of the corrected (3.42): x_2' = a u^2 + b u + c (arrays broadcast together).

    theta (rad), theta_dot (rad/s), wind_speed v_inf (m/s, the estimate), nominal_speed Omega
    (rad/s). Unchecked (callers validate).
    """
    theta = np.asarray(theta, float)
    omega = np.asarray(nominal_speed, float)
    alpha = flap_angle(theta, wind_speed, params)
    inflow = np.asarray(wind_speed, float) * np.sin(theta + alpha)
    vi = induced_velocity(omega, inflow, params)
    I, l = params.inertia, params.arm_length
    k1, k2, ks = params.thrust_coefficient, params.inflow_coefficient, params.structural_coefficient
    a = 2.0 * ks * alpha / I
    b = (4.0 * omega * l * k1 - 2.0 * k2 * l * (inflow + vi)) / I
    c = (2.0 * ks * alpha * omega * omega - 2.0 * l * l * k2 * omega * np.asarray(theta_dot)) / I
    return a, b, c


def linearizing_input(a, b, c, nu) -> np.ndarray:
    """u of (3.43), the near root of a u^2 + b u + c = nu (module docstring), arrays."""
    a, b, c, nu = (np.asarray(v, float) for v in (a, b, c, nu))
    q = np.maximum(b * b + 4.0 * a * (nu - c), 0.0)
    den = b + np.where(b >= 0.0, 1.0, -1.0) * np.sqrt(q)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = 2.0 * (nu - c) / den
    return np.where(den != 0.0, u, 0.0)


class PitchFeedbackLinearization:
    """(3.43) with a PID outer loop for a batch of ``n`` stands, with its integrators.

    >>> ctrl = PitchFeedbackLinearization(PitchStandParams(), nominal_speed=500.0)
    >>> speeds = ctrl.rotor_speeds(state, math.pi / 4, wind_speed=4.0, dt=0.02)

    params : the stand model the controller assumes; gains : ``PitchGains``; nominal_speed :
    Omega (rad/s), the common rotor speed of (3.41) (0 < Omega < ``params.speed_max``).
    """

    def __init__(
        self,
        params: PitchStandParams | None = None,
        gains: PitchGains | None = None,
        nominal_speed: float = 500.0,
    ):
        self.params = params if params is not None else PitchStandParams()
        if not isinstance(self.params, PitchStandParams):
            raise ValueError(f"params must be a PitchStandParams, got {type(params).__name__}")
        self.gains = gains if gains is not None else PitchGains()
        self.nominal_speed = positive(nominal_speed, "nominal_speed")
        if self.nominal_speed >= self.params.speed_max:
            raise ValueError(
                f"nominal_speed ({self.nominal_speed} rad/s) must be below "
                f"PitchStandParams.speed_max ({self.params.speed_max} rad/s)"
            )
        self.reset(1)

    def reset(self, n: int = 1) -> None:
        """Zero the integrators of ``n`` stands."""
        self.integrators = np.zeros(int(n))
        self.last_nu = np.zeros(int(n))

    def outer_loop(self, theta, theta_dot, target, dt) -> np.ndarray:
        """nu (rad/s^2) of the PID loop; advances the integrators by ``dt`` s."""
        g = self.gains
        err = target - theta  # no wrap: the stand's pitch is bounded by its stops
        inside = np.abs(err) <= g.integral_zone
        self.integrators = np.clip(
            self.integrators + np.where(inside, err * dt, 0.0), -g.integral_limit, g.integral_limit
        )
        nu = g.kp * err - g.kd * theta_dot + g.ki * self.integrators
        self.last_nu = nu
        return nu

    def rotor_speeds(self, state, target, wind_speed, dt) -> np.ndarray:
        """Rotor speeds (n, 2) rad/s that drive each stand's pitch to ``target`` (rad).

        state : (n, 2) or (2,) measured [theta, theta_dot]; target : scalar or (n,) rad;
        wind_speed : the wind speed the controller assumes (m/s, the estimate), scalar or (n,);
        dt : the control period (s).
        """
        state = as_array(state, "state", (-1, 2))
        n = len(state)
        if len(self.integrators) != n:
            self.reset(n)
        dt = positive(dt, "dt")
        target = as_array(np.broadcast_to(np.asarray(target, float), (n,)), "target", (n,))
        wind = as_array(np.broadcast_to(np.asarray(wind_speed, float), (n,)), "wind_speed", (n,))
        if np.any(wind < 0.0):
            raise ValueError(f"wind_speed must be non-negative, got {wind_speed!r}")
        theta, theta_dot = state[:, 0], state[:, 1]
        nu = self.outer_loop(theta, theta_dot, target, dt)
        a, b, c = fl_coefficients(theta, theta_dot, wind, self.nominal_speed, self.params)
        u = linearizing_input(a, b, c, nu)
        omega = self.nominal_speed
        speeds = np.stack([omega + u, omega - u], axis=1)
        return np.clip(speeds, 0.0, self.params.speed_max)
