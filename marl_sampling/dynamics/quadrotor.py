"""The wind-aware 6-DOF quadrotor of section 3.1.1, (3.1)–(3.16).

State, ``(n, 12)`` per vehicle, inertial frame I (z up) and body frame B (b_z along the rotor
axes), 3-2-1 Euler angles (yaw psi, pitch theta, roll phi):

    x, y, z (m) | xdot, ydot, zdot (m/s, inertial) | phi, theta, psi (rad) | p, q, r (rad/s, body)

Control: the four rotor forces F_k (N), the "thrust applied to the air mass" of (3.3).

Rotors, as docs/ARCHITECTURE.md reads (3.10)–(3.13): r_1/G = (L, 0, -d), r_2/G = (-L, 0, -d),
r_3/G = (0, L, -d), r_4/G = (0, -L, -d); rotors 1 and 2 spin opposite to 3 and 4.

Per rotor k, with the wind w evaluated at the hub (whose velocity includes omega x r_k/G):

* relative wind in B, the air velocity seen by the rotor, as in (2.26):
  v_rel,k = (u_k, v_k, w_k) = R^T (w(hub_k) - xdot) - omega x r_k/G;
* flap angle alpha_k = k_f sqrt(u_k^2 + v_k^2) and thrust direction (3.1):
  (u_bar sin alpha, v_bar sin alpha, cos alpha);
* induced velocity (3.2) and thrust (3.3), see "Thrust" below;
* drag (3.4) at G: D = C_D |v_rel,G| v_rel,G (it pushes along the relative air, (3.6)–(3.8));
* translation (3.9): m a = R (sum_k T_k + D) - m g e_z;
* rotation (3.10) in vector form: I omega_dot = -omega x I omega + sum_k r_k/G x T_k + M_z e_z,
  M_z = c_m (F_1 + F_2 - F_3 - F_4) (the printed ``c_m sum F_k`` of (3.13) cannot balance at
  hover; the text's counter-rotating pairs give these signs);
* Euler kinematics (3.14)–(3.16).

Thrust. Let V_c,k = -w_k be the rotor's climb speed relative to the air and mu_k^2 = u_k^2 + v_k^2.
With z up, the relative-wind convention above and the text's words ("the rotor loses thrust when
it is in climb and gains thrust in horizontal translation"; momentum theory holds "when
w_k <= 0 or w_k > 2 v_h"), the inflow term of (3.2)–(3.3) is v_i + V_c (the printed "+ w_k" is
for a downward axis). Momentum theory (3.2) is then

    v_i^2 ((v_i + V_c)^2 + mu^2) = v_h^4,

whose positive root is unique for V_c >= 0 (found by Newton from the axial solution, which
bounds it from above and converges monotonically). The thrust is the momentum-theory power
balance T (v_i + V_c) = F v_h, i.e. T_k = F_k v_h / (v_i,k + V_c,k): the printed numerator v_i of
(3.3) would make the thrust independent of horizontal speed, contradicting the induced-thrust
effect the section sets out to model; both forms agree in hover (T = F).

Descent and the vortex-ring state. For V_c < 0 (descent) momentum theory fails (VRS for
-2 v_h < V_c < 0, windmill brake state below), and the text notes that "the thrust tends not to
vary greatly in descent". The model therefore holds the axial inflow at its level-flight value:
V_c is replaced by max(V_c, 0). Thrust and induced velocity are continuous (their slope in V_c
jumps at 0) and bounded in every descent, so a fleet flying through the VRS region never
produces NaN; what is not modelled is the thrust fluctuation of a real rotor in VRS.

The numba kernels below are the model; a plain NumPy twin in ``tests/twins/quadrotor.py``
checks them. Speed: the RK4 kernel evaluates the wind of a ``KernelWind`` inside numba, in one
call for all vehicles; other wind fields are called from Python at every RK4 stage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from marl_sampling._validation import as_array, finite_scalar, positive
from marl_sampling._vecmath import sin_cos
from marl_sampling.wind.base import check_wind_output, spec_of
from marl_sampling.wind.kernel import new_memo, wind_batch, wind_batch_memo, wind_into
from marl_sampling.wind.turbulence import no_gust_table

GRAVITY = 9.81  # m/s^2
AIR_DENSITY = 1.225  # kg/m^3, sea level ISA
STATE_DIM = 12
STATE_NAMES = ("x", "y", "z", "xdot", "ydot", "zdot", "phi", "theta", "psi", "p", "q", "r")
POINTS_PER_VEHICLE = 5  # four rotor hubs, then the centre of mass

# Indices into the flat parameter array that the kernels read (QuadrotorParams.as_array()).
P_MASS, P_G, P_L, P_D, P_IX, P_IY, P_IZ, P_KF, P_CD, P_CM, P_VH, P_RADIUS, P_FMIN, P_FMAX = range(
    14
)
N_PARAMS = 14


@dataclass(frozen=True)
class QuadrotorParams:
    """Physical parameters of a Pelican-class quadrotor (the vehicle of the experiments in 3.3.3).

    mass : kg. 1.65, the AscTec Pelican's typical take-off mass with a small payload (assumed).
    arm_length : L, m, hub to centre of mass in the body xy plane. 0.21 (Pelican arm).
    rotor_offset : d, m, of r_k/G = (+-L, 0, -d): the hubs lie d below G (negative: above).
        0.03 (assumed).
    inertia : (I_x, I_y, I_z), kg m^2. (0.0347, 0.0347, 0.0977), Pelican figures reported in the
        system-identification literature (assumed here).
    flap_constant : k_f, rad per m/s of in-plane relative wind. 0.004 (assumed: about one degree of
        flap at 4.4 m/s, the "order of one degree in moderate relative wind" of 3.1.1).
    drag_coefficient : C_D of (3.4), N/(m/s)^2. 0.03 (assumed: 0.5 rho C_d A with C_d ~ 1,
        A ~ 0.05 m^2).
    moment_coefficient : c_m of (3.13), N m per N of rotor force. 0.016 (assumed, typical of
        10-inch propellers).
    hover_induced_velocity : v_h, m/s. ``None`` (default): momentum theory at hover,
        sqrt(m g / (8 rho pi R^2)), 5.71 m/s for the defaults.
    rotor_radius : R, m. 0.127 (10-inch propellers).
    force_min, force_max : rotor force limits F_k in N. 0 and 9.0 (assumed: about 2.2 times the
        hover force, a thrust-to-weight ratio of 2.2).
    gravity : m/s^2. 9.81.
    """

    mass: float = 1.65
    arm_length: float = 0.21
    rotor_offset: float = 0.03
    inertia: tuple = (0.0347, 0.0347, 0.0977)
    flap_constant: float = 0.004
    drag_coefficient: float = 0.03
    moment_coefficient: float = 0.016
    hover_induced_velocity: float | None = None
    rotor_radius: float = 0.127
    force_min: float = 0.0
    force_max: float = 9.0
    gravity: float = GRAVITY

    def __post_init__(self):
        positive(self.mass, "QuadrotorParams.mass")
        positive(self.arm_length, "QuadrotorParams.arm_length")
        finite_scalar(self.rotor_offset, "QuadrotorParams.rotor_offset")
        inertia = tuple(float(v) for v in np.ravel(self.inertia))
        if len(inertia) != 3:
            raise ValueError(
                f"QuadrotorParams.inertia must be (I_x, I_y, I_z), got {self.inertia!r}"
            )
        for name, v in zip(("I_x", "I_y", "I_z"), inertia):
            positive(v, f"QuadrotorParams.inertia {name}")
        object.__setattr__(self, "inertia", inertia)
        for name in ("flap_constant", "drag_coefficient", "force_min"):
            v = finite_scalar(getattr(self, name), f"QuadrotorParams.{name}")
            if v < 0:
                raise ValueError(f"QuadrotorParams.{name} must be non-negative, got {v!r}")
        finite_scalar(self.moment_coefficient, "QuadrotorParams.moment_coefficient")
        positive(self.rotor_radius, "QuadrotorParams.rotor_radius")
        positive(self.gravity, "QuadrotorParams.gravity")
        positive(self.force_max, "QuadrotorParams.force_max")
        if self.force_max <= self.force_min:
            raise ValueError(
                f"QuadrotorParams.force_max ({self.force_max}) must exceed "
                f"force_min ({self.force_min})"
            )
        if self.force_max * 4 <= self.mass * self.gravity:
            raise ValueError(
                f"QuadrotorParams.force_max = {self.force_max} N cannot lift mass {self.mass} kg"
            )
        if self.hover_induced_velocity is None:
            area = math.pi * self.rotor_radius**2
            vh = math.sqrt(self.mass * self.gravity / (8.0 * AIR_DENSITY * area))
            object.__setattr__(self, "hover_induced_velocity", vh)
        else:
            positive(self.hover_induced_velocity, "QuadrotorParams.hover_induced_velocity")

    @property
    def hover_force(self) -> float:
        """F_k in hover, m g / 4 (N)."""
        return self.mass * self.gravity / 4.0

    @property
    def rotor_positions(self) -> np.ndarray:
        """r_k/G in the body frame, (4, 3) m."""
        L, d = self.arm_length, self.rotor_offset
        return np.array([[L, 0.0, -d], [-L, 0.0, -d], [0.0, L, -d], [0.0, -L, -d]])

    def as_array(self) -> np.ndarray:
        """The flat float64 parameter array the kernels read (indices ``P_*``)."""
        a = np.empty(N_PARAMS)
        a[P_MASS], a[P_G], a[P_L], a[P_D] = (
            self.mass,
            self.gravity,
            self.arm_length,
            self.rotor_offset,
        )
        a[P_IX], a[P_IY], a[P_IZ] = self.inertia
        a[P_KF], a[P_CD], a[P_CM] = (
            self.flap_constant,
            self.drag_coefficient,
            self.moment_coefficient,
        )
        a[P_VH], a[P_RADIUS] = self.hover_induced_velocity, self.rotor_radius
        a[P_FMIN], a[P_FMAX] = self.force_min, self.force_max
        return a


# ----------------------------------------------------------------------------- kernels


@njit(cache=True, inline="always")
def rotation_matrix(phi, theta, psi, R):
    """Fill R with ^I R^B of (3.5) (body to inertial, 3-2-1 Euler angles)."""
    sf, cf = sin_cos(phi)
    st, ct = sin_cos(theta)
    sp, cp = sin_cos(psi)
    rotation_from_trig(sf, cf, st, ct, sp, cp, R)


@njit(cache=True, inline="always")
def oriented(s, R):
    """Fill R with the rotation matrix of the state s (12,) and return (sin phi, cos phi,
    sin theta, cos theta), which the Euler kinematics (3.14)–(3.16) reuse."""
    sf, cf = sin_cos(s[6])
    st, ct = sin_cos(s[7])
    sp, cp = sin_cos(s[8])
    rotation_from_trig(sf, cf, st, ct, sp, cp, R)
    return sf, cf, st, ct


@njit(cache=True, inline="always")
def rotation_from_trig(sf, cf, st, ct, sp, cp, R):
    """``rotation_matrix`` from the sines and cosines of phi, theta and psi."""
    R[0, 0] = ct * cp
    R[0, 1] = sf * st * cp - cf * sp
    R[0, 2] = cf * st * cp + sf * sp
    R[1, 0] = ct * sp
    R[1, 1] = sf * st * sp + cf * cp
    R[1, 2] = cf * st * sp - sf * cp
    R[2, 0] = -st
    R[2, 1] = sf * ct
    R[2, 2] = cf * ct


@njit(cache=True)
def rotor_position(k, params):
    """r_k/G (body frame, m) of rotor k = 0..3, as a tuple (x, y, z)."""
    L = params[P_L]
    d = params[P_D]
    if k == 0:
        return L, 0.0, -d
    if k == 1:
        return -L, 0.0, -d
    if k == 2:
        return 0.0, L, -d
    return 0.0, -L, -d


@njit(cache=True)
def hub_position(s, R, k, params, out):
    """Fill out (3,) with the inertial position (m) of rotor k's hub: x + R r_k/G, for the
    state s (12,) and its rotation matrix R (3, 3)."""
    r0, r1, r2 = rotor_position(k, params)
    for a in range(3):
        out[a] = s[a] + R[a, 0] * r0 + R[a, 1] * r1 + R[a, 2] * r2


@njit(cache=True)
def rotor_spin(k):
    """Sign of rotor k's reaction torque about b_z: rotors 1, 2 against 3, 4."""
    return 1.0 if k < 2 else -1.0


@njit(cache=True, inline="always")
def _induced_start(vh, mu, vc):
    """``induced_velocity``'s start: (v, done), done when v is already the root (mu = 0)."""
    v = -0.5 * vc + math.sqrt(0.25 * vc * vc + vh * vh)
    if mu == 0.0:
        return v, True
    vh4 = vh * vh * vh * vh
    mu2 = mu * mu
    den = mu2 + math.sqrt(mu2 * mu2 + 4.0 * vh4)
    level = math.sqrt(2.0 * vh4 / den) if den > 0.0 else 0.0
    if 0.0 < level < v:  # a level root that underflowed to 0 would end Newton at v = 0
        v = level
    return v, False


@njit(cache=True, inline="always")
def _induced_newton(v, vc, mu2, vh4):
    """One Newton step of ``induced_velocity``: (v, done); done once the step is below
    1e-15 v, or when v = 0 (the axial root underflowed, a climb of ~1e8 m/s: no step)."""
    a = v + vc
    g = v * v * (a * a + mu2) - vh4
    dg = 2.0 * v * (a * a + mu2) + 2.0 * v * v * a
    if dg == 0.0:
        return v, True
    step = g / dg
    v -= step
    return v, abs(step) <= 1e-15 * v


@njit(cache=True)
def induced_velocity(vh, mu, climb):
    """Root v_i > 0 of v_i^2 ((v_i + V_c)^2 + mu^2) = v_h^4, with V_c = max(climb, 0) (3.2).

    Newton from an upper bound of the root, the smaller of the axial root (mu = 0) and the
    root at V_c = 0, v^2 = 2 v_h^4 / (mu^2 + sqrt(mu^4 + 4 v_h^4)) (the quadratic in v^2 of
    level flight, so at V_c = 0 the start is the root to rounding and one step confirms it); the
    function is convex and increasing for v_i > 0 when V_c >= 0, so the iterates decrease
    monotonically to the root (at most 50 steps). Never divides by zero (an axial root that
    rounds to 0 is returned as it is). ``rotor_terms`` runs the same steps for its four rotors
    side by side (``_induced_start``, ``_induced_newton``).
    """
    vc = climb if climb > 0.0 else 0.0
    v, done = _induced_start(vh, mu, vc)
    mu2 = mu * mu
    vh4 = vh * vh * vh * vh
    for _ in range(50):
        if done:
            break
        v, done = _induced_newton(v, vc, mu2, vh4)
    return v


@njit(cache=True)
def sample_points(state, params, points):
    """Fill ``points`` (n*5, 3) with each vehicle's four rotor hubs, then its centre of mass (m)."""
    R = np.empty((3, 3))
    for i in range(state.shape[0]):
        rotation_matrix(state[i, 6], state[i, 7], state[i, 8], R)
        _vehicle_points(state[i], R, params, points[POINTS_PER_VEHICLE * i :])


@njit(cache=True, inline="always")
def _vehicle_points(s, R, params, points):
    """Rows 0..4 of points: the four hubs of the vehicle in state s (rotation R), then G."""
    for k in range(4):
        hub_position(s, R, k, params, points[k])
    for a in range(3):
        points[4, a] = s[a]


@njit(cache=True)
def rotor_terms(s, R, wind5, params, aero, A_f, A_M, drag, vi):
    """Forces and moments of one vehicle that are linear in the rotor forces F, (3.1)–(3.13).

    s : (12,) state; R : (3, 3) its rotation matrix; wind5 : (5, 3) inertial wind (m/s) at the
    four hubs and at G. On return, body force = A_f @ F + drag (N) and body moment = A_M @ F (N m)
    for F the (4,) rotor forces; vi : (4,) induced velocities (m/s). ``aero=False`` is the nominal
    model: no flapping, no thrust change, no drag (T_k = F_k along b_z).
    """
    vh = params[P_VH]
    kf = params[P_KF]
    cm = params[P_CM]
    p, q, rr = s[9], s[10], s[11]
    if aero:
        # The four rotors' induced-velocity solves side by side (their Newton steps are
        # latency bound; interleaved, the CPU overlaps them): A_f holds (u, v, w) of rotor k in
        # column k and A_M (mu, V_c, done) until the loop below writes the forces over them;
        # each rotor takes exactly the steps of ``induced_velocity``.
        vh4 = vh * vh * vh * vh
        for k in range(4):
            r0, r1, r2 = rotor_position(k, params)
            # air relative to the hub, inertial: w - v; in body: R^T (w - v) - omega x r
            dx = wind5[k, 0] - s[3]
            dy = wind5[k, 1] - s[4]
            dz = wind5[k, 2] - s[5]
            u = R[0, 0] * dx + R[1, 0] * dy + R[2, 0] * dz - (q * r2 - rr * r1)
            v = R[0, 1] * dx + R[1, 1] * dy + R[2, 1] * dz - (rr * r0 - p * r2)
            w = R[0, 2] * dx + R[1, 2] * dy + R[2, 2] * dz - (p * r1 - q * r0)
            mu = math.sqrt(u * u + v * v)
            vc = -w if -w > 0.0 else 0.0
            vi[k], done = _induced_start(vh, mu, vc)
            A_f[0, k], A_f[1, k], A_f[2, k] = u, v, w
            A_M[0, k], A_M[1, k], A_M[2, k] = mu, vc, 1.0 if done else 0.0
        for _ in range(50):
            busy = False
            for k in range(4):
                if A_M[2, k] == 0.0:
                    mu = A_M[0, k]
                    vi[k], done = _induced_newton(vi[k], A_M[1, k], mu * mu, vh4)
                    if done:
                        A_M[2, k] = 1.0
                    else:
                        busy = True
            if not busy:
                break
    for k in range(4):
        r0, r1, r2 = rotor_position(k, params)
        if aero:
            u, v, w, mu = A_f[0, k], A_f[1, k], A_f[2, k], A_M[0, k]
            climb = -w if w < 0.0 else 0.0
            eta = vh / (vi[k] + climb)  # T_k / F_k, (3.3) as power balance
            alpha = kf * mu
            sa, ca = sin_cos(alpha)
            if mu > 0.0:
                tx = u / mu * sa
                ty = v / mu * sa
            else:
                tx = 0.0
                ty = 0.0
            tz = ca
        else:
            vi[k] = vh
            eta = 1.0
            tx = 0.0
            ty = 0.0
            tz = 1.0
        fx, fy, fz = eta * tx, eta * ty, eta * tz  # (3.1) per unit F_k
        A_f[0, k] = fx
        A_f[1, k] = fy
        A_f[2, k] = fz
        A_M[0, k] = r1 * fz - r2 * fy
        A_M[1, k] = r2 * fx - r0 * fz
        A_M[2, k] = r0 * fy - r1 * fx + cm * rotor_spin(k)
    drag[0] = 0.0
    drag[1] = 0.0
    drag[2] = 0.0
    if aero:
        dx = wind5[4, 0] - s[3]
        dy = wind5[4, 1] - s[4]
        dz = wind5[4, 2] - s[5]
        ub = R[0, 0] * dx + R[1, 0] * dy + R[2, 0] * dz
        vb = R[0, 1] * dx + R[1, 1] * dy + R[2, 1] * dz
        wb = R[0, 2] * dx + R[1, 2] * dy + R[2, 2] * dz
        c = params[P_CD] * math.sqrt(ub * ub + vb * vb + wb * wb)  # (3.4)
        drag[0] = c * ub
        drag[1] = c * vb
        drag[2] = c * wb


@njit(cache=True)
def euler_rates_matrix(phi, theta, W):
    """Fill W with the map from body rates (p, q, r) to Euler rates, (3.14)–(3.16)."""
    sf, cf = sin_cos(phi)
    st, ct = sin_cos(theta)
    tt = st / ct
    sec = 1.0 / ct
    W[0, 0] = 1.0
    W[0, 1] = sf * tt
    W[0, 2] = cf * tt
    W[1, 0] = 0.0
    W[1, 1] = cf
    W[1, 2] = -sf
    W[2, 0] = 0.0
    W[2, 1] = sf * sec
    W[2, 2] = cf * sec


# rotor_terms inlined where it is hot (the RK4 stages, through vehicle_derivs), so that those
# loops call no compiled function and numba drops their reference counts (``rk4_into``); the
# controllers call the plain one, which compiles faster
_rotor_terms_inline = njit(cache=True, inline="always")(rotor_terms.py_func)


@njit(cache=True, inline="always")
def vehicle_derivs(s, f, wind5, R, trig, params, A_f, A_M, drag, vi, out):
    """d(state)/dt of one vehicle: state s (12,), rotor forces f (4,) N, the inertial wind
    wind5 (5, 3) m/s at its four hubs and G, R (3, 3) its rotation matrix and trig its
    (sin phi, cos phi, sin theta, cos theta) (``oriented``); A_f, A_M, drag, vi the
    ``rotor_terms`` scratch; out (12,)."""
    m = params[P_MASS]
    g = params[P_G]
    Ix, Iy, Iz = params[P_IX], params[P_IY], params[P_IZ]
    p, q, r = s[9], s[10], s[11]
    _rotor_terms_inline(s, R, wind5, params, True, A_f, A_M, drag, vi)
    fb0, fb1, fb2 = drag[0], drag[1], drag[2]
    mb0 = 0.0
    mb1 = 0.0
    mb2 = 0.0
    for k in range(4):
        F = f[k]
        fb0 += A_f[0, k] * F
        fb1 += A_f[1, k] * F
        fb2 += A_f[2, k] * F
        mb0 += A_M[0, k] * F
        mb1 += A_M[1, k] * F
        mb2 += A_M[2, k] * F
    out[0] = s[3]
    out[1] = s[4]
    out[2] = s[5]
    out[3] = (R[0, 0] * fb0 + R[0, 1] * fb1 + R[0, 2] * fb2) / m  # (3.9)
    out[4] = (R[1, 0] * fb0 + R[1, 1] * fb1 + R[1, 2] * fb2) / m
    out[5] = (R[2, 0] * fb0 + R[2, 1] * fb1 + R[2, 2] * fb2) / m - g
    sf, cf, st, ct = trig
    tt = st / ct
    out[6] = p + q * sf * tt + r * cf * tt  # (3.14)
    out[7] = q * cf - r * sf  # (3.15)
    out[8] = (q * sf + r * cf) / ct  # (3.16)
    out[9] = (mb0 - (Iz - Iy) * q * r) / Ix  # (3.10)
    out[10] = (mb1 - (Ix - Iz) * r * p) / Iy
    out[11] = (mb2 - (Iy - Ix) * p * q) / Iz


@njit(cache=True)
def derivs_from_wind(state, forces, winds, params, out):
    """d(state)/dt for every vehicle, given the wind at its five sample points (m/s)."""
    R = np.empty((3, 3))
    A_f = np.empty((3, 4))
    A_M = np.empty((3, 4))
    drag = np.empty(3)
    vi = np.empty(4)
    for i in range(state.shape[0]):
        s = state[i]
        trig = oriented(s, R)
        j = POINTS_PER_VEHICLE * i
        vehicle_derivs(s, forces[i], winds[j : j + POINTS_PER_VEHICLE], R, trig, params, A_f,
                       A_M, drag, vi, out[i])  # fmt: skip


# what ``upset`` finds in a vehicle's state
UPSET_NONE, UPSET_NON_FINITE, UPSET_FLIP = range(3)


@njit(cache=True, inline="always")
def upset(s):
    """Whether the state s (12,) has left the model: UPSET_NON_FINITE (a value is not finite),
    UPSET_FLIP (|phi| or |theta| at or past pi/2, where the 3-2-1 Euler angles of (3.14)–(3.16)
    are singular) or UPSET_NONE. The fleet's crash rule and the single vehicle's events."""
    for a in range(STATE_DIM):
        if not math.isfinite(s[a]):
            return UPSET_NON_FINITE
    if abs(s[6]) >= 0.5 * math.pi or abs(s[7]) >= 0.5 * math.pi:
        return UPSET_FLIP
    return UPSET_NONE


@njit(cache=True)
def vehicle_owners(n):
    """Owner id of each sample point: vehicle i owns points 5i .. 5i+4."""
    owners = np.empty(n * POINTS_PER_VEHICLE, np.int64)
    for i in range(n):
        for k in range(POINTS_PER_VEHICLE):
            owners[POINTS_PER_VEHICLE * i + k] = i
    return owners


@njit(cache=True)
def rk4_workspace(n):
    """The scratch of ``rk4_into`` for n vehicles: (stages (5, n, 12), points (5n, 3), winds
    (5n, 3), rotations (n, 3, 3), A_f (3, 4), A_M (3, 4), drag (3,), vi (4,), the attitudes'
    sines and cosines (n, 4)). Allocate it once for a caller that steps often."""
    return (
        np.empty((5, n, STATE_DIM)),
        np.empty((n * POINTS_PER_VEHICLE, 3)),
        np.empty((n * POINTS_PER_VEHICLE, 3)),
        np.empty((n, 3, 3)),
        np.empty((3, 4)),
        np.empty((3, 4)),
        np.empty(3),
        np.empty(4),
        np.empty((n, 4)),
    )


@njit(cache=True, error_model="numpy")
def _stage_points(state, params, Rs, trig, points):
    """Rotations Rs (n, 3, 3), their (sin phi, cos phi, sin theta, cos theta) trig (n, 4) and
    the five sample points (``_vehicle_points``) of every vehicle.

    The stage is split around the wind's call so that these two loops call no other compiled
    function: numba then drops the reference counting of their arrays (an atomic operation for
    each array argument and view; about half of an RK4 step's time when it was one function)."""
    for i in range(state.shape[0]):
        s = state[i]
        trig[i, 0], trig[i, 1], trig[i, 2], trig[i, 3] = oriented(s, Rs[i])
        _vehicle_points(s, Rs[i], params, points[POINTS_PER_VEHICLE * i :])


@njit(cache=True, error_model="numpy")
def _stage_derivs(state, forces, winds, Rs, trig, params, A_f, A_M, drag, vi, K, j):
    """``vehicle_derivs`` of every vehicle into K[j] (n, 12), given the winds at its sample
    points."""
    for i in range(state.shape[0]):
        p = POINTS_PER_VEHICLE * i
        tr = (trig[i, 0], trig[i, 1], trig[i, 2], trig[i, 3])
        vehicle_derivs(state[i], forces[i], winds[p : p + POINTS_PER_VEHICLE], Rs[i], tr,
                       params, A_f, A_M, drag, vi, K[j, i])  # fmt: skip


@njit(cache=True, error_model="numpy")
def _rk4_combine(state, K, j, c, out):
    """out = state + c K[j] (j < 4), or the RK4 sum state + c (k1 + 2 k2 + 2 k3 + k4) (j = 4)."""
    for i in range(state.shape[0]):
        for a in range(STATE_DIM):
            if j < 4:
                out[i, a] = state[i, a] + c * K[j, i, a]
            else:
                out[i, a] = state[i, a] + c * (
                    K[0, i, a] + 2.0 * K[1, i, a] + 2.0 * K[2, i, a] + K[3, i, a]
                )


@njit(cache=True, inline="always")
def _stage_time(t, dt, j):
    """The time of RK4 stage j (0..3) of a step of dt from t."""
    return t if j == 0 else (t + dt if j == 3 else t + 0.5 * dt)


@njit(cache=True, inline="always")
def _rk4_advance(state, K, j, dt, out):
    """After stage j: the next stage's state into K[4] (j < 3), or the step's into out (j = 3)."""
    if j < 3:
        _rk4_combine(state, K, j, dt if j == 2 else 0.5 * dt, K[4])
    else:
        _rk4_combine(state, K, j + 1, dt / 6.0, out)  # j + 1 = 4, typed as j: one compile


@njit(cache=True, _nrt=False)
def rk4_into(state, forces, codes, offsets, wparams, owners, t, dt, params, ws, memo, gusts,
             out):  # fmt: skip
    """One classical RK4 step of every vehicle, rotor forces held over the step, into out.

    ws from ``rk4_workspace``; memo the gust memo of the wind (``new_memo``, ``wind_batch_memo``)
    and gusts its gust table (``wind.turbulence.gust_table``, or ``no_gust_table()``): a
    caller stepping one wind field keeps the memo from step to step (the gust at a step's end
    time is the next step's start), and clears it when the field changes. Nothing is allocated.

    Speed: numba counts the references of every array that is alive across a call to a compiled
    function it has not inlined (an atomic operation at each end, about half of an RK4 step's
    time when the step was one function): each such call can raise, and llvmlite's pruning pass
    keeps the counts across an exit that is not a raise (and gives up in a large function).
    Each stage is therefore two small loops that call nothing (``_stage_points``,
    ``_stage_derivs``, compiled with ``error_model="numpy"``: their own counts are dropped)
    around the wind's call, and the workspace is unpacked once, before the stage loop.
    """
    K, points, winds, Rs, A_f, A_M, drag, vi, trig = ws
    for j in range(4):
        x = state if j == 0 else K[4]
        _stage_points(x, params, Rs, trig, points)
        wind_batch_memo(codes, offsets, wparams, points, owners, _stage_time(t, dt, j), winds,
                        memo, gusts)  # fmt: skip
        _stage_derivs(x, forces, winds, Rs, trig, params, A_f, A_M, drag, vi, K, j)
        _rk4_advance(state, K, j, dt, out)


@njit(cache=True, error_model="numpy", _nrt=False)
def rk4_time_only(state, forces, codes, offsets, wparams, owners, t, dt, params, ws, memo, gusts,
                  out):  # fmt: skip
    """``rk4_into`` for a wind of the kinds that do not depend on the point (uniform, Dryden
    gusts; the others are left out): the same arithmetic, with the stage loops and the wind
    (``wind.kernel.wind_into``) inlined and compiled without numba's reference counting, which
    saves the calls' argument passing (about 15% of ``envs.quadrotor_wind``'s step).

    Compile time: numba's inliner copies a callee's IR (with everything inlined into it) at each
    level it is inlined through, so the stages are inlined here one level deep (the loops of
    ``_stage_points`` and ``_stage_derivs`` written out) and the callers call this kernel once
    per RK4 step (inlined into the env's whole step the stages took a minute of its first
    compile)."""
    K, points, winds, Rs, A_f, A_M, drag, vi, trig = ws
    for j in range(4):
        x = state if j == 0 else K[4]
        for i in range(x.shape[0]):
            s = x[i]
            trig[i, 0], trig[i, 1], trig[i, 2], trig[i, 3] = oriented(s, Rs[i])
            _vehicle_points(s, Rs[i], params, points[POINTS_PER_VEHICLE * i :])
        wind_into(codes, offsets, wparams, points, owners, _stage_time(t, dt, j), winds, memo,
                  gusts, False)  # fmt: skip
        for i in range(x.shape[0]):
            p = POINTS_PER_VEHICLE * i
            tr = (trig[i, 0], trig[i, 1], trig[i, 2], trig[i, 3])
            vehicle_derivs(x[i], forces[i], winds[p : p + POINTS_PER_VEHICLE], Rs[i], tr,
                           params, A_f, A_M, drag, vi, K[j, i])  # fmt: skip
        _rk4_advance(state, K, j, dt, out)


@njit(cache=True)
def rk4_kernel(state, forces, codes, offsets, wparams, owners, t, dt, params, out):
    """One classical RK4 step of every vehicle, rotor forces held over the step (``rk4_into``
    with a workspace of its own)."""
    ws = rk4_workspace(state.shape[0])
    rk4_into(state, forces, codes, offsets, wparams, owners, t, dt, params, ws,
             new_memo(codes.shape[0]), no_gust_table(), out)  # fmt: skip


# ----------------------------------------------------------------------------- public API


def _check_inputs(state, rotor_forces, params):
    if not isinstance(params, QuadrotorParams):
        raise ValueError(f"params must be a QuadrotorParams, got {type(params).__name__}")
    state = as_array(state, "state", (-1, STATE_DIM))
    forces = as_array(rotor_forces, "rotor_forces", (-1, 4))
    if len(forces) != len(state):
        raise ValueError(f"rotor_forces has {len(forces)} rows for {len(state)} vehicles")
    if np.any(np.abs(state[:, 7]) >= 0.5 * math.pi):
        i = int(np.argmax(np.abs(state[:, 7]) >= 0.5 * math.pi))
        raise ValueError(
            f"state[{i}] has pitch theta = {state[i, 7]:.4g} rad: the 3-2-1 Euler angles are "
            "singular at |theta| = pi/2 (the fleet reports such a vehicle as crashed)"
        )
    return state, forces


def sample_wind(state, wind_field, t, params: QuadrotorParams) -> np.ndarray:
    """Inertial wind (m/s) at each vehicle's four hubs and centre of mass, ``(n, 5, 3)``."""
    state = as_array(state, "state", (-1, STATE_DIM))
    n = len(state)
    points = np.empty((n * POINTS_PER_VEHICLE, 3))
    sample_points(state, params.as_array(), points)
    winds = _wind_at(points, wind_field, t, n)
    return winds.reshape(n, POINTS_PER_VEHICLE, 3)


def _wind_at(points, wind_field, t, n):
    if wind_field is None:
        return np.zeros_like(points)
    spec = spec_of(wind_field)
    if spec is not None:
        winds = np.empty_like(points)
        wind_batch(
            spec.codes, spec.offsets, spec.params, points, vehicle_owners(n), float(t), winds
        )
    else:
        winds = np.asarray(wind_field.velocity(points, t), dtype=np.float64)
        if winds.shape != points.shape:
            raise ValueError(
                f"wind field {type(wind_field).__name__} returned shape {winds.shape} "
                f"for {points.shape} points"
            )
    return check_wind_output(winds, wind_field)


def quadrotor_derivatives(
    state, rotor_forces, wind_field, t, params: QuadrotorParams
) -> np.ndarray:
    """d(state)/dt of a batch of vehicles, (3.1)–(3.16).

    state : (n, 12) or (12,), ordered as ``STATE_NAMES``. rotor_forces : (n, 4) N.
    wind_field : any wind field (``velocity(points, t)``) or ``None`` for still air. t : s.
    Returns (n, 12). Raises ``ValueError`` for wrong shapes, non-finite values, a pitch at the
    Euler singularity, or a wind field that returns NaN.
    """
    state, forces = _check_inputs(state, rotor_forces, params)
    t = finite_scalar(t, "t")
    n = len(state)
    p = params.as_array()
    points = np.empty((n * POINTS_PER_VEHICLE, 3))
    sample_points(state, p, points)
    winds = _wind_at(points, wind_field, t, n)
    out = np.empty_like(state)
    derivs_from_wind(state, forces, winds, p, out)
    return out


def rk4_step(state, rotor_forces, wind_field, t, dt, params: QuadrotorParams) -> np.ndarray:
    """State after one RK4 step of ``dt`` s with the rotor forces held (zero-order hold).

    A ``KernelWind`` (or a sum of them, or ``None``) runs entirely in numba; any other wind field is
    called from Python at each of the four stages.
    """
    state, forces = _check_inputs(state, rotor_forces, params)
    t = finite_scalar(t, "t")
    dt = positive(dt, "dt")
    p = params.as_array()
    spec = spec_of(wind_field)
    if spec is not None:
        out = np.empty_like(state)
        owners = vehicle_owners(len(state))
        rk4_kernel(state, forces, spec.codes, spec.offsets, spec.params, owners, t, dt, p, out)
        return _check_finite_step(out)

    def f(x, tau):
        return quadrotor_derivatives(x, forces, wind_field, tau, params)

    k1 = f(state, t)
    k2 = f(state + 0.5 * dt * k1, t + 0.5 * dt)
    k3 = f(state + 0.5 * dt * k2, t + 0.5 * dt)
    k4 = f(state + dt * k3, t + dt)
    return _check_finite_step(state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4))


def _check_finite_step(out):
    if not np.all(np.isfinite(out)):
        i = int(np.argwhere(~np.isfinite(out))[0, 0])
        raise ValueError(f"RK4 step gave vehicle {i} a non-finite state (reduce dt or the forces)")
    return out


def hover_state(position=(0.0, 0.0, 1.0), yaw: float = 0.0) -> np.ndarray:
    """A (12,) state at rest at ``position`` (m) with heading ``yaw`` (rad)."""
    s = np.zeros(STATE_DIM)
    s[:3] = as_array(position, "position", (3,))
    s[8] = finite_scalar(yaw, "yaw")
    return s
