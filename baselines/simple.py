"""Simple reference policies: ``random`` and ``lawnmower`` (boustrophedon strips).

Both work on any env whose action is a desired planar velocity as a fraction of the speed limit
and whose observation layout has a ``position`` slice (own position / half-width).
"""

from __future__ import annotations

import numpy as np

from baselines.base import Policy


class RandomPolicy(Policy):
    """Uniform random actions in the action box (seeded by ``reset``); for a single-agent
    Gymnasium env, one action array for the observation array."""

    name = "random"

    def act(self, observations):
        if isinstance(observations, dict):
            return {a: self._rng.uniform(-1.0, 1.0, 2).astype(np.float32) for a in observations}
        space = self.env.action_space  # a single-agent Gymnasium env
        return self._rng.uniform(space.low, space.high).astype(space.dtype)


class LawnmowerPolicy(Policy):
    """Split the domain into one vertical strip per vehicle and sweep each boustrophedon.

    Lanes are ``lane_spacing`` apart (default: the env config's ``lane_spacing`` where it has
    one, else the camera footprint's diameter, else a tenth of the width); each vehicle cycles
    through its strip's lane ends at full speed. Uses the own-position observation and the env's
    published geometry only.

    A lane end counts as reached within ``tolerance`` (default a hundredth of the half-width).
    Near it the command slows in proportion to the distance, over the longer of that tolerance
    and one step at full speed (``max_speed * dt`` of the config), so that a vehicle whose step
    is longer than the tolerance (``gp_coverage_v0``: 0.75 km) lands on the lane end instead of
    stepping back and forth over it.
    """

    name = "lawnmower"
    envs = ("target_detection_v0", "gp_coverage_v0")

    def __init__(self, env, lane_spacing: float | None = None, tolerance: float | None = None):
        super().__init__(env)
        cfg = env.cfg
        self.half_width = float(cfg.half_width)
        self.tolerance = 0.01 * self.half_width if tolerance is None else float(tolerance)
        if not self.tolerance > 0:
            raise ValueError(f"tolerance must be > 0, got {tolerance!r}")
        step = float(getattr(cfg, "max_speed", 0.0)) * float(getattr(cfg, "dt", 0.0))
        self._slow_radius = max(self.tolerance, step)
        if lane_spacing is None:
            lane_spacing = getattr(cfg, "lane_spacing", None)
        if lane_spacing is None:
            radius = getattr(cfg, "footprint_radius", None)
            lane_spacing = 2.0 * radius if radius else 0.1 * 2 * self.half_width
        self.lane_spacing = float(lane_spacing)
        self._slice = env.observation_layout["position"]
        self._routes = {
            agent: self._route(i, len(env.possible_agents))
            for i, agent in enumerate(env.possible_agents)
        }
        self.reset()

    def _route(self, i, n):
        h = self.half_width
        width = 2 * h / n
        x_lo, x_hi = -h + i * width, -h + (i + 1) * width
        inset = min(0.5 * self.lane_spacing, 0.5 * width)
        lanes = np.arange(x_lo + inset, x_hi - inset + 1e-9, self.lane_spacing)
        if len(lanes) == 0:
            lanes = np.array([0.5 * (x_lo + x_hi)])
        y_lo, y_hi = -h + 0.5 * self.lane_spacing, h - 0.5 * self.lane_spacing
        points = []
        for k, x in enumerate(lanes):
            ys = (y_lo, y_hi) if k % 2 == 0 else (y_hi, y_lo)
            points += [(x, ys[0]), (x, ys[1])]
        return np.array(points + points[::-1][1:-1])  # there and back: a closed cycle

    def reset(self, seed=None):
        super().reset(seed)
        self._next = {agent: 0 for agent in self._routes}

    def act(self, observations):
        out = {}
        for agent, obs in observations.items():
            pos = np.asarray(obs[self._slice], dtype=np.float64) * self.half_width
            route = self._routes[agent]
            k = self._next[agent]
            if np.linalg.norm(route[k] - pos) < self.tolerance:
                k = (k + 1) % len(route)
                self._next[agent] = k
            d = route[k] - pos
            dist = np.linalg.norm(d)
            speed = min(1.0, dist / self._slow_radius)
            out[agent] = (d / max(dist, 1e-9) * speed).astype(np.float32)
        return out
