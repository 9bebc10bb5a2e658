"""Input checks shared by every layer: each raises ``ValueError`` naming the field and the value."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import numbers
import os
import textwrap
import warnings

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

# Physical bounds of the wind and time-step fields (checked at construction by every env).
# MAX_WIND_SPEED (m/s) bounds every wind speed, gust intensity (Dryden sigma) and induced or jet
# velocity of a config: above the strongest surface gust on record (113 m/s, 1996) less a
# margin, far above anything a small quadrotor flies in (a vehicle crashes within a step there);
# the integrators are tested finite up to it. MAX_RK4_STEP (s) bounds the RK4 step of the pitch
# stand (dt / substeps): 50 times its default 0.01 s, beyond which one step swings the stand
# through its stops (at 10 s the first step returns inf).
MAX_WIND_SPEED = 100.0
MAX_RK4_STEP = 1.0
# Observation slots beyond the N - 1 teammates (``n_neighbours`` > N - 1 pads with zeros, so a
# policy keeps its input size over team sizes): at most max(N - 1, MAX_PADDED_NEIGHBOURS).
MAX_PADDED_NEIGHBOURS = 16

# Caps on what one config may cost (``check_cost``): MAX_BYTES bytes of its largest arrays and
# MAX_WORK elementary operations per step (about half a second of one core at the measured
# rates: target_detection_v0 at N = 10,000 is 5e8 and steps in 1 s, gp_coverage_v0 at N = 50
# is 1.2e8 and steps in 0.5 s) for one env; MAX_BATCH_BYTES and MAX_BATCH_WORK for the B
# copies of a batched env (``make_vec``, ``vector_env``: B times one copy's estimate). Every
# config of ``eval/leaderboard/suites`` and of the tests is far below them (the largest,
# gp_coverage_v0's defaults, is 2e6 operations and 5 MB). The environment variables
# MARL_SAMPLING_MAX_BYTES, MARL_SAMPLING_MAX_WORK, MARL_SAMPLING_MAX_BATCH_BYTES and
# MARL_SAMPLING_MAX_BATCH_WORK override them (read at each check).
MAX_BYTES = 2 * 2**30
MAX_WORK = 2.5e8
MAX_BATCH_BYTES = 16 * 2**30
MAX_BATCH_WORK = 2.5e9


def _numbers(value, depth: int = 0):
    """The real numbers (not bools) of a scalar or a nested tuple or list, flattened."""
    if isinstance(value, (bool, np.bool_)):
        return
    if isinstance(value, numbers.Real):
        yield value
    elif isinstance(value, (tuple, list)) and depth < 4:
        for v in value:
            yield from _numbers(v, depth + 1)


def _has_bool(value, depth: int = 0) -> bool:
    """Whether ``value`` is a bool, a bool array or a tuple or list holding one (nested)."""
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype.kind == "b"
    if isinstance(value, (tuple, list)) and depth < 4:
        return any(_has_bool(v, depth + 1) for v in value)
    return False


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


def one_of(value, name: str, options) -> str:
    """``value`` if it is one of ``options`` (strings); anything else raises ``ValueError``
    naming ``name``, the value and the options."""
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{name} must be one of {tuple(options)}, got {value!r}")
    return value


def range_pair(
    value, name: str, lower=None, upper=None, strict: bool = False, bound: str = ""
) -> tuple:
    """A finite (low, high) pair with low <= high, low >= ``lower`` (> if ``strict``) and
    high <= ``upper`` where given; ``bound`` names where the limits come from. Anything else
    raises ``ValueError`` naming ``name`` and the value."""
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (low, high) pair, got {value!r}") from None
    lo, hi = finite_scalar(lo, name), finite_scalar(hi, name)
    if hi < lo:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
    if lower is not None and (lo <= lower if strict else lo < lower):
        op = ">" if strict else ">="
        raise ValueError(f"{name} must be {op} {lower:g}{bound}, got {value!r}")
    if upper is not None and hi > upper:
        raise ValueError(f"{name} must be at most {upper:g}{bound}, got {value!r}")
    return (lo, hi)


def odd_positive_int(value, name: str, why: str = "centred on the agent's cell") -> int:
    """A positive odd integer (a crop centred on a cell); ``ValueError`` naming ``name``
    otherwise, saying ``why`` it must be odd."""
    if positive_int(value, name) % 2 == 0:
        raise ValueError(f"{name} must be odd ({why}), got {value}")
    return int(value)


def int_at_least(value, name: str, low: int) -> int:
    """A positive integer of at least ``low``; ``ValueError`` naming ``name`` otherwise."""
    if positive_int(value, name) < low:
        raise ValueError(f"{name} must be at least {low}, got {value}")
    return int(value)


def open_interval(value, name: str, low: float, high: float, text: str = "") -> float:
    """A real number in the open interval (``low``, ``high``); ``text`` writes the interval in
    the message (e.g. ``"(0, pi/2) rad"``). ``ValueError`` naming ``name`` otherwise."""
    x = finite_scalar(value, name)
    if not low < x < high:
        raise ValueError(f"{name} must be in {text or f'({low:g}, {high:g})'}, got {x}")
    return x


def closed_unit_interval(value, name: str) -> float:
    """A real number in [0, 1] (a discount, a fraction); ``ValueError`` naming ``name``
    otherwise."""
    x = finite_scalar(value, name)
    if not 0.0 <= x <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {x}")
    return x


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

    A single row of a batched shape (``(3,)`` for ``(-1, 3)``) is accepted and promoted. For a
    float ``dtype``, booleans are refused (``True`` is not the number 1 m).
    """
    if np.dtype(dtype).kind == "f" and _has_bool(value):
        raise ValueError(f"{name} must be an array of real numbers, got {value!r}")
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
    # float("1.0") would pass a string through as a number, float(True) a flag
    if isinstance(value, (str, bytes, bool, np.bool_)):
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


def wind_speed(value, name: str) -> float:
    """A wind speed, gust intensity or induced velocity (m/s) in [0, ``MAX_WIND_SPEED``]."""
    x = non_negative(value, name)
    if x > MAX_WIND_SPEED:
        raise ValueError(
            f"{name} must be at most MAX_WIND_SPEED = {MAX_WIND_SPEED:g} m/s, got {value!r}"
        )
    return x


def neighbours(value, n_vehicles: int, name: str = "n_neighbours") -> int:
    """A count of neighbour slots in [0, max(n_vehicles - 1, ``MAX_PADDED_NEIGHBOURS``)]."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    top = max(n_vehicles - 1, MAX_PADDED_NEIGHBOURS)
    if value > top:
        raise ValueError(
            f"{name} = {value} exceeds max(n_vehicles - 1, {MAX_PADDED_NEIGHBOURS}) = {top} "
            f"(n_vehicles = {n_vehicles}): the slots beyond the teammates are padding"
        )
    return int(value)


def seed_value(seed, name: str = "seed"):
    """``None`` or an integer >= 0 (a Python or NumPy integer, not a bool), as an ``int``; the
    one seed rule of every env's ``reset``. ``ValueError`` saying so otherwise."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"{name} must be None or an integer >= 0, got {seed!r}")
    if seed < 0:
        raise ValueError(f"{name} must be None or an integer >= 0, got {seed!r}")
    return int(seed)


def reset_options(options, accepted=(), strict: bool = True) -> dict:
    """``reset``'s ``options``: ``None`` or a dict whose keys are among ``accepted`` (``{}`` for
    ``None``); ``ValueError`` listing the accepted keys otherwise. ``strict=False`` (the
    PettingZoo envs: PettingZoo's own API test resets with ``options={"options": 1}``) turns
    the error for unknown keys of a dict into a ``UserWarning``; a non-dict is still refused."""
    if options is None:
        return {}
    known = ", ".join(repr(k) for k in accepted) or "none"
    if not isinstance(options, dict):
        raise ValueError(
            f"options must be None or a dict (accepted keys: {known}), got {options!r}"
        )
    unknown = sorted(str(k) for k in options if k not in accepted)
    if unknown:
        msg = f"unknown reset option(s) {unknown}; accepted: {known}"
        if strict:
            raise ValueError(msg)
        warnings.warn(msg + " (ignored)", UserWarning, stacklevel=4)
    return options


@dataclasses.dataclass(frozen=True)
class Cost:
    """An estimate of what a config costs: ``bytes`` of its largest arrays (allocated at
    construction, reset or in a step) and ``work``, elementary operations per step; ``fields``
    the config fields they grow with, as ``{name: value}``."""

    bytes: float
    work: float
    fields: dict


def _cap(name: str, default: float) -> float:
    raw = os.environ.get(f"MARL_SAMPLING_{name}")
    if raw is None:
        return default
    try:
        value = float(raw)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):  # NaN would switch the cap off
        raise ValueError(f"MARL_SAMPLING_{name} must be a positive finite number, got {raw!r}")
    return value


def check_cost(cost: Cost, num_envs: int | None = None) -> None:
    """``ValueError`` naming the fields (and ``num_envs`` for a batch) if ``cost`` (one copy's)
    exceeds ``MAX_BYTES`` or ``MAX_WORK``, or B = ``num_envs`` copies exceed ``MAX_BATCH_BYTES``
    or ``MAX_BATCH_WORK``."""
    if num_envs is None:
        what, b, w = "", cost.bytes, cost.work
        max_b, max_w = _cap("MAX_BYTES", MAX_BYTES), _cap("MAX_WORK", MAX_WORK)
        names = ("MAX_BYTES", "MAX_WORK")
    else:
        what, b, w = (
            f"num_envs = {num_envs} copies of ",
            num_envs * cost.bytes,
            num_envs * cost.work,
        )
        max_b = _cap("MAX_BATCH_BYTES", MAX_BATCH_BYTES)
        max_w = _cap("MAX_BATCH_WORK", MAX_BATCH_WORK)
        names = ("MAX_BATCH_BYTES", "MAX_BATCH_WORK")
    fields = ", ".join(f"{k} = {v!r}" for k, v in cost.fields.items())
    if b > max_b:
        raise ValueError(
            f"{what}{fields} need about {b / 2**30:.3g} GiB of arrays, more than "
            f"{names[0]} = {max_b / 2**30:.3g} GiB (marl_sampling._validation; the environment "
            f"variable MARL_SAMPLING_{names[0]} raises it)"
        )
    if w > max_w:
        raise ValueError(
            f"{what}{fields} need about {w:.3g} operations per step, more than "
            f"{names[1]} = {max_w:.3g} (marl_sampling._validation; the environment variable "
            f"MARL_SAMPLING_{names[1]} raises it)"
        )


# ----------------------------------------------------------------------------- config classes


def field_docs(cls) -> dict:
    """``{field: text}``, the string literal under each field of dataclass ``cls`` and of its
    dataclass bases (an attribute docstring; a subclass's redeclared field keeps its own)."""
    docs = {}
    for klass in reversed([k for k in cls.__mro__ if dataclasses.is_dataclass(k)]):
        try:
            source = inspect.getsource(klass)
        except (OSError, TypeError):  # defined where no source is kept (an interactive session)
            continue
        body = ast.parse(textwrap.dedent(source)).body[0].body
        for a, b in zip(body, body[1:]):
            if (
                isinstance(a, ast.AnnAssign)
                and isinstance(a.target, ast.Name)
                and isinstance(b, ast.Expr)
                and isinstance(b.value, ast.Constant)
                and isinstance(b.value.value, str)
            ):
                docs[a.target.id] = inspect.cleandoc(b.value.value)
    return docs


def documented_fields(cls):
    """Class decorator for a config dataclass: appends a ``Fields`` section, each field with
    its default and its attribute docstring (``field_docs``), to the class docstring, so that
    ``help(cls)`` and the rendered docs show every field's own text."""
    docs = field_docs(cls)
    lines = ["", "Fields", "------"]
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            default = repr(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            default = f"{getattr(f.default_factory, '__name__', 'factory')}()"
        else:
            default = "required"
        lines.append(f"{f.name} = {default}")
        text = docs.get(f.name, "")
        lines.extend("    " + line for line in text.splitlines() or ["(undocumented)"])
    cls.__doc__ = inspect.cleandoc(cls.__doc__ or "") + "\n" + "\n".join(lines) + "\n"
    return cls
