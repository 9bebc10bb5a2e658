"""Wind fields of section 2.4 behind one protocol: ``field.velocity(points, t) -> (n, 3)``.

Points (n, 3) in m, t in s, velocities in m/s; inertial frame, z up; fields add with ``+``.
See ``marl_sampling.wind.base``.
"""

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


__all__ = [
    "from_spec",
    "DrydenGusts",
    "JetDownwash",
    "KernelWind",
    "RotorDownwash",
    "ShipAirwake",
    "UniformWind",
    "WindField",
    "WindSum",
]
