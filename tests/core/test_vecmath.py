"""``marl_sampling._vecmath``: the vectorisable exp, log, sin and cos against NumPy's (the C
library's)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from marl_sampling._vecmath import (
    EXP_MIN,
    SINCOS_MAX,
    exp_normal,
    log_normal,
    sin_cos,
    sin_cos_reduced,
)

# compiled as the predict step compiles its loops (NumPy's error model, fused multiply-adds)
FLAGS = dict(error_model="numpy", fastmath={"contract"})


@njit(**FLAGS)
def _exp(x, out):
    for i in range(x.shape[0]):
        out[i] = exp_normal(x[i])


@njit(**FLAGS)
def _log(x, out):
    for i in range(x.shape[0]):
        out[i] = log_normal(x[i])


@njit(**FLAGS)
def _sincos(x, s, c):
    for i in range(x.shape[0]):
        s[i], c[i] = sin_cos_reduced(x[i])


@njit(cache=True)
def _sincos_checked(x, s, c):
    for i in range(x.shape[0]):
        s[i], c[i] = sin_cos(x[i])


def _apply2(fn, x):
    s, c = np.empty_like(x), np.empty_like(x)
    fn(x, s, c)
    return s, c


def _apply(fn, x):
    out = np.empty_like(x)
    fn(x, out)
    return out


def _ulps(a, b):
    """Distance in units in the last place between float64 arrays of one sign."""
    return np.abs(a.view(np.int64) - b.view(np.int64))


def _signed_ulps(a, b):
    """Distance in ulps between float64 arrays of any signs (the bits as a monotone integer)."""
    ai, bi = a.view(np.int64), b.view(np.int64)
    lo = np.int64(-(2**63))
    return np.abs(np.where(ai < 0, lo - ai, ai) - np.where(bi < 0, lo - bi, bi))


def test_exp_is_within_one_ulp_of_the_c_library():
    rng = np.random.default_rng(0)
    x = np.concatenate(
        [
            rng.uniform(EXP_MIN, 0.0, 200_000),
            rng.uniform(-30.0, 0.0, 200_000),  # a predict step's exponents
            rng.uniform(-1e-6, 1e-6, 20_000),
            rng.uniform(0.0, 709.0, 20_000),
            np.arange(-1000, 1001) * math.log(2.0) / 2,  # reduction boundaries
        ]
    )
    x = x[(x >= EXP_MIN) & (x <= 709.0)]
    got, want = _apply(_exp, x), np.exp(x)
    assert _ulps(got, want).max() <= 1
    assert np.mean(got == want) > 0.85  # mostly the same bits, as a sanity check of the scale


def test_log_is_within_one_ulp_of_the_c_library():
    rng = np.random.default_rng(1)
    x = np.concatenate(
        [
            np.exp(rng.uniform(-700.0, 0.0, 200_000)),
            rng.uniform(0.5, 2.0, 200_000),
            1.0 + rng.uniform(-1e-7, 1e-7, 20_000),  # log near 1: f - s (f - T) carries it
            np.exp(rng.uniform(0.0, 709.0, 20_000)),
            [np.finfo(float).tiny, np.finfo(float).max, math.sqrt(2.0), math.sqrt(0.5)],
        ]
    )
    got, want = _apply(_log, x), np.log(x)
    pos, neg = want > 0, want < 0
    assert _ulps(got[pos], want[pos]).max() <= 1
    assert _ulps(got[neg], want[neg]).max() <= 1
    assert np.mean(got == want) > 0.85


def test_exact_values_and_edges():
    assert _apply(_exp, np.array([0.0]))[0] == 1.0
    assert _apply(_log, np.array([1.0]))[0] == 0.0
    # powers of two: the exponent path alone, k ln 2
    k = np.arange(-1020, 1020)
    got = _apply(_log, np.ldexp(1.0, k))
    assert np.all(np.abs(got - k * math.log(2.0)) <= np.abs(k) * 2e-16 + 1e-300)
    # below the range: exp(-708), NaN passes through (the predict step checks for it)
    below = _apply(_exp, np.array([-709.0, -1e4, np.nan]))
    assert below[0] == below[1] == _apply(_exp, np.array([EXP_MIN]))[0]
    assert math.isnan(below[2])


@pytest.mark.parametrize("x", [-707.9, -350.0, -1.0, -1e-300, 1.0, 700.0])
def test_exp_and_log_invert_each_other(x):
    y = _apply(_exp, np.array([x]))
    assert abs(_apply(_log, y)[0] - x) <= 4e-16 * max(1.0, abs(x))


def test_sin_cos_is_within_one_ulp_of_the_c_library():
    rng = np.random.default_rng(2)
    k = np.arange(-600_000, 600_001, 7) * (math.pi / 2)
    x = np.concatenate(
        [
            rng.uniform(-4.0, 4.0, 200_000),
            rng.uniform(-120.0, 120.0, 200_000),  # a gust's omega t + phi over an episode
            rng.uniform(-SINCOS_MAX, SINCOS_MAX, 200_000),
            rng.uniform(-1e-6, 1e-6, 20_000),
            k,  # next to multiples of pi / 2: the reduction's cancellation
            np.nextafter(k, np.inf),
            np.nextafter(k, -np.inf),
            (np.arange(-2000, 2001) + 0.5) * (math.pi / 2),  # the quadrant boundaries
            [0.0, -0.0, SINCOS_MAX, -SINCOS_MAX, 5e-324],
        ]
    )
    s, c = _apply2(_sincos, x)
    assert _signed_ulps(s, np.sin(x)).max() <= 1
    assert _signed_ulps(c, np.cos(x)).max() <= 1
    assert np.mean(s == np.sin(x)) > 0.9 and np.mean(c == np.cos(x)) > 0.9
    assert _apply2(_sincos, np.array([0.0]))[0][0] == 0.0
    assert _apply2(_sincos, np.array([0.0]))[1][0] == 1.0


def test_sin_cos_is_the_c_library():
    """``sin_cos`` (the scalar code's pair) is libm's at every argument, in and out of the
    reduced kernel's range."""
    x = np.array([0.3, -3.0, 1e5, SINCOS_MAX * 1.5, -1e12, 1e300, np.inf, -np.inf, np.nan])
    s, c = _apply2(_sincos_checked, x)
    with np.errstate(invalid="ignore"):  # sin(inf) = NaN
        want_s = np.array([math.sin(v) if math.isfinite(v) else math.nan for v in x])
        want_c = np.array([math.cos(v) if math.isfinite(v) else math.nan for v in x])
    np.testing.assert_array_equal(s, want_s)
    np.testing.assert_array_equal(c, want_c)
