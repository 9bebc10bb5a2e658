"""The one-degree-of-freedom two-rotor pitch stand of section 3.2.1, (3.19)–(3.37).

A bar pivots at its centre of mass G about the body axis b_2 and carries a rotor at each end, at
r_1/G = l b_1 + d b_3 and r_2/G = -l b_1 + d b_3 (b_1 along the bar, b_3 along the propeller
attachment rods, the thrust side). State, ``(n, 2)`` per stand:

    theta (rad) | theta_dot (rad/s)

with I omega^B = -theta_dot b_2 (3.21): in the inertial plane (e_1, e_3), b_1 = (cos theta,
sin theta), b_3 = (-sin theta, cos theta), so a positive theta_dot raises rotor 1. Inputs: the
rotor speeds Omega_1, Omega_2 (rad/s, the text's control input, "motor RPM is the input"), each
>= 0; the rotors counter-rotate (h_G of (3.20)). No gravity term: the pivot is the centre of
mass (the text's (3.19)).

Wind. ``wind_speed`` v_inf >= 0 (m/s) is a uniform wind along the stand's zero-pitch axis (the
text: "the body reference of zero pitch is the axis along which the uniform wind is acting").
Its direction is the one that (3.29)–(3.30) imply: the air moves relative to the stand along
+e_1, i.e. with body components (v_inf cos theta) b_1 - (v_inf sin theta) b_3, so it enters the
rotor discs from the thrust side at the speed v_inf sin(theta + alpha_k) (the text's "velocity
along the negative x direction" is the stand's velocity relative to the air).

Per rotor k, literally as printed:

* flap angle (3.33): alpha_k = k_f v_inf cos theta (the same for both rotors); the disc axis is
  c_3 = cos alpha_1 b_3 - sin alpha_1 b_1, d_3 likewise (3.24)–(3.25);
* axial inflow (the climb speed of the disc relative to the air), (3.29)–(3.30):
  w_1 = v_inf sin(theta + alpha_1) + l theta_dot,  w_2 = v_inf sin(theta + alpha_2) - l theta_dot;
* thrust: momentum theory (3.31) T_k = 2 rho A v_i,k (w_k + v_i,k) and blade-element theory
  (3.32) T_k = k_1 Omega_k^2 - k_2 (w_k + v_i,k) Omega_k, solved together for v_i,k (below);
* moments about G along b_2 (3.34)–(3.36): the thrusts
  M_t = -T_1 (l cos alpha_1 + d sin alpha_1) + T_2 (l cos alpha_2 - d sin alpha_2)
  (r_k/G x T_k, checked in the tests) and the structural hub moment of the flexing blades
  M_s = -k_s (Omega_1^2 alpha_1 + Omega_2^2 alpha_2);
* equation of motion (3.27) with J = 0 in the pitch axis (see "Slips"): theta_ddot = -(M_t + M_s)/I.

Induced velocity. Writing s = w + v_i (the total axial flow through the disc), (3.31) = (3.32)
is the quadratic

    2 rho A s^2 + (k_2 Omega - 2 rho A w) s - k_1 Omega^2 = 0,

whose roots have the product -k_1 Omega^2 / (2 rho A) < 0 for Omega > 0: exactly one root has
s > 0, the flow through the disc along the thrust direction, and that is the physical one (the
other reverses the flow through the disc, where momentum theory does not hold). It is evaluated
in the cancellation-free form s = 2 k_1 Omega^2 / (B + sqrt(B^2 + 8 rho A k_1 Omega^2)) for
B = k_2 Omega - 2 rho A w >= 0 and s = (-B + sqrt(...)) / (4 rho A) otherwise; Omega -> 0 gives
s -> max(w, 0) (no thrust). ``marl_sampling.dynamics.quadrotor.induced_velocity`` is not reused:
it solves (3.2), momentum theory at a *given* thrust (a quartic with the edgewise speed), while
here the thrust itself depends on the inflow through (3.32); in axial flow with w >= 0 the two
agree once the thrust is known (the tests check it). In descent (w < 0) momentum theory (3.31)
is outside its range (vortex-ring and windmill states); the root continues smoothly there, its
thrust rises monotonically towards k_1 Omega^2 as w decreases, and it is never NaN. An inflow
above k_1 Omega / k_2 gives a negative thrust (blades at negative incidence), as (3.32) says.

Slips in the printed (3.19)–(3.37), and what is implemented:

* (3.23) prints ``+I theta_ddot b_2``; with h_G = -I theta_dot b_2 + ... its body-frame
  derivative is -I theta_ddot b_2, as (3.26)–(3.27) then use.
* (3.26)–(3.27), (3.37): the rotor term theta_dot (J Omega_1 cos alpha_1 - J Omega_2 cos alpha_2)
  is printed in the b_2 (pitch) component. But omega^B x h_G is perpendicular to
  omega^B = -theta_dot b_2, and (-theta_dot b_2) x (J Omega_1 c_3) = -theta_dot J Omega_1
  (cos alpha_1 b_1 + sin alpha_1 b_3): the gyroscopic moment of the spinning rotors acts about
  b_1 and b_3 (the roll and yaw reactions of the stand's bearing, (3.28) being the yaw one,
  correct as printed) and never about the pitch axis. (The printed term also breaks the stand's
  mirror symmetry, see ``tests``.) The pitch equation is therefore -I theta_ddot = M_t + M_s;
  ``PitchStandParams.printed_gyroscopic_term = True`` restores the printed term for comparison.
* (3.37) is (3.27) with M_2 = M_t + M_s substituted; with the correction above it is implemented
  as printed. (The simplifications (3.38)–(3.42) belong to the controller:
  ``marl_sampling.control.pitch_control``.)

Plain NumPy (a handful of flops per stand; no numba needed). ``pitch_derivatives`` and
``rk4_step`` validate their inputs; the RK4 stages call the unchecked ``_derivatives``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from marl_sampling._validation import as_array, finite_scalar, non_negative, positive

AIR_DENSITY = 1.225  # kg/m^3, sea level ISA
STATE_DIM = 2
STATE_NAMES = ("theta", "theta_dot")


@dataclass(frozen=True)
class PitchStandParams:
    """Physical parameters of the pitch stand. The text gives the model but no numbers for it
    ("k_m^(1) and k_m^(2) are found experimentally"), so every value is assumed: a bench-top
    stand with 10-inch two-blade propellers, like the Pelican-class rotors of
    ``QuadrotorParams``.

    inertia : I, kg m^2, of the stand about the pivot. 0.012 (assumed: two 80 g motor-propeller
        units at 0.25 m plus a 0.1 kg, 0.5 m bar).
    rotor_inertia : J, kg m^2, of one rotor about its spin axis. 3e-5 (assumed). It does not
        enter the pitch equation (module docstring) unless ``printed_gyroscopic_term``.
    arm_length : l, m, pivot to rotor along b_1. 0.25 (assumed).
    rotor_offset : d, m, along b_3 from the bar to the rotor hub. 0.03 (assumed; the text's
        control design takes d << l).
    rotor_radius : R, m. 0.127 (10-inch propellers, as ``QuadrotorParams.rotor_radius``).
    air_density : rho, kg/m^3. 1.225 (sea-level ISA).
    thrust_coefficient : k_m^(1) of (3.32), N s^2 / rad^2. 2.4e-5 (assumed: untwisted
        blade-element theory, k_1 = rho A R^2 sigma a theta_0 / 6, with solidity sigma = 0.1,
        lift slope a = 5.7 /rad, pitch theta_0 = 0.25 rad; about 3.2 N of static thrust at
        500 rad/s).
    inflow_coefficient : k_m^(2) of (3.32), N s / (m rad). 1.1e-3 (assumed: the same theory,
        k_2 = rho A R sigma a / 4).
    flap_constant : k_f of (3.33), rad per m/s. 0.004 (assumed, as ``QuadrotorParams``: about
        one degree of flap at 4.4 m/s).
    structural_coefficient : k_s of (3.36), N m s^2 / rad^3 (hub moment per unit flap angle and
        squared rotor speed). 5e-6 (assumed: an effective hinge offset of 0.1 R and a 5 g blade
        give about 4e-6).
    speed_max : rad/s, the largest rotor speed a controller may command (the model itself
        accepts any Omega >= 0). 900 (assumed, about 8600 rpm).
    printed_gyroscopic_term : bool. False (default): the physically correct pitch equation; True:
        add the printed J term of (3.37), theta_dot J (Omega_1 cos alpha_1 - Omega_2 cos alpha_2),
        inside its bracket.
    """

    inertia: float = 0.012
    rotor_inertia: float = 3e-5
    arm_length: float = 0.25
    rotor_offset: float = 0.03
    rotor_radius: float = 0.127
    air_density: float = AIR_DENSITY
    thrust_coefficient: float = 2.4e-5
    inflow_coefficient: float = 1.1e-3
    flap_constant: float = 0.004
    structural_coefficient: float = 5e-6
    speed_max: float = 900.0
    printed_gyroscopic_term: bool = False

    def __post_init__(self):
        for name in (
            "inertia",
            "arm_length",
            "rotor_radius",
            "air_density",
            "thrust_coefficient",
            "speed_max",
        ):
            positive(getattr(self, name), f"PitchStandParams.{name}")
        for name in (
            "rotor_inertia",
            "inflow_coefficient",
            "flap_constant",
            "structural_coefficient",
        ):
            non_negative(getattr(self, name), f"PitchStandParams.{name}")
        finite_scalar(self.rotor_offset, "PitchStandParams.rotor_offset")
        if not isinstance(self.printed_gyroscopic_term, bool):
            raise ValueError(
                "PitchStandParams.printed_gyroscopic_term must be a bool, "
                f"got {self.printed_gyroscopic_term!r}"
            )
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, bool):
                object.__setattr__(self, f.name, float(v))

    @property
    def disc_area(self) -> float:
        """A = pi R^2, m^2."""
        return math.pi * self.rotor_radius**2


# ----------------------------------------------------------------------------- rotor aerodynamics


def axial_flow(omega, climb, params: PitchStandParams) -> np.ndarray:
    """s = w + v_i (m/s), the physical root of (3.31) = (3.32) (module docstring).

    omega : rotor speed(s) Omega >= 0, rad/s; climb : axial inflow w (m/s), (3.29)–(3.30);
    broadcast together. Unchecked (callers validate).
    """
    omega = np.asarray(omega, dtype=np.float64)
    w = np.asarray(climb, dtype=np.float64)
    two_rho_a = 2.0 * params.air_density * params.disc_area
    B = params.inflow_coefficient * omega - two_rho_a * w
    kw2 = params.thrust_coefficient * omega * omega
    root = np.sqrt(B * B + 4.0 * two_rho_a * kw2)
    # B >= 0: 2 k_1 Omega^2 / (B + root), whose denominator vanishes only for Omega = w = 0
    # (then s = 0); B < 0: (root - B) / (4 rho A), positive. Neither subtracts close numbers.
    den = B + root
    return np.where(
        B >= 0.0, 2.0 * kw2 / np.where(den > 0.0, den, 1.0), (root - B) / (2.0 * two_rho_a)
    )


def induced_velocity(omega, climb, params: PitchStandParams) -> np.ndarray:
    """v_i (m/s) of a rotor at speed ``omega`` (rad/s) with axial inflow ``climb`` (m/s), from
    (3.31)–(3.32): the physical root s of the module docstring, less the inflow."""
    return axial_flow(omega, climb, params) - np.asarray(climb, dtype=np.float64)


def rotor_thrust(omega, climb, params: PitchStandParams) -> np.ndarray:
    """T (N) of (3.32) at the induced velocity of (3.31)–(3.32): k_1 Omega^2 - k_2 s Omega."""
    omega = np.asarray(omega, dtype=np.float64)
    s = axial_flow(omega, climb, params)
    return params.thrust_coefficient * omega * omega - params.inflow_coefficient * s * omega


def flap_angle(theta, wind_speed, params: PitchStandParams) -> np.ndarray:
    """alpha = k_f v_inf cos theta (rad), (3.33)."""
    return params.flap_constant * np.asarray(wind_speed, float) * np.cos(theta)


def rotor_inflows(theta, theta_dot, wind_speed, params: PitchStandParams):
    """(alpha, w_1, w_2): the flap angle (3.33) and the axial inflows (3.29)–(3.30), m/s."""
    alpha = flap_angle(theta, wind_speed, params)
    v = np.asarray(wind_speed, float) * np.sin(theta + alpha)
    lr = params.arm_length * np.asarray(theta_dot, float)
    return alpha, v + lr, v - lr


def structural_moment(omega_1, omega_2, alpha, params: PitchStandParams) -> np.ndarray:
    """M_s = -k_s (Omega_1^2 alpha_1 + Omega_2^2 alpha_2), N m along b_2, (3.36) (alpha_1 =
    alpha_2 = alpha by (3.33))."""
    return -params.structural_coefficient * (omega_1 * omega_1 + omega_2 * omega_2) * alpha


def thrust_moment(thrust_1, thrust_2, alpha, params: PitchStandParams) -> np.ndarray:
    """M_t of (3.34)–(3.35), N m along b_2: r_1/G x T_1 c_3 + r_2/G x T_2 d_3."""
    l, d = params.arm_length, params.rotor_offset
    ca, sa = np.cos(alpha), np.sin(alpha)
    return -thrust_1 * (l * ca + d * sa) + thrust_2 * (l * ca - d * sa)


@dataclass(frozen=True)
class RotorTerms:
    """Everything (3.29)–(3.36) computes for a batch of stands (arrays of shape (n,)).

    alpha (rad); climb_1, climb_2 = w_1, w_2 (m/s); induced_1, induced_2 = v_i,k (m/s);
    thrust_1, thrust_2 (N); thrust_moment M_t and structural_moment M_s (N m along b_2);
    gyroscopic (N m along b_2: zero unless ``printed_gyroscopic_term``); theta_ddot (rad/s^2).
    """

    alpha: np.ndarray
    climb_1: np.ndarray
    climb_2: np.ndarray
    induced_1: np.ndarray
    induced_2: np.ndarray
    thrust_1: np.ndarray
    thrust_2: np.ndarray
    thrust_moment: np.ndarray
    structural_moment: np.ndarray
    gyroscopic: np.ndarray
    theta_ddot: np.ndarray


def _terms(state, speeds, wind, params: PitchStandParams) -> RotorTerms:
    theta, theta_dot = state[:, 0], state[:, 1]
    alpha, w1, w2 = rotor_inflows(theta, theta_dot, wind, params)
    climb = np.stack((w1, w2), axis=1)
    s = axial_flow(speeds, climb, params)  # both rotors in one call
    thrust = (params.thrust_coefficient * speeds - params.inflow_coefficient * s) * speeds  # (3.32)
    o1, o2 = speeds[:, 0], speeds[:, 1]
    t1, t2 = thrust[:, 0], thrust[:, 1]
    mt = thrust_moment(t1, t2, alpha, params)  # (3.34)–(3.35)
    ms = structural_moment(o1, o2, alpha, params)  # (3.36)
    if params.printed_gyroscopic_term:
        gyro = theta_dot * params.rotor_inertia * (o1 - o2) * np.cos(alpha)
    else:
        gyro = np.zeros_like(theta)
    acc = -(gyro + mt + ms) / params.inertia  # (3.37), J term as the module docstring says
    vi = s - climb
    return RotorTerms(alpha, w1, w2, vi[:, 0], vi[:, 1], t1, t2, mt, ms, gyro, acc)


def _derivatives(state, speeds, wind, params):
    """(n, 2) derivatives, the same arithmetic as ``_terms`` without the bookkeeping."""
    theta, theta_dot = state[:, 0], state[:, 1]
    alpha, w1, w2 = rotor_inflows(theta, theta_dot, wind, params)
    s = axial_flow(speeds, np.stack((w1, w2), axis=1), params)
    thrust = (params.thrust_coefficient * speeds - params.inflow_coefficient * s) * speeds
    m = thrust_moment(thrust[:, 0], thrust[:, 1], alpha, params)
    m += structural_moment(speeds[:, 0], speeds[:, 1], alpha, params)
    if params.printed_gyroscopic_term:
        m += theta_dot * params.rotor_inertia * (speeds[:, 0] - speeds[:, 1]) * np.cos(alpha)
    out = np.empty_like(state)
    out[:, 0] = theta_dot
    out[:, 1] = -m / params.inertia
    return out


# ----------------------------------------------------------------------------- public API


def _check(state, rotor_speeds, wind_speed, params):
    if not isinstance(params, PitchStandParams):
        raise ValueError(f"params must be a PitchStandParams, got {type(params).__name__}")
    state = as_array(state, "state", (-1, STATE_DIM))
    speeds = as_array(rotor_speeds, "rotor_speeds", (-1, 2))
    if len(speeds) != len(state):
        raise ValueError(f"rotor_speeds has {len(speeds)} rows for {len(state)} stands")
    if np.any(speeds < 0.0):
        i = tuple(int(v) for v in np.argwhere(speeds < 0.0)[0])
        raise ValueError(
            f"rotor_speeds{list(i)} = {speeds[i]} rad/s is negative: (3.32) models a rotor "
            "spinning in its thrust direction (Omega >= 0)"
        )
    wind = np.asarray(wind_speed, dtype=np.float64)
    if wind.ndim == 0:
        wind = np.full(len(state), float(wind))
    wind = as_array(wind, "wind_speed", (len(state),))
    if np.any(wind < 0.0):
        i = int(np.argmax(wind < 0.0))
        raise ValueError(
            f"wind_speed[{i}] = {wind[i]} m/s is negative: v_inf is a magnitude (the direction "
            "is the stand's zero-pitch axis)"
        )
    return state, speeds, wind


def rotor_terms(state, rotor_speeds, wind_speed, params: PitchStandParams) -> RotorTerms:
    """The intermediate quantities of (3.29)–(3.37) for each stand (see ``RotorTerms``)."""
    return _terms(*_check(state, rotor_speeds, wind_speed, params), params)


def pitch_derivatives(state, rotor_speeds, wind_speed, params: PitchStandParams) -> np.ndarray:
    """d(state)/dt of a batch of stands, (3.37) with the correction of the module docstring.

    state : (n, 2) or (2,), [theta (rad), theta_dot (rad/s)]. rotor_speeds : (n, 2) Omega_1,
    Omega_2 >= 0 (rad/s). wind_speed : v_inf >= 0 (m/s), a scalar or (n,). Returns (n, 2).
    Raises ``ValueError`` for wrong shapes, non-finite values, a negative speed or wind.
    """
    return _derivatives(*_check(state, rotor_speeds, wind_speed, params), params)


def rk4_step(state, rotor_speeds, wind_speed, dt, params: PitchStandParams) -> np.ndarray:
    """State (n, 2) after one classical RK4 step of ``dt`` s, rotor speeds and wind held."""
    state, speeds, wind = _check(state, rotor_speeds, wind_speed, params)
    dt = positive(dt, "dt")
    k1 = _derivatives(state, speeds, wind, params)
    k2 = _derivatives(state + 0.5 * dt * k1, speeds, wind, params)
    k3 = _derivatives(state + 0.5 * dt * k2, speeds, wind, params)
    k4 = _derivatives(state + dt * k3, speeds, wind, params)
    out = state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    if not np.all(np.isfinite(out)):
        i = int(np.argwhere(~np.isfinite(out))[0, 0])
        raise ValueError(f"RK4 step gave stand {i} a non-finite state (reduce dt)")
    return out


def balancing_differential(theta, wind_speed, nominal_speed, params: PitchStandParams) -> float:
    """The differential speed u (rad/s) that holds the stand at rest at ``theta``: the thrust
    moment of Omega_1 = Omega + u, Omega_2 = Omega - u balances the structural moment,
    M_t + M_s = 0 in (3.37). Solved by bisection for a sign change of theta_ddot on
    |u| < Omega; raises ``ValueError`` if there is none in that range."""
    theta = finite_scalar(theta, "theta")
    wind = non_negative(wind_speed, "wind_speed")
    omega = positive(nominal_speed, "nominal_speed")
    state = np.array([[theta, 0.0]])

    def acc(u):
        return _terms(state, np.array([[omega + u, omega - u]]), np.array([wind]), params)

    lo, hi = -0.999 * omega, 0.999 * omega
    f_lo, f_hi = acc(lo).theta_ddot[0], acc(hi).theta_ddot[0]
    if f_lo * f_hi > 0.0:
        raise ValueError(
            f"no differential speed |u| < {omega} rad/s holds theta = {theta} rad in a "
            f"{wind} m/s wind"
        )
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        f_mid = acc(mid).theta_ddot[0]
        if f_mid == 0.0 or hi - lo < 1e-12 * omega:
            return mid
        if (f_mid < 0.0) == (f_lo < 0.0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
