"""Uniform wind: one velocity everywhere (the parameter set of Fig. 2.3's estimator)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from marl_sampling._validation import finite_scalar, non_negative
from marl_sampling.wind.base import KIND_UNIFORM, KernelWind
from marl_sampling.wind.turbulence import add_to_points


@njit(cache=True)
def uniform_add(params, points, owners, t, out):
    """Add the wind vector params[:3] (m/s) to every row of out."""
    add_to_points(params[0], params[1], params[2], out)


@dataclass(frozen=True)
class UniformWind(KernelWind):
    """Uniform wind.

    speed : horizontal speed, m/s (default 1.0, as in Fig. 2.3).
    heading : direction the wind blows *towards*, rad from +x counter-clockwise (default pi/2,
        along +y as in Fig. 2.3).
    vertical : vertical component, m/s, positive up (default 0).
    """

    speed: float = 1.0
    heading: float = math.pi / 2
    vertical: float = 0.0

    _kind = KIND_UNIFORM
    _add = staticmethod(uniform_add)

    def __post_init__(self):
        non_negative(self.speed, "UniformWind.speed")
        finite_scalar(self.heading, "UniformWind.heading")
        finite_scalar(self.vertical, "UniformWind.vertical")

    @property
    def vector(self) -> np.ndarray:
        """The wind velocity (3,), m/s."""
        return np.array(
            [
                self.speed * math.cos(self.heading),
                self.speed * math.sin(self.heading),
                self.vertical,
            ]
        )

    def _params(self) -> np.ndarray:
        return self.vector
