"""Physics-inspired swarm search of section 4.3: Algorithm 1 with the control (4.5)–(4.6).

From each agent's observation alone: the temperature gradient at its position (central
differences on the centre of its crop of the temperature map), the temperature there, and the
Lennard-Jones potential (4.5) of its nearest teammates (relative positions in the observation).
The desired velocity is

    rdot = -(1 + exp(T)) K_P grad T - K_V grad V                                   (4.6)

saturated in norm at v_max (docs/ARCHITECTURE.md: the printed min(1 + e^T, v_max) does not bound the
speed), and the action is rdot / v_max. Defaults from Fig. 4.3: sigma = 1.5 m, epsilon = 0.2,
K_P = 5, K_V = 0.05. Not privileged: the map geometry (cell size, T_0 scaling) and v_max come
from the env's published config.
"""

from __future__ import annotations

import numpy as np

from baselines.base import Policy


def lennard_jones_gradient(rel, eps: float, sigma: float, mask=None) -> np.ndarray:
    """grad_{r_j} V of (4.5) from teammates at relative positions ``rel`` = r_i - r_j (m).

    rel : (..., k, 2); mask : (..., k) booleans selecting real teammates. Returns (..., 2).
    """
    rel = np.asarray(rel, dtype=np.float64)
    r2 = np.maximum((rel**2).sum(axis=-1), 1e-6)
    s6 = sigma**6 / r2**3
    # dV/dr along (r_j - r_i) = -rel: 4 eps (-12 s12 + 6 s6) / r
    coef = 4.0 * eps * (-12.0 * s6 * s6 + 6.0 * s6) / r2
    if mask is not None:
        coef = np.where(mask, coef, 0.0)
    return (coef[..., None] * -rel).sum(axis=-2)


class PhysicsInspiredPolicy(Policy):
    """Algorithm 1 of the dissertation for ``target_detection_v0`` (see the module docstring)."""

    name = "physics_inspired"
    envs = ("target_detection_v0",)

    def __init__(
        self, env, k_p: float = 5.0, k_v: float = 0.05, epsilon: float = 0.2, sigma: float = 1.5
    ):
        super().__init__(env)
        cfg = env.cfg
        lay = env.observation_layout
        self.k_p, self.k_v, self.epsilon, self.sigma = k_p, k_v, epsilon, sigma
        self.k = cfg.crop
        self.t_scale = abs(cfg.threshold)  # the crop holds T / |T_0|
        self.dx = 2.0 * cfg.half_width / cfg.grid_n
        self.half_width = cfg.half_width
        self.v_max = cfg.max_speed
        self.K = cfg.n_neighbours
        self._crop, self._nb = lay["crop"], lay["neighbours"]

    def velocity(self, obs) -> np.ndarray:
        """Desired velocities (n, 2) m/s of (4.6) for observations (n, D), saturated at v_max."""
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        n, k, c = len(obs), self.k, self.k // 2
        crop = obs[:, self._crop].reshape(n, k, k) * self.t_scale
        grad_T = np.stack(
            [crop[:, c + 1, c] - crop[:, c - 1, c], crop[:, c, c + 1] - crop[:, c, c - 1]], axis=1
        ) / (2.0 * self.dx)
        T = crop[:, c, c]
        nb = obs[:, self._nb]
        rel = nb[:, : 2 * self.K].reshape(n, self.K, 2) * self.half_width
        grad_V = lennard_jones_gradient(rel, self.epsilon, self.sigma, nb[:, 2 * self.K :] > 0.5)
        v = -(1.0 + np.exp(np.minimum(T, 50.0)))[:, None] * self.k_p * grad_T - self.k_v * grad_V
        speed = np.linalg.norm(v, axis=1)
        return v * np.minimum(1.0, self.v_max / np.maximum(speed, 1e-300))[:, None]

    def act(self, observations):
        agents = list(observations)
        if not agents:
            return {}
        v = self.velocity(np.stack([observations[a] for a in agents])) / self.v_max
        return {a: v[i].astype(np.float32) for i, a in enumerate(agents)}
