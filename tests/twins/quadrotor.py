"""Plain NumPy twin of ``marl_sampling.dynamics.quadrotor`` (vectorised over vehicles).

Written from the equations, not from the kernels: rotation matrices, cross products and the
rotor geometry are built with whole-array NumPy operations. The numba kernels must agree with
it; ``eval/perf`` times it as the NumPy baseline.
"""

from __future__ import annotations

import numpy as np


def rotation(phi, theta, psi):
    """(n, 3, 3) body-to-inertial rotation of (3.5), as Rz(psi) @ Ry(theta) @ Rx(phi)."""
    n = np.size(phi)
    c, s = np.cos, np.sin
    Rx = np.zeros((n, 3, 3))
    Rx[:, 0, 0] = 1
    Rx[:, 1, 1], Rx[:, 1, 2], Rx[:, 2, 1], Rx[:, 2, 2] = c(phi), -s(phi), s(phi), c(phi)
    Ry = np.zeros((n, 3, 3))
    Ry[:, 1, 1] = 1
    Ry[:, 0, 0], Ry[:, 0, 2], Ry[:, 2, 0], Ry[:, 2, 2] = c(theta), s(theta), -s(theta), c(theta)
    Rz = np.zeros((n, 3, 3))
    Rz[:, 2, 2] = 1
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1] = c(psi), -s(psi), s(psi), c(psi)
    return Rz @ Ry @ Rx


def induced_velocity(vh, mu, climb, iterations=60):
    """Vectorised positive root of v^2((v + max(climb, 0))^2 + mu^2) = vh^4 (fixed-count Newton)."""
    vc = np.maximum(climb, 0.0)
    v = -0.5 * vc + np.sqrt(0.25 * vc**2 + vh**2)
    for _ in range(iterations):
        a = v + vc
        g = v**2 * (a**2 + mu**2) - vh**4
        dg = 2 * v * (a**2 + mu**2) + 2 * v**2 * a
        v = v - np.where(dg > 0, g / dg, 0.0)
    return v


def sample_points(state, params):
    """(n, 5, 3): hubs 1..4, then the centre of mass."""
    R = rotation(state[:, 6], state[:, 7], state[:, 8])
    hubs = state[:, None, :3] + np.einsum("nij,kj->nki", R, params.rotor_positions)
    return np.concatenate([hubs, state[:, None, :3]], axis=1)


def derivatives(state, forces, wind, t, params, aero=True):
    """d(state)/dt; ``wind(points (m, 3), t) -> (m, 3)`` or None for still air."""
    state = np.asarray(state, float)
    n = len(state)
    R = rotation(state[:, 6], state[:, 7], state[:, 8])
    r = params.rotor_positions  # (4, 3)
    pts = sample_points(state, params)
    W = (
        np.zeros((n, 5, 3))
        if wind is None
        else np.asarray(wind(pts.reshape(-1, 3), t)).reshape(n, 5, 3)
    )
    vel = state[:, 3:6]
    omega = state[:, 9:12]
    RT = np.transpose(R, (0, 2, 1))
    rel_hub = np.einsum("nij,nkj->nki", RT, W[:, :4] - vel[:, None]) - np.cross(
        omega[:, None], r[None]
    )
    u, v, w = rel_hub[..., 0], rel_hub[..., 1], rel_hub[..., 2]
    mu = np.hypot(u, v)
    vh = params.hover_induced_velocity
    if aero:
        vi = induced_velocity(vh, mu, -w)
        eta = vh / (vi + np.maximum(-w, 0.0))
        alpha = params.flap_constant * mu
        safe = np.where(mu > 0, mu, 1.0)
        direction = np.stack(
            [
                np.where(mu > 0, u / safe, 0) * np.sin(alpha),
                np.where(mu > 0, v / safe, 0) * np.sin(alpha),
                np.cos(alpha),
            ],
            axis=-1,
        )
        thrust = (eta * forces)[..., None] * direction  # (n, 4, 3) body
        rel_cm = np.einsum("nij,nj->ni", RT, W[:, 4] - vel)
        drag = params.drag_coefficient * np.linalg.norm(rel_cm, axis=1, keepdims=True) * rel_cm
    else:
        thrust = np.zeros((n, 4, 3))
        thrust[..., 2] = forces
        drag = np.zeros((n, 3))
    f_body = thrust.sum(axis=1) + drag
    spin = np.array([1.0, 1.0, -1.0, -1.0])
    moment = np.cross(r[None], thrust).sum(axis=1)
    moment[:, 2] += params.moment_coefficient * (forces * spin).sum(axis=1)
    acc = np.einsum("nij,nj->ni", R, f_body) / params.mass
    acc[:, 2] -= params.gravity
    inertia = np.asarray(params.inertia)
    omega_dot = (moment - np.cross(omega, omega * inertia)) / inertia
    phi, theta = state[:, 6], state[:, 7]
    p, q, rr = omega.T
    euler_dot = np.stack(
        [
            p + np.tan(theta) * (q * np.sin(phi) + rr * np.cos(phi)),
            q * np.cos(phi) - rr * np.sin(phi),
            (q * np.sin(phi) + rr * np.cos(phi)) / np.cos(theta),
        ],
        axis=1,
    )
    return np.concatenate([vel, acc, euler_dot, omega_dot], axis=1)


def rk4(state, forces, wind, t, dt, params):
    k1 = derivatives(state, forces, wind, t, params)
    k2 = derivatives(state + 0.5 * dt * k1, forces, wind, t + 0.5 * dt, params)
    k3 = derivatives(state + 0.5 * dt * k2, forces, wind, t + 0.5 * dt, params)
    k4 = derivatives(state + dt * k3, forces, wind, t + dt, params)
    return state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
