"""Wind fields of section 2.4 behind one protocol: ``field.velocity(points, t) -> (n, 3)``.

Points (n, 3) in m, t in s, velocities in m/s; inertial frame, z up; fields add with ``+``.
See ``marl_sampling.wind.base``.
"""

import math

import numpy as np

from marl_sampling._validation import MAX_WIND_SPEED
from marl_sampling.wind.airwake import ShipAirwake
from marl_sampling.wind.base import KernelWind, WindField, WindSum
from marl_sampling.wind.downwash import JetDownwash, RotorDownwash
from marl_sampling.wind.turbulence import DrydenGusts
from marl_sampling.wind.uniform import UniformWind

_KINDS = {
    "uniform": UniformWind,
    "airwake": ShipAirwake,
    "dryden": DrydenGusts,
    "jet": JetDownwash,
}


def from_spec(spec):
    """A wind field from a plain mapping, e.g. from a TOML suite:

    ``{"uniform": {"speed": 2.0}, "dryden": {"sigma": 0.8, "seed": 3}}`` is
    ``UniformWind(speed=2.0) + DrydenGusts(sigma=0.8, seed=3)``. ``None`` or ``{}`` is still air;
    a field object passes through unchanged. Unknown kinds or options raise ``ValueError``.
    """
    if spec is None or isinstance(spec, WindField):
        return spec
    if not isinstance(spec, dict):
        raise ValueError(f"a wind spec must be a mapping of kind -> options, got {spec!r}")
    fields = []
    for kind, options in spec.items():
        if kind not in _KINDS:
            raise ValueError(f"unknown wind kind {kind!r}; known: {sorted(_KINDS)}")
        try:
            fields.append(_KINDS[kind](**dict(options or {})))
        except TypeError as err:
            raise ValueError(f"bad options for wind {kind!r}: {err}") from None
        except ValueError as err:  # name the spec's kind: "wind 'dryden': DrydenGusts.sigma ..."
            raise ValueError(f"wind {kind!r}: {err}") from None
    if not fields:
        return None
    return fields[0] if len(fields) == 1 else WindSum(fields)


def peak_speed(field) -> float:
    """m/s, the largest speed parameter of a field (``UniformWind``: its speed vector's norm;
    ``ShipAirwake``: its free-stream speed; ``DrydenGusts``: its largest sigma;
    ``JetDownwash``: W0; ``RotorDownwash``: its largest induced velocity), summed over a
    ``WindSum``; 0 for still air (``None``) and for fields of other kinds."""
    if field is None:
        return 0.0
    if isinstance(field, WindSum):
        return sum(peak_speed(f) for f in field.fields)
    if isinstance(field, UniformWind):
        return math.hypot(field.speed, field.vertical)
    if isinstance(field, ShipAirwake):
        return abs(field.speed)
    if isinstance(field, DrydenGusts):
        return max(field.sigma)
    if isinstance(field, JetDownwash):
        return field.W0
    if isinstance(field, RotorDownwash):
        return float(np.max(np.abs(field.induced_velocity)))
    return 0.0


def check_speeds(field, name: str = "wind") -> None:
    """``ValueError`` naming ``name`` if the field's ``peak_speed`` exceeds
    ``_validation.MAX_WIND_SPEED`` (the physical bound of every env's wind)."""
    top = peak_speed(field)
    if not top <= MAX_WIND_SPEED:
        raise ValueError(
            f"{name}: its speeds and gust intensities add up to {top:g} m/s, more than "
            f"MAX_WIND_SPEED = {MAX_WIND_SPEED:g} m/s; got {field!r}"
        )


__all__ = [
    "check_speeds",
    "from_spec",
    "peak_speed",
    "DrydenGusts",
    "JetDownwash",
    "KernelWind",
    "RotorDownwash",
    "ShipAirwake",
    "UniformWind",
    "WindField",
    "WindSum",
]
