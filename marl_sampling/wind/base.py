"""The wind-field protocol shared by every model in this package (2.4).

A wind field maps inertial points to air velocity:

    field.velocity(points, t) -> (n, 3) array, m/s, inertial frame (x, y, z up)

for ``points`` an ``(n, 3)`` array in m and ``t`` in s. Fields add with ``+`` (or ``WindSum``).

Fields whose maths runs inside the numba kernels of the quadrotor and the fleet derive from
``KernelWind``: they flatten themselves into a ``KernelSpec`` (an integer kind code and a float64
parameter block) that ``marl_sampling.wind.kernel.wind_batch`` evaluates without Python. Each
kind's numba function lives in the module of its maths and has the one signature

    add(params: float64[:], points: float64[:, :], owners: int64[:], t: float, out: float64[:, :])

adding that field's velocity at every point into ``out``. ``owners[i]`` is the index of the
vehicle that point ``i`` belongs to (``-1`` for a free point); only ``RotorDownwash`` reads it, to
keep a rotor out of its own wake. Any other object with a ``velocity`` method works too (the
dynamics then fall back to calling it from Python at every RK4 stage).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from marl_sampling._validation import as_points, finite_scalar

# Kind codes of the kernel dispatch (marl_sampling.wind.kernel.wind_batch).
KIND_UNIFORM = 0
KIND_AIRWAKE = 1
KIND_ROTOR_DOWNWASH = 2
KIND_JET = 3
KIND_DRYDEN = 4


@dataclass(frozen=True)
class KernelSpec:
    """A wind field flattened for numba: ``params[offsets[c]:offsets[c + 1]]`` is ``codes[c]``'s."""

    codes: np.ndarray  # (k,) int64
    offsets: np.ndarray  # (k + 1,) int64
    params: np.ndarray  # (offsets[-1],) float64

    @staticmethod
    def single(code: int, params) -> KernelSpec:
        params = np.ascontiguousarray(params, dtype=np.float64)
        return KernelSpec(np.array([code], np.int64), np.array([0, params.size], np.int64), params)

    @staticmethod
    def concat(specs) -> KernelSpec:
        specs = list(specs)
        if not specs:
            return KernelSpec(np.zeros(0, np.int64), np.zeros(1, np.int64), np.zeros(0))
        codes = np.concatenate([s.codes for s in specs])
        params = np.concatenate([s.params for s in specs])
        offsets = [0]
        for s in specs:
            offsets.extend(offsets[-1] + s.offsets[1:])
        return KernelSpec(codes, np.asarray(offsets, np.int64), params)


def check_wind_output(out: np.ndarray, field) -> np.ndarray:
    """Raise ``ValueError`` if a field produced a non-finite velocity."""
    if not np.all(np.isfinite(out)):
        i = int(np.argwhere(~np.isfinite(out))[0, 0])
        raise ValueError(
            f"wind field {type(field).__name__} returned a non-finite velocity at point {i}"
        )
    return out


class WindField:
    """Base of every wind field: ``velocity(points, t)`` and ``+``."""

    def velocity(self, points, t: float = 0.0) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def kernel_spec(self) -> KernelSpec | None:
        """The numba form of this field, or ``None`` if it only runs in Python."""
        return None

    def __add__(self, other) -> WindSum:
        return WindSum((self, other))


class KernelWind(WindField):
    """A field evaluated by one numba ``add`` function (see the module docstring).

    Subclasses are frozen dataclasses that define ``_kind`` (a ``KIND_*`` code), ``_add`` (the
    numba function, as a staticmethod) and ``_params()`` (the flat float64 parameter block).
    """

    _kind: int
    _add = None

    def _params(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    @cached_property
    def _spec(self) -> KernelSpec:
        return KernelSpec.single(self._kind, self._params())

    def kernel_spec(self) -> KernelSpec:
        return self._spec

    def velocity(self, points, t: float = 0.0) -> np.ndarray:
        pts = as_points(points)
        t = finite_scalar(t, "t")
        out = np.zeros_like(pts)
        type(self)._add(self._spec.params, pts, np.full(len(pts), -1, np.int64), t, out)
        return check_wind_output(out, self)


class WindSum(WindField):
    """The sum of wind fields: ``WindSum((a, b)).velocity(p, t)`` is ``a.velocity + b.velocity``."""

    def __init__(self, fields):
        flat = []
        for f in fields:
            if not hasattr(f, "velocity"):
                raise ValueError(f"WindSum takes wind fields, got {type(f).__name__}")
            flat.extend(f.fields if isinstance(f, WindSum) else (f,))
        self.fields = tuple(flat)

    def __repr__(self) -> str:
        return f"WindSum({list(self.fields)!r})"

    def __eq__(self, other) -> bool:
        return isinstance(other, WindSum) and self.fields == other.fields

    def __hash__(self) -> int:
        return hash(self.fields)

    def velocity(self, points, t: float = 0.0) -> np.ndarray:
        pts = as_points(points)
        out = np.zeros_like(pts)
        for f in self.fields:
            out += f.velocity(pts, t)
        return check_wind_output(out, self)

    def kernel_spec(self) -> KernelSpec | None:
        specs = [f.kernel_spec() if hasattr(f, "kernel_spec") else None for f in self.fields]
        if any(s is None for s in specs):
            return None
        return KernelSpec.concat(specs)


def spec_of(field) -> KernelSpec | None:
    """``KernelSpec`` of ``field``: empty for still air (``None``), ``None`` if Python-only."""
    if field is None:
        return KernelSpec.concat([])
    fn = getattr(field, "kernel_spec", None)
    return fn() if fn is not None else None
