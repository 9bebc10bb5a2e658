"""``marl_sampling._vecmath``: the vectorisable exp and log against NumPy's (the C library's)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from marl_sampling._vecmath import EXP_MIN, exp_normal, log_normal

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


def _apply(fn, x):
    out = np.empty_like(x)
    fn(x, out)
    return out


def _ulps(a, b):
    """Distance in units in the last place between float64 arrays of one sign."""
    return np.abs(a.view(np.int64) - b.view(np.int64))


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
