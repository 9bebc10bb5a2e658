"""Attitude autopilot: rotor forces from roll, pitch, body yaw-rate and collective-thrust commands.

The vehicle's control abstraction between a policy and the rotors (RotorPy's "collective thrust
and attitude" command): the inner loop of the layered controller of 3.1.2 (Fig. 3.3,
``control.feedback_linearization.inner_loop``) on the *nominal* model, an autopilot that knows
nothing of the wind (the wind acts only through the physics). ``quadrotor_wind_v0``'s
``action_mode="attitude"`` flies it at every physics step.

* Roll and pitch: the inner loop's PD laws towards phi_d and theta_d (``FLGains`` attitude_kp,
  attitude_kd).
* Yaw: the body rate law r' = k (r_d - r), k = ``FLGains.yaw_kd``, limited to half the yaw
  authority left at the collective thrust T_c, 2 c_m min(T_c/4 - F_min, F_max - T_c/4) / I_z, so
  that yaw never takes the rotors from roll and pitch, handed to the decoupling as the psi'' it
  implies (from r = -sin(phi) theta' + cos(phi) cos(theta) psi'). A body rate is commanded, not
  the Euler psi' of the inner loop's output, because holding psi' = 0 while rolling and pitching
  asks for yaw moments the small c_m cannot give.
* Thrust: the vertical row of (2.10) asked for nu_z = cos(phi) cos(theta) T_c / m - g, which
  makes the nominal thrust sum_k F_k = T_c exactly (before the rotor limits).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from marl_sampling._vecmath import sin_cos
from marl_sampling.control.feedback_linearization import (
    G_ATT_KD,
    G_ATT_KP,
    G_YAW_KD,
    fl_workspace,
    inner_loop,
)
from marl_sampling.dynamics.quadrotor import (
    P_CM,
    P_FMAX,
    P_FMIN,
    P_G,
    P_IZ,
    P_MASS,
    euler_rates_matrix,
    rotation_matrix,
    rotor_terms,
)


@njit(cache=True)
def autopilot_workspace():
    """The scratch arrays of ``attitude_autopilot`` (allocate once for a caller that steps
    often): ``fl_workspace()``'s (R, W (3, 3), A_f, A_M (3, 4), drag (3,), vi (4,), Delta (4, 4),
    drift, rhs, F (4,)), then the still air (5, 3) of the nominal model."""
    return fl_workspace() + (np.zeros((5, 3)),)


@njit(cache=True, error_model="numpy", _nrt=False)
def attitude_autopilot(s, phi_d, theta_d, yaw_rate, thrust, params, gains, ws, f_prev, out):
    """Rotor forces out (4,) N for the state s (12,) under the commands roll phi_d and pitch
    theta_d (rad), body yaw rate yaw_rate (rad/s) and collective thrust (N) (module docstring).

    params, gains: ``QuadrotorParams.as_array()``, ``FLGains.as_array()``; ws from
    ``autopilot_workspace``; f_prev (4,) the last forces (held where the decoupling is
    singular), updated in place with out.
    """
    R, W, A_f, A_M, drag, vi, Delta, drift, rhs, F, still = ws
    fmin, fmax = params[P_FMIN], params[P_FMAX]
    mean_f = 0.25 * thrust  # yaw has the lowest priority: half the differential margin
    nu_r_max = 2.0 * params[P_CM] * min(mean_f - fmin, fmax - mean_f) / params[P_IZ]
    rotation_matrix(s[6], s[7], s[8], R)
    euler_rates_matrix(s[6], s[7], W)
    rotor_terms(s, R, still, params, False, A_f, A_M, drag, vi)
    phid = W[0, 0] * s[9] + W[0, 1] * s[10] + W[0, 2] * s[11]
    thetad = W[1, 0] * s[9] + W[1, 1] * s[10] + W[1, 2] * s[11]
    psid = W[2, 0] * s[9] + W[2, 1] * s[10] + W[2, 2] * s[11]
    nu_theta = gains[G_ATT_KP] * (theta_d - s[7]) - gains[G_ATT_KD] * thetad  # as inner_loop
    nu_r = min(max(gains[G_YAW_KD] * (yaw_rate - s[11]), -nu_r_max), nu_r_max)
    sf, cf = sin_cos(s[6])
    st, ct = sin_cos(s[7])
    # psi'' that gives r' = nu_r, from r = -sin(phi) theta' + cos(phi) cos(theta) psi'
    nu_psi = (
        nu_r + sf * nu_theta + cf * phid * thetad + sf * ct * phid * psid + cf * st * thetad * psid
    ) / (cf * ct)
    nu_z = R[2, 2] * thrust / params[P_MASS] - params[P_G]
    inner_loop(s, R, W, A_f, A_M, drag, params, gains, phi_d, theta_d, nu_psi, nu_z,
               Delta, drift, rhs, F, f_prev, out)  # fmt: skip
