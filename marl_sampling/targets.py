"""Ground targets of chapter 4: M present at once, a new one appearing when one is captured.

Motion models (``make_targets(kind, ...)``):

* ``random_walk``: Brownian motion with diffusivity alpha (m^2/s), the tracker's own model
  (4.2.2): each step adds N(0, 2 alpha dt) per axis; walls reflect.
* ``static``: targets stay where they appear.
* ``rolling``: rolling robots (the Spheros of 4.4) as pymunk discs with inertia, driven by a
  random force each step and slowed by rolling friction (velocity damping), bouncing off the
  domain walls and off circular obstacles. A benchmark can test a tracker whose motion model
  (the random walk) is wrong.

Every model draws from the ``numpy.random.Generator`` it is given; pymunk is deterministic for
the same inputs, so the same seed gives the same episode.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

KINDS = ("random_walk", "static", "rolling")


@njit(cache=True)
def reflected_walk(p, steps, x0, x1, y0, y1):
    """p += steps in place, reflecting off the walls of the box (kept inside it)."""
    for k in range(p.shape[0]):
        for a, lo, hi in ((0, x0, x1), (1, y0, y1)):
            q = p[k, a] + steps[k, a]
            if q < lo:
                q = 2.0 * lo - q
            if q > hi:
                q = 2.0 * hi - q
            p[k, a] = min(max(q, lo), hi)


class Targets:
    """Base: ``positions`` (M, 2) m inside ``bounds`` = (x_min, x_max, y_min, y_max)."""

    def __init__(self, n_targets: int, bounds, obstacles=()):
        self.n = int(n_targets)
        self.bounds = tuple(float(b) for b in bounds)
        self.obstacles = np.asarray(obstacles, dtype=np.float64).reshape(-1, 3)  # x, y, radius
        self.positions = np.zeros((self.n, 2))

    def _free_point(self, rng, margin=0.0):
        x0, x1, y0, y1 = self.bounds
        for _ in range(1000):
            p = np.array(
                [rng.uniform(x0 + margin, x1 - margin), rng.uniform(y0 + margin, y1 - margin)]
            )
            if len(self.obstacles) == 0 or np.all(
                np.linalg.norm(self.obstacles[:, :2] - p, axis=1) > self.obstacles[:, 2] + margin
            ):
                return p
        raise ValueError("obstacles leave no free space for targets")

    def reset(self, rng) -> None:
        # in place: a batched env keeps ``positions`` as a view of its (B, M, 2) array
        self.positions[...] = np.array([self._free_point(rng) for _ in range(self.n)]).reshape(
            -1, 2
        )

    def replace(self, index: int, rng) -> None:
        """A captured target disappears and a new one appears uniformly (Fig. 4.4)."""
        self.positions[index] = self._free_point(rng)

    def step(self, dt: float, rng) -> None:  # pragma: no cover - abstract
        raise NotImplementedError


class StaticTargets(Targets):
    def step(self, dt, rng):
        return None


class RandomWalkTargets(Targets):
    def __init__(self, n_targets, bounds, diffusivity=0.5, obstacles=()):
        super().__init__(n_targets, bounds, obstacles)
        self.diffusivity = float(diffusivity)

    def step_std(self, dt) -> float:
        """m, the standard deviation of a step's displacement per axis, sqrt(2 alpha dt)."""
        return math.sqrt(2.0 * self.diffusivity * dt)

    def step(self, dt, rng):
        z = rng.standard_normal(self.positions.shape)
        reflected_walk(self.positions, scaled_normals(z, self.step_std(dt)), *self.bounds)


def scaled_normals(z: np.ndarray, std: float) -> np.ndarray:
    """N(0, std^2) draws from standard normals z, as ``Generator.normal(0, std)`` makes them
    (0 + std z), in place. A batched env draws every copy's z, then scales them at once."""
    np.multiply(z, std, out=z)
    return np.add(z, 0.0, out=z)


class RollingTargets(Targets):
    """pymunk discs: radius (m), mass (kg), force_std (N), damping (fraction of velocity kept
    per second), restitution of walls and obstacles. Defaults: a Sphero-sized robot (radius
    0.037 m, 0.2 kg) wandering at a few tenths of a m/s (assumed)."""

    def __init__(
        self,
        n_targets,
        bounds,
        obstacles=(),
        radius=0.037,
        mass=0.2,
        force_std=0.4,
        damping=0.3,
        restitution=0.8,
    ):
        super().__init__(n_targets, bounds, obstacles)
        self.radius, self.mass = float(radius), float(mass)
        self.force_std, self.damping, self.restitution = (
            float(force_std),
            float(damping),
            float(restitution),
        )
        self._space = None

    def _build(self):
        import pymunk

        space = pymunk.Space()
        space.damping = self.damping
        x0, x1, y0, y1 = self.bounds
        walls = [
            ((x0, y0), (x1, y0)),
            ((x1, y0), (x1, y1)),
            ((x1, y1), (x0, y1)),
            ((x0, y1), (x0, y0)),
        ]
        static = space.static_body
        shapes = [pymunk.Segment(static, a, b, 0.01) for a, b in walls]
        shapes += [
            pymunk.Circle(static, float(r), (float(x), float(y))) for x, y, r in self.obstacles
        ]
        for s in shapes:
            s.elasticity = self.restitution
            s.friction = 0.0
        space.add(*shapes)
        self._space = space
        self._bodies = []

    def _add_body(self, p):
        import pymunk

        body = pymunk.Body(self.mass, pymunk.moment_for_circle(self.mass, 0, self.radius))
        body.position = (float(p[0]), float(p[1]))
        shape = pymunk.Circle(body, self.radius)
        shape.elasticity = self.restitution
        shape.friction = 0.0
        self._space.add(body, shape)
        return body, shape

    def reset(self, rng):
        self._build()
        self.positions[...] = 0.0
        for k in range(self.n):
            p = self._free_point(rng, margin=self.radius)
            self._bodies.append(self._add_body(p))
            self.positions[k] = p

    def replace(self, index, rng):
        body, shape = self._bodies[index]
        self._space.remove(body, shape)
        p = self._free_point(rng, margin=self.radius)
        self._bodies[index] = self._add_body(p)
        self.positions[index] = p

    def step(self, dt, rng):
        forces = rng.normal(0.0, self.force_std, (self.n, 2))
        for (body, _), f in zip(self._bodies, forces):
            body.apply_force_at_local_point((float(f[0]), float(f[1])))
        self._space.step(dt)
        x0, x1, y0, y1 = self.bounds
        for k, (body, _) in enumerate(self._bodies):
            x, y = body.position
            self.positions[k] = (min(max(x, x0), x1), min(max(y, y0), y1))


def make_targets(kind: str, n_targets: int, bounds, diffusivity: float = 0.5, obstacles=()):
    if kind == "random_walk":
        return RandomWalkTargets(n_targets, bounds, diffusivity, obstacles)
    if kind == "static":
        return StaticTargets(n_targets, bounds, obstacles)
    if kind == "rolling":
        return RollingTargets(n_targets, bounds, obstacles)
    raise ValueError(f"target_motion must be one of {KINDS}, got {kind!r}")
