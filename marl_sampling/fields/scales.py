"""Decorrelation-scale functions: the square roots of the diagonal of Sigma(r) in (2.6).

Section 2.2 requires ``Sigma(r) = diag{sigma_x^2(x, y), sigma_y^2(x, y), tau^2(t)}``: the spatial
scales depend on position only and the temporal scale on time only. Every scale function here is
a frozen dataclass with one method,

    scales(points (n, 3)) -> (sigma_x (n,), sigma_y (n,), tau (n,))     # km, km, h

with points ``(x km, y km, t h)``. Any object with that call and that dependence can be passed to
``marl_sampling.fields.covariance``; the covariance layer checks every value it receives (finite,
positive) and raises ``ValueError`` otherwise, so a custom scale function cannot slip a zero or
negative scale into (2.6).

* ``ConstantScales``: a stationary field.
* ``DipScales``: the "dip" function (5.15), sigma_x = sigma_y = sigma_0 - sum_a mu_1,a
  exp(-mu_2,a |(x, y) - (x_0,a, y_0,a)|^2), with one (mu_1, mu_2) per dip (the text shares one
  pair among all dips) and ``mu_2 = 1 / width^2``; plus an optional ``TemporalDip`` of the same
  form in tau(t). The defaults stand for the field of Fig. 5.7 (see ``DipScales``).
* ``DecoupledScales``: sigma_x(x), sigma_y(y), tau(t) of section 5.3.2 / Theorem 5.3.2, each a
  constant, a ``Dip1D`` or a callable.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from marl_sampling._validation import as_points, finite_scalar, positive

# Fig. 5.7 / (5.15) defaults. From the text: one spatial dip at x_0 = y_0 = 0 km and a dip "at
# t = 12 hours". Assumed (the text prints no values): everything else below.
BASE_SIGMA_KM = 2.0  # sigma_0, assumed
DIP_STRENGTH_KM = 1.0  # mu_1, assumed: the scale halves at the centre of the dip
DIP_WIDTH_KM = 2.0  # 1/sqrt(mu_2), assumed: mu_2 = 0.25 km^-2
BASE_TAU_H = 4.0  # tau_0, assumed
TEMPORAL_DIP_T0_H = 12.0  # from the text (Fig. 5.7)
TEMPORAL_DIP_STRENGTH_H = 2.0  # assumed: tau halves at t = 12 h
TEMPORAL_DIP_WIDTH_H = 2.0  # assumed

# Grid on which callables of ``DecoupledScales`` are checked at construction (they are checked
# again at every evaluation by the covariance layer).
CHECK_X_KM = np.linspace(-20.0, 20.0, 401)
CHECK_T_H = np.linspace(0.0, 72.0, 289)


class ScaleFunction(Protocol):
    """What (2.6) needs: ``(sigma_x, sigma_y, tau)`` at each point, km, km, h."""

    def __call__(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


def _points(points) -> np.ndarray:
    return as_points(points, "points")


@dataclass(frozen=True)
class ConstantScales:
    """Stationary field: constant decorrelation scales (2.6) with Sigma = diag(sx^2, sy^2, tau^2).

    sigma_x, sigma_y : km, > 0. Default 2.0 each, the (assumed) base scale of ``DipScales``.
    tau : h, > 0. Default 4.0, the (assumed) base temporal scale of ``DipScales``.
    """

    sigma_x: float = BASE_SIGMA_KM
    sigma_y: float = BASE_SIGMA_KM
    tau: float = BASE_TAU_H

    def __post_init__(self):
        for name in ("sigma_x", "sigma_y", "tau"):
            object.__setattr__(self, name, positive(getattr(self, name), f"ConstantScales.{name}"))

    def __call__(self, points):
        n = len(_points(points))
        return np.full(n, self.sigma_x), np.full(n, self.sigma_y), np.full(n, self.tau)


@dataclass(frozen=True)
class Dip:
    """One spatial dip of (5.15): ``strength * exp(-|(x, y) - centre|^2 / width^2)`` is removed.

    x0, y0 : centre, km. Default (0, 0), the dip of Fig. 5.7 (text).
    strength : mu_1, km. Default 1.0 (assumed). A negative value makes a bump.
    width : km, > 0, with mu_2 = 1 / width^2. Default 2.0 (assumed).
    """

    x0: float = 0.0
    y0: float = 0.0
    strength: float = DIP_STRENGTH_KM
    width: float = DIP_WIDTH_KM

    def __post_init__(self):
        for name in ("x0", "y0", "strength"):
            object.__setattr__(self, name, finite_scalar(getattr(self, name), f"Dip.{name}"))
        object.__setattr__(self, "width", positive(self.width, "Dip.width"))

    @property
    def mu2(self) -> float:
        """mu_2 of (5.15), km^-2."""
        return 1.0 / self.width**2


@dataclass(frozen=True)
class Dip1D:
    """A one-dimensional dip ``base - strength * exp(-(u - centre)^2 / width^2)``.

    A factor of ``DecoupledScales`` (u = x or y in km, or t in h). Positive everywhere iff
    ``base - max(strength, 0) > 0``, which is checked.

    base : the scale away from the dip (km or h), > 0. Default 2.0 (assumed, ``BASE_SIGMA_KM``).
    centre : km or h. Default 0.0.
    strength : km or h; negative makes a bump. Default 1.0 (assumed).
    width : km or h, > 0. Default 2.0 (assumed).
    """

    base: float = BASE_SIGMA_KM
    centre: float = 0.0
    strength: float = DIP_STRENGTH_KM
    width: float = DIP_WIDTH_KM

    def __post_init__(self):
        object.__setattr__(self, "base", positive(self.base, "Dip1D.base"))
        for name in ("centre", "strength"):
            object.__setattr__(self, name, finite_scalar(getattr(self, name), f"Dip1D.{name}"))
        object.__setattr__(self, "width", positive(self.width, "Dip1D.width"))
        low = self.base - max(self.strength, 0.0)
        if low <= 0.0:
            raise ValueError(
                f"Dip1D: base - strength = {self.base} - {self.strength} = {low} must be "
                "positive (the scale must stay positive)"
            )

    def __call__(self, u) -> np.ndarray:
        u = np.asarray(u, dtype=np.float64)
        return self.base - self.strength * np.exp(-((u - self.centre) ** 2) / self.width**2)


@dataclass(frozen=True)
class TemporalDip:
    """The temporal dip of ``DipScales``: ``strength * exp(-(t - t0)^2 / width^2)`` is removed
    from ``base_tau``.

    t0 : h. Default 12.0, the dip of Fig. 5.7 (text).
    strength : h; negative makes a bump. Default 2.0 (assumed: tau halves at t0).
    width : h, > 0. Default 2.0 (assumed).
    """

    t0: float = TEMPORAL_DIP_T0_H
    strength: float = TEMPORAL_DIP_STRENGTH_H
    width: float = TEMPORAL_DIP_WIDTH_H

    def __post_init__(self):
        for name in ("t0", "strength"):
            value = finite_scalar(getattr(self, name), f"TemporalDip.{name}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "width", positive(self.width, "TemporalDip.width"))


def _max_of_dip_sum(dips: tuple[Dip, ...]) -> float:
    """A (slightly conservative) estimate of max over the plane of sum_a mu_a exp(-r_a^2/w_a^2).

    The sum is evaluated on a 61 x 61 grid of +-3 widths around every centre (spacing 0.1 width);
    outside those boxes every term is below e^-9 of its strength. The grid maximum is raised by
    1% of sum |mu_a| (the grid's error near a maximum is below 0.5%) plus that tail.
    """
    total = 0.0
    abs_sum = sum(abs(d.strength) for d in dips)
    s = np.linspace(-3.0, 3.0, 61)
    for d in dips:
        gx = d.x0 + d.width * s
        gy = d.y0 + d.width * s
        X, Y = np.meshgrid(gx, gy, indexing="ij")
        acc = np.zeros_like(X)
        for e in dips:
            acc += e.strength * np.exp(-((X - e.x0) ** 2 + (Y - e.y0) ** 2) / e.width**2)
        total = max(total, float(acc.max()))
    return total + (0.01 + math.exp(-9.0)) * abs_sum


@dataclass(frozen=True)
class DipScales:
    """Nonstationary scales with dips, (5.15), and an optional temporal dip in tau(t).

        sigma_x = sigma_y = base_sigma - sum_a strength_a exp(-((x - x0_a)^2 + (y - y0_a)^2)
                                                              / width_a^2)           (5.15)
        tau(t) = base_tau - strength exp(-(t - t0)^2 / width^2)   (temporal_dip; same form)

    (5.15) shares one (mu_1, mu_2) among all dips; here each dip has its own strength (mu_1, km)
    and width (km, mu_2 = 1 / width^2). The text gives no formula for the temporal dip; the form
    of (5.15) in t is assumed. Fig. 5.7's "dip in the decorrelation scales centered at
    x = y = 0 km, and t = 12 hours" is read as a spatial dip at (0, 0) plus a dip of tau at
    t = 12 h, since (2.6) lets sigma depend on (x, y) only and tau on t only.

    base_sigma : sigma_0, km, > 0. Default 2.0 (assumed).
    dips : tuple of ``Dip``. Default one dip at x = y = 0 km (text, Fig. 5.7), strength 1 km,
        width 2 km (assumed).
    base_tau : tau_0, h, > 0. Default 4.0 (assumed).
    temporal_dip : ``TemporalDip`` or None. Default ``TemporalDip()``: t0 = 12 h (text,
        Fig. 5.7), strength 2 h, width 2 h (assumed).

    Positivity: tau needs ``base_tau - max(strength, 0) > 0``. The spatial scale is accepted at
    once if ``base_sigma - sum_a max(strength_a, 0) > 0``; otherwise the largest dip depth is
    estimated on grids around the centres (``_max_of_dip_sum``) and must stay below
    ``base_sigma``.
    """

    base_sigma: float = BASE_SIGMA_KM
    dips: tuple = (Dip(),)
    base_tau: float = BASE_TAU_H
    temporal_dip: TemporalDip | None = TemporalDip()

    def __post_init__(self):
        object.__setattr__(self, "base_sigma", positive(self.base_sigma, "DipScales.base_sigma"))
        object.__setattr__(self, "base_tau", positive(self.base_tau, "DipScales.base_tau"))
        dips = (self.dips,) if isinstance(self.dips, Dip) else tuple(self.dips)
        for i, d in enumerate(dips):
            if not isinstance(d, Dip):
                raise ValueError(f"DipScales.dips[{i}] must be a Dip, got {d!r}")
        object.__setattr__(self, "dips", dips)
        td = self.temporal_dip
        if td is not None:
            if not isinstance(td, TemporalDip):
                raise ValueError(
                    f"DipScales.temporal_dip must be a TemporalDip or None, got {td!r}"
                )
            if self.base_tau - max(td.strength, 0.0) <= 0.0:
                raise ValueError(
                    f"DipScales.temporal_dip.strength = {td.strength} h must be below "
                    f"base_tau = {self.base_tau} h (tau must stay positive)"
                )
        if dips:
            bound = self.base_sigma - sum(max(d.strength, 0.0) for d in dips)
            if bound <= 0.0:
                depth = _max_of_dip_sum(dips)
                if self.base_sigma - depth <= 0.0:
                    raise ValueError(
                        f"DipScales.dips reach a depth of about {depth:.4g} km, at least "
                        f"base_sigma = {self.base_sigma} km: the spatial scale would not stay "
                        "positive"
                    )

    @property
    def min_tau(self) -> float:
        """The smallest tau over all t, h."""
        if self.temporal_dip is None:
            return self.base_tau
        return self.base_tau - max(self.temporal_dip.strength, 0.0)

    def sigma(self, xy) -> np.ndarray:
        """sigma_x = sigma_y of (5.15), km, at ``xy`` (n, 2) km."""
        xy = np.asarray(xy, dtype=np.float64)
        out = np.full(xy.shape[0], self.base_sigma)
        for d in self.dips:
            r2 = (xy[:, 0] - d.x0) ** 2 + (xy[:, 1] - d.y0) ** 2
            out -= d.strength * np.exp(-r2 / d.width**2)
        return out

    def tau(self, t) -> np.ndarray:
        """tau(t), h, at times ``t`` (n,) h."""
        t = np.asarray(t, dtype=np.float64)
        out = np.full(t.shape, self.base_tau)
        td = self.temporal_dip
        if td is not None:
            out -= td.strength * np.exp(-((t - td.t0) ** 2) / td.width**2)
        return out

    def __call__(self, points):
        p = _points(points)
        s = self.sigma(p[:, :2])
        return s, s.copy(), self.tau(p[:, 2])


def _factor(value, name: str, grid: np.ndarray):
    """A constant, ``Dip1D`` or callable factor of ``DecoupledScales``, checked on ``grid``."""
    if isinstance(value, Dip1D):
        return value
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        return positive(value, name)
    if not callable(value):
        raise ValueError(f"{name} must be a positive number, a Dip1D or a callable, got {value!r}")
    got = np.asarray(value(grid.copy()), dtype=np.float64)
    if got.shape != grid.shape:
        raise ValueError(f"{name} must map an array (n,) to (n,), got shape {got.shape}")
    bad = ~(np.isfinite(got) & (got > 0))
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(f"{name}({grid[i]}) = {got[i]} must be positive and finite")
    return value


def _apply(factor, u: np.ndarray) -> np.ndarray:
    if isinstance(factor, float):
        return np.full(u.shape, factor)
    return np.asarray(factor(u), dtype=np.float64).reshape(u.shape)


@dataclass(frozen=True)
class DecoupledScales:
    """Decoupled scales sigma_x(x), sigma_y(y), tau(t) of section 5.3.2 (Theorem 5.3.2).

    Each factor is a positive number (constant), a ``Dip1D`` (a parametric dip, positive by
    construction) or a callable ``f(u (n,)) -> (n,)``. Callables are checked at construction on
    x, y in [-20, 20] km (401 points) and t in [0, 72] h (289 points); outside that range they
    are checked wherever the covariance layer evaluates them.

    sigma_x_of_x, sigma_y_of_y : km. Defaults 2.0 (assumed, the base of ``DipScales``).
    tau_of_t : h. Default 4.0 (assumed).
    """

    sigma_x_of_x: float | Dip1D | Callable = BASE_SIGMA_KM
    sigma_y_of_y: float | Dip1D | Callable = BASE_SIGMA_KM
    tau_of_t: float | Dip1D | Callable = BASE_TAU_H

    def __post_init__(self):
        for name, grid in (
            ("sigma_x_of_x", CHECK_X_KM),
            ("sigma_y_of_y", CHECK_X_KM),
            ("tau_of_t", CHECK_T_H),
        ):
            value = _factor(getattr(self, name), f"DecoupledScales.{name}", grid)
            object.__setattr__(self, name, value)

    def __call__(self, points):
        p = _points(points)
        return (
            _apply(self.sigma_x_of_x, p[:, 0]),
            _apply(self.sigma_y_of_y, p[:, 1]),
            _apply(self.tau_of_t, p[:, 2]),
        )


def from_spec(spec):
    """A scale function from a plain mapping (e.g. a TOML suite); objects pass through.

    ``{"constant": {"sigma_x": 1.5, "sigma_y": 1.5, "tau": 3.0}}`` is ``ConstantScales(...)``;
    ``{"dip": {"base_sigma": 2.0, "dips": [{"x0": 0, "y0": 0, "strength": 1, "width": 2}],
    "base_tau": 4.0, "temporal_dip": {"t0": 12, "strength": 2, "width": 2}}}`` is ``DipScales``
    (``"temporal_dip": false`` for none). Unknown kinds or options raise ``ValueError``.
    """
    if not isinstance(spec, dict):
        return spec
    if len(spec) != 1:
        raise ValueError(f"a scales spec names exactly one kind, got {sorted(spec)}")
    ((kind, options),) = spec.items()
    if kind not in ("constant", "dip"):
        raise ValueError(f"unknown scales kind {kind!r}; known: constant, dip")
    if options is not None and not isinstance(options, dict):
        raise ValueError(f"the options of scales {kind!r} must be a mapping, got {options!r}")
    options = dict(options or {})
    try:
        if kind == "constant":
            return ConstantScales(**options)
        if kind == "dip":
            if "dips" in options:
                options["dips"] = tuple(Dip(**d) for d in options["dips"])
            if "temporal_dip" in options:
                td = options["temporal_dip"]
                options["temporal_dip"] = TemporalDip(**td) if td else None
            return DipScales(**options)
    except TypeError as err:
        raise ValueError(f"bad options for scales {kind!r}: {err}") from None
