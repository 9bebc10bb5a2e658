"""Layered feedback-linearization controller of 3.1.2 (Fig. 3.3), (2.10)–(2.11), (3.17)–(3.18).

Inner loop: the outputs y_in = (phi, theta, psi, z) have relative degree two. With the wind (or
its estimate) fixed, every force and moment of the model in ``marl_sampling.dynamics.quadrotor``
is affine in the rotor forces F (thrusts T_k = eta_k F_k, drag independent of F), so

    y_in'' = b(x) + Delta(x) F,      F = Delta^-1 (nu_in - b)                      (2.10)

with the 4 x 4 decoupling matrix Delta built from the same ``rotor_terms`` the model integrates:
rows 1–3 are W(phi, theta) I^-1 A_M (W the Euler-rate map of (3.14)–(3.16), A_M the moment per
unit F), row 4 is (R A_f)_z / m; b holds dW/dt omega - W I^-1 (omega x I omega) and the vertical
drag and gravity. Delta is singular only at |phi| or |theta| = pi/2, as the text says.

Outer loop: a linear control nu_out for the planar position (waypoint mode) or velocity
(velocity mode) becomes the desired roll and pitch through the small-angle inversion of (3.9),
(3.17)–(3.18), with the body forces C = A_f F + D of (3.6)–(3.8) evaluated at the previous rotor
forces and nu_out in m/s^2 (the text's nu absorbs the mass: the code uses m nu). PID on both
loops, as in the experiment of Fig. 3.4; the integrators are clamped (anti-windup).

``aero=True`` builds Delta and C from the full aerodynamic model with a uniform wind estimate per
vehicle; ``aero=False`` uses the nominal model (no flapping, drag or thrust change), the
"uncompensated" vehicle of Figs. 3.4 and 3.6.

The batched numba kernel ``fl_control`` is what the fleet calls; ``FeedbackLinearization`` wraps it
for a single run (the experiments of ``eval/reproduce/experiments``). Rotor forces are clipped to
the vehicle's limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numba import njit

from marl_sampling._validation import (
    as_array,
    finite_scalar,
    non_negative,
    open_interval,
    positive,
)
from marl_sampling._vecmath import sin_cos
from marl_sampling.dynamics.quadrotor import (
    P_FMAX,
    P_FMIN,
    P_G,
    P_IX,
    P_IY,
    P_IZ,
    P_MASS,
    STATE_DIM,
    QuadrotorParams,
    euler_rates_matrix,
    rotation_matrix,
    rotor_terms,
)

MODE_WAYPOINT = 0
MODE_VELOCITY = 1
TARGET_DIM = 7  # x_d, y_d, z_d (m), psi_d (rad), xdot_d, ydot_d, zdot_d (m/s)


@dataclass(frozen=True)
class FLGains:
    """Gains of the linear loops (natural frequency w_n and damping zeta in the comments).

    Inner loop (on the linearized double integrators): attitude kp = w_n^2, kd = 2 zeta w_n with
    w_n = 15 rad/s, zeta = 0.8; yaw w_n = 5; altitude w_n = 3 with an integral term.
    Outer loop: position w_n = 1.5 rad/s, zeta = 0.8, with an integral term; velocity mode a
    first-order loop with time constant 0.5 s plus an integral term. Units: s^-2, s^-1, s^-3.
    max_tilt (rad) bounds the desired roll and pitch; integral_limit bounds each integrator;
    an integrator accumulates only while its error is within integral_zone (m, or m/s in
    velocity mode), so that a large step does not wind it up.
    """

    attitude_kp: float = 225.0
    attitude_kd: float = 24.0
    yaw_kp: float = 25.0
    yaw_kd: float = 8.0
    altitude_kp: float = 9.0
    altitude_kd: float = 4.8
    altitude_ki: float = 2.0
    position_kp: float = 2.25
    position_kd: float = 2.4
    position_ki: float = 0.5
    velocity_kp: float = 2.0
    velocity_ki: float = 0.5
    max_tilt: float = 0.6
    integral_limit: float = 5.0
    integral_zone: float = 0.3

    def __post_init__(self):
        for f in fields(self):
            non_negative(getattr(self, f.name), f"FLGains.{f.name}")
        open_interval(self.max_tilt, "FLGains.max_tilt", 0.0, 0.5 * math.pi, "(0, pi/2) rad")

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, f.name) for f in fields(self)], dtype=np.float64)


(G_ATT_KP, G_ATT_KD, G_YAW_KP, G_YAW_KD, G_ALT_KP, G_ALT_KD, G_ALT_KI, G_POS_KP, G_POS_KD,
 G_POS_KI, G_VEL_KP, G_VEL_KI, G_MAX_TILT, G_INT_LIMIT, G_INT_ZONE) = range(15)  # fmt: skip


@njit(cache=True, inline="always")
def solve4(A, b, x):
    """Solve the 4 x 4 system A x = b by Gaussian elimination with partial pivoting.

    Hand-rolled because a LAPACK call costs more than the solve at this size inside the kernel.
    A and b are overwritten. Returns False if A is numerically singular.
    """
    n = 4
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[piv, c]):
                piv = r
        if abs(A[piv, c]) < 1e-12:
            return False
        if piv != c:
            for k in range(n):
                A[c, k], A[piv, k] = A[piv, k], A[c, k]
            b[c], b[piv] = b[piv], b[c]
        for r in range(c + 1, n):
            f = A[r, c] / A[c, c]
            for k in range(c, n):
                A[r, k] -= f * A[c, k]
            b[r] -= f * b[c]
    for r in range(n - 1, -1, -1):
        acc = b[r]
        for k in range(r + 1, n):
            acc -= A[r, k] * x[k]
        x[r] = acc / A[r, r]
    return True


@njit(cache=True, inline="always")
def _clamp(v, lo, hi):
    return lo if v < lo else (hi if v > hi else v)


@njit(cache=True, inline="always")
def _integrate(acc, err, dt, zone, lim):
    """Clamped integrator that only accumulates inside the zone (anti-windup)."""
    if abs(err) <= zone:
        acc += err * dt
    return _clamp(acc, -lim, lim)


@njit(cache=True, inline="always")
def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, inline="always")
def inner_decoupling(s, R, W, A_f, A_M, drag, params, Delta, drift):
    """Decoupling matrix and drift of the inner outputs (phi, theta, psi, z), (2.10)–(2.11).

    s : (12,) state; R, W : its rotation and Euler-rate matrices; A_f, A_M, drag : from
    ``rotor_terms``. Fills Delta (4, 4) and drift (4,) so that y_in'' = drift + Delta @ F.
    """
    m = params[P_MASS]
    Ix, Iy, Iz = params[P_IX], params[P_IY], params[P_IZ]
    phi, theta = s[6], s[7]
    p, q, r = s[9], s[10], s[11]
    phid = W[0, 0] * p + W[0, 1] * q + W[0, 2] * r
    thetad = W[1, 0] * p + W[1, 1] * q + W[1, 2] * r
    sf, cf = sin_cos(phi)
    st, ct = sin_cos(theta)
    tt = st / ct
    sec = 1.0 / ct
    # dW/dt omega = (dW/dphi phid + dW/dtheta thetad) omega
    wd0 = (cf * tt * q - sf * tt * r) * phid + (sf * sec * sec * q + cf * sec * sec * r) * thetad
    wd1 = (-sf * q - cf * r) * phid
    wd2 = (cf * sec * q - sf * sec * r) * phid + (sf * sec * tt * q + cf * sec * tt * r) * thetad
    # gyroscopic term I^-1 (-omega x I omega)
    g0 = -(Iz - Iy) * q * r / Ix
    g1 = -(Ix - Iz) * r * p / Iy
    g2 = -(Iy - Ix) * p * q / Iz
    drift[0] = wd0 + W[0, 0] * g0 + W[0, 1] * g1 + W[0, 2] * g2
    drift[1] = wd1 + W[1, 0] * g0 + W[1, 1] * g1 + W[1, 2] * g2
    drift[2] = wd2 + W[2, 0] * g0 + W[2, 1] * g1 + W[2, 2] * g2
    drift[3] = (R[2, 0] * drag[0] + R[2, 1] * drag[1] + R[2, 2] * drag[2]) / m - params[P_G]
    for k in range(4):
        m0 = A_M[0, k] / Ix
        m1 = A_M[1, k] / Iy
        m2 = A_M[2, k] / Iz
        for a in range(3):
            Delta[a, k] = W[a, 0] * m0 + W[a, 1] * m1 + W[a, 2] * m2
        Delta[3, k] = (R[2, 0] * A_f[0, k] + R[2, 1] * A_f[1, k] + R[2, 2] * A_f[2, k]) / m


@njit(cache=True)
def fl_workspace():
    """The scratch arrays of ``fl_control`` and the inner loop (allocate once for a caller
    that steps often): R, W (3, 3), A_f, A_M (3, 4), drag (3,), vi (4,), Delta (4, 4), drift,
    rhs, F (4,)."""
    return (
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 4)),
        np.empty((3, 4)),
        np.empty(3),
        np.empty(4),
        np.empty((4, 4)),
        np.empty(4),
        np.empty(4),
        np.empty(4),
    )


@njit(cache=True, error_model="numpy", _nrt=False)
def fl_control(state, targets, mode, wind_est, aero, gains, dt, params, integ, f_prev, out, work):
    """Rotor forces (N) of the layered controller for every vehicle.

    state (n, 12); targets (n, 7) = x_d, y_d, z_d, psi_d, xdot_d, ydot_d, zdot_d (positions are
    ignored in velocity mode except z_d, velocities feed forward in waypoint mode); mode
    ``MODE_WAYPOINT`` or ``MODE_VELOCITY``; wind_est (n, 5, 3) the wind estimate (m/s) at each
    vehicle's four hubs and centre of mass (``sample_points`` order; a uniform estimate repeats);
    aero (bool) full aerodynamic model or nominal; gains ``FLGains.as_array()``; dt (s) the control
    period; params ``QuadrotorParams.as_array()``. integ (n, 3) (planar, altitude integrators) and
    f_prev (n, 4) (the last forces) are the controller's memory, updated in place; out (n, 4);
    work ``fl_workspace()``.

    Speed: everything it calls is inlined and it has no exception paths, so numba counts no
    references of its arrays (an atomic operation per array and view otherwise).
    """
    m = params[P_MASS]
    g = params[P_G]
    lim = gains[G_INT_LIMIT]
    zone = gains[G_INT_ZONE]
    tilt = gains[G_MAX_TILT]
    R, W, A_f, A_M, drag, vi, Delta, drift, rhs, F = work
    for i in range(state.shape[0]):
        s = state[i]
        phi, theta, psi = s[6], s[7], s[8]
        p, q, r = s[9], s[10], s[11]
        rotation_matrix(phi, theta, psi, R)
        rotor_terms(s, R, wind_est[i], params, aero, A_f, A_M, drag, vi)
        # body forces at the previous rotor forces, C_1..C_3 of (3.6)–(3.8)
        C1, C2, C3 = drag[0], drag[1], drag[2]
        for k in range(4):
            C1 += A_f[0, k] * f_prev[i, k]
            C2 += A_f[1, k] * f_prev[i, k]
            C3 += A_f[2, k] * f_prev[i, k]
        C3 = max(C3, 0.1 * m * g)
        # ---- outer loop: planar position or velocity
        if mode == MODE_WAYPOINT:
            ex = targets[i, 0] - s[0]
            ey = targets[i, 1] - s[1]
            integ[i, 0] = _integrate(integ[i, 0], ex, dt, zone, lim)
            integ[i, 1] = _integrate(integ[i, 1], ey, dt, zone, lim)
            nu1 = gains[G_POS_KP] * ex + gains[G_POS_KD] * (targets[i, 4] - s[3])
            nu2 = gains[G_POS_KP] * ey + gains[G_POS_KD] * (targets[i, 5] - s[4])
            nu1 += gains[G_POS_KI] * integ[i, 0]
            nu2 += gains[G_POS_KI] * integ[i, 1]
        else:
            evx = targets[i, 4] - s[3]
            evy = targets[i, 5] - s[4]
            integ[i, 0] = _integrate(integ[i, 0], evx, dt, zone, lim)
            integ[i, 1] = _integrate(integ[i, 1], evy, dt, zone, lim)
            nu1 = gains[G_VEL_KP] * evx + gains[G_VEL_KI] * integ[i, 0]
            nu2 = gains[G_VEL_KP] * evy + gains[G_VEL_KI] * integ[i, 1]
        a1 = m * nu1
        a2 = m * nu2
        sp, cp = sin_cos(psi)
        phi_d = _clamp((sp * a1 - cp * a2 + C2) / C3, -tilt, tilt)  # (3.17)
        sd, cd = sin_cos(phi_d)
        den = C2 * sd + C3 * cd
        theta_d = _clamp((cp * a1 + sp * a2 - C1) / den, -tilt, tilt)  # (3.18)
        # ---- inner loop: linear control of the double integrators y_in'' = nu_in
        euler_rates_matrix(phi, theta, W)
        psid = W[2, 0] * p + W[2, 1] * q + W[2, 2] * r
        ez = targets[i, 2] - s[2]
        integ[i, 2] = _integrate(integ[i, 2], ez, dt, zone, lim)
        nu_psi = gains[G_YAW_KP] * _wrap(targets[i, 3] - psi) - gains[G_YAW_KD] * psid
        nu_z = gains[G_ALT_KP] * ez + gains[G_ALT_KD] * (targets[i, 6] - s[5])
        nu_z += gains[G_ALT_KI] * integ[i, 2]
        inner_loop(
            s, R, W, A_f, A_M, drag, params, gains, phi_d, theta_d, nu_psi, nu_z,
            Delta, drift, rhs, F, f_prev[i], out[i],
        )  # fmt: skip


@njit(cache=True, inline="always")
def inner_loop(
    s, R, W, A_f, A_M, drag, params, gains, phi_d, theta_d, nu_psi, nu_z,
    Delta, drift, rhs, F, f_prev, out,
):  # fmt: skip
    """The inner loop of Fig. 3.3 for one vehicle: rotor forces (N) from attitude targets.

    s (12,) state; R, W its rotation and Euler-rate matrices; A_f, A_M, drag from
    ``rotor_terms`` (full or nominal model). The roll and pitch controls are the PD laws
    nu = kp (angle_d - angle) - kd angle' towards phi_d, theta_d (rad); nu_psi (rad/s^2) and
    nu_z (m/s^2) are the caller's yaw and vertical controls. The decoupling (2.10)–(2.11),
    F = Delta^-1 (nu_in - drift), gives the forces, clipped to the rotor limits; where Delta is
    singular or a force is NaN the previous force is held. Delta, drift, rhs, F are (4, 4),
    (4,), (4,), (4,) scratch; f_prev (4,) the last forces, updated in place with out (4,).
    """
    p, q, r = s[9], s[10], s[11]
    phid = W[0, 0] * p + W[0, 1] * q + W[0, 2] * r
    thetad = W[1, 0] * p + W[1, 1] * q + W[1, 2] * r
    nu_phi = gains[G_ATT_KP] * (phi_d - s[6]) - gains[G_ATT_KD] * phid
    nu_theta = gains[G_ATT_KP] * (theta_d - s[7]) - gains[G_ATT_KD] * thetad
    # ---- decoupling matrix and drift, (2.11): y_in'' = drift + Delta F
    inner_decoupling(s, R, W, A_f, A_M, drag, params, Delta, drift)
    rhs[0] = nu_phi - drift[0]
    rhs[1] = nu_theta - drift[1]
    rhs[2] = nu_psi - drift[2]
    rhs[3] = nu_z - drift[3]
    if not solve4(Delta, rhs, F):
        for k in range(4):
            F[k] = f_prev[k]
    for k in range(4):
        f = F[k]
        if not (f == f):  # NaN guard: hold the previous force
            f = f_prev[k]
        f = _clamp(f, params[P_FMIN], params[P_FMAX])
        out[k] = f
        f_prev[k] = f


def _wind_estimate(wind_estimate, n):
    """A wind estimate as (n, 5, 3): None (still air), (3,) or (n, 3) uniform, or (n, 5, 3)."""
    if wind_estimate is None:
        return np.zeros((n, 5, 3))
    w = np.asarray(wind_estimate, dtype=np.float64)
    if w.ndim == 3:
        w = as_array(w, "wind_estimate", (n, 5, 3))
    else:
        w = as_array(w, "wind_estimate", (-1, 3))
        w = np.broadcast_to(w[:, None, :], (n, 5, 3))
    return np.ascontiguousarray(w)


class FeedbackLinearization:
    """The layered controller for a batch of ``n`` vehicles, with its integrators.

    >>> ctrl = FeedbackLinearization(QuadrotorParams(), aero=True)
    >>> forces = ctrl.waypoint(state, position=(0, 0, 1), dt=0.005, wind_estimate=(2, 2, 0))

    params : the vehicle model; gains : ``FLGains``; aero : compensate the aerodynamic loads with
    the wind estimate (True) or use the nominal model (False). ``wind_estimate`` is ``None``
    (still air), a uniform (3,) or (n, 3) wind, or (n, 5, 3) at the hubs and centre of mass
    (``dynamics.quadrotor.sample_wind`` gives the true one).
    """

    def __init__(
        self, params: QuadrotorParams | None = None, gains: FLGains | None = None, aero: bool = True
    ):
        self.params = params if params is not None else QuadrotorParams()
        self.gains = gains if gains is not None else FLGains()
        self.aero = bool(aero)
        self._p = self.params.as_array()
        self._g = self.gains.as_array()
        self._n = 0
        self._work = fl_workspace()
        self.reset(1)

    def reset(self, n: int = 1) -> None:
        """Zero the integrators and start from hover forces for ``n`` vehicles."""
        self._n = int(n)
        self.integrators = np.zeros((self._n, 3))
        self.last_forces = np.full((self._n, 4), self.params.hover_force)

    def _run(self, state, targets, mode, wind_estimate, dt):
        state = as_array(state, "state", (-1, STATE_DIM))
        if len(state) != self._n:
            self.reset(len(state))
        dt = positive(dt, "dt")
        wind = _wind_estimate(wind_estimate, len(state))
        out = np.empty((len(state), 4))
        fl_control(
            state,
            targets,
            mode,
            wind,
            self.aero,
            self._g,
            dt,
            self._p,
            self.integrators,
            self.last_forces,
            out,
            self._work,
        )
        return out

    def waypoint(self, state, position, yaw=0.0, *, dt, wind_estimate=None, velocity=None):
        """Rotor forces (n, 4) N that steer each vehicle to ``position`` (3,) or (n, 3) m."""
        n = len(np.atleast_2d(state))
        targets = np.zeros((n, 7))
        targets[:, :3] = as_array(position, "position", (-1, 3))
        targets[:, 3] = finite_scalar(yaw, "yaw")
        if velocity is not None:
            targets[:, 4:7] = as_array(velocity, "velocity", (-1, 3))
        return self._run(state, targets, MODE_WAYPOINT, wind_estimate, dt)

    def velocity(self, state, velocity_xy, altitude, yaw=0.0, *, dt, wind_estimate=None):
        """Rotor forces (n, 4) N tracking a planar velocity (n, 2) m/s at ``altitude`` m."""
        n = len(np.atleast_2d(state))
        targets = np.zeros((n, 7))
        targets[:, 4:6] = as_array(velocity_xy, "velocity_xy", (-1, 2))
        targets[:, 2] = np.broadcast_to(np.asarray(altitude, float), (n,))
        if not np.all(np.isfinite(targets[:, 2])):
            raise ValueError(f"altitude must be finite, got {altitude!r}")
        targets[:, 3] = finite_scalar(yaw, "yaw")
        return self._run(state, targets, MODE_VELOCITY, wind_estimate, dt)
