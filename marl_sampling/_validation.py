"""Input checks shared by every layer: each raises ``ValueError`` naming the field and the value."""

from __future__ import annotations

import dataclasses
import math
import numbers

import numpy as np

# Bounds on the numbers of an env's config (``check_magnitudes``): no physical quantity of these
# envs, in the units of its field (m, s, m/s, km, h, ...), is larger than MAX_MAGNITUDE, and a
# quantity the env divides by (a scale, a speed limit, a step) is not smaller than MIN_SCALE.
# Beyond them the arithmetic overflows or underflows (an observation of v / v_max with
# v_max = 1e-300, a grid of 1e308 m) long before anything physical happens.
MAX_MAGNITUDE = 1e9
MIN_SCALE = 1e-9
# The most physics steps one env step may take (control step / physics step): above it a step
# runs for minutes.
MAX_SUBSTEPS = 100_000


def _numbers(value, depth: int = 0):
    """The real numbers (not bools) of a scalar or a nested tuple or list, flattened."""
    if isinstance(value, (bool, np.bool_)):
        return
    if isinstance(value, numbers.Real):
        yield value
    elif isinstance(value, (tuple, list)) and depth < 4:
        for v in value:
            yield from _numbers(v, depth + 1)


def check_magnitudes(config, scales=()) -> None:
    """``ValueError`` naming the field if any real number of the dataclass ``config`` (a scalar
    field, or an entry of a tuple or list field) exceeds ``MAX_MAGNITUDE`` in magnitude
    (infinities included), or if a field named in ``scales`` is below ``MIN_SCALE`` in magnitude.

    Other values (strings, None, NaN, objects) are left to the config's own checks, so this can
    run first, before any derived quantity is computed from a huge value.
    """
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        for x in _numbers(value):
            if abs(x) > MAX_MAGNITUDE:
                raise ValueError(
                    f"{f.name} must be at most {MAX_MAGNITUDE:g} in magnitude, got {value!r}"
                )
            if f.name in scales and abs(x) < MIN_SCALE:
                raise ValueError(
                    f"{f.name} must be at least {MIN_SCALE:g} in magnitude, got {value!r}"
                )


def flag(value, name: str) -> bool:
    """A bool (``True``/``False`` or a NumPy bool); anything else raises ``ValueError``."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def substeps(step: float, physics_dt: float, name: str) -> int:
    """Physics steps per env step, ``round(step / physics_dt)`` (at least 1); ``ValueError``
    naming ``name`` above ``MAX_SUBSTEPS``."""
    n = step / physics_dt
    if not n <= MAX_SUBSTEPS:
        raise ValueError(
            f"{name}: {step:g} s per step at a physics step of {physics_dt:g} s is {n:.3g} "
            f"physics steps, more than {MAX_SUBSTEPS}"
        )
    return max(1, int(round(n)))


def as_array(
    value, name: str, shape: tuple, *, dtype=np.float64, finite: bool = True
) -> np.ndarray:
    """Return ``value`` as a C-contiguous array of ``shape`` (``-1`` matches any length).

    A single row of a batched shape (``(3,)`` for ``(-1, 3)``) is accepted and promoted.
    """
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError):  # strings, mappings, ragged nesting
        raise ValueError(f"{name} must be an array of real numbers, got {value!r}") from None
    if arr.ndim == len(shape) - 1 and shape[0] == -1:
        arr = arr[None]
    ok = arr.ndim == len(shape) and all(s == -1 or s == a for s, a in zip(shape, arr.shape))
    if not ok:
        want = "(" + ", ".join("n" if s == -1 else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name} has a non-finite value {arr[tuple(bad)]} at index {tuple(bad)}")
    return np.ascontiguousarray(arr)


def as_points(points, name: str = "points") -> np.ndarray:
    """An ``(n, 3)`` float64 array of inertial points (m), z up."""
    return as_array(points, name, (-1, 3))


def finite_scalar(value, name: str) -> float:
    if isinstance(value, (str, bytes)):  # float("1.0") would pass a string through as a number
        raise ValueError(f"{name} must be a real number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def positive(value, name: str) -> float:
    x = finite_scalar(value, name)
    if x <= 0.0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    return x


def non_negative(value, name: str) -> float:
    x = finite_scalar(value, name)
    if x < 0.0:
        raise ValueError(f"{name} must be non-negative, got {value!r}")
    return x


def positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)
