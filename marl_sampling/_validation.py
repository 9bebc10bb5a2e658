"""Input checks shared by every layer: each raises ``ValueError`` naming the field and the value."""

from __future__ import annotations

import math

import numpy as np


def as_array(
    value, name: str, shape: tuple, *, dtype=np.float64, finite: bool = True
) -> np.ndarray:
    """Return ``value`` as a C-contiguous array of ``shape`` (``-1`` matches any length).

    A single row of a batched shape (``(3,)`` for ``(-1, 3)``) is accepted and promoted.
    """
    arr = np.asarray(value, dtype=dtype)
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
