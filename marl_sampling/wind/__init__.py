"""Wind fields of section 2.4 behind one protocol: ``field.velocity(points, t) -> (n, 3)``.

Points (n, 3) in m, t in s, velocities in m/s; inertial frame, z up; fields add with ``+``.
See ``marl_sampling.wind.base``.
"""

from marl_sampling.wind.airwake import ShipAirwake
from marl_sampling.wind.base import KernelWind, WindField, WindSum
from marl_sampling.wind.downwash import JetDownwash, RotorDownwash
from marl_sampling.wind.turbulence import DrydenGusts
from marl_sampling.wind.uniform import UniformWind

__all__ = [
    "DrydenGusts",
    "JetDownwash",
    "KernelWind",
    "RotorDownwash",
    "ShipAirwake",
    "UniformWind",
    "WindField",
    "WindSum",
]
