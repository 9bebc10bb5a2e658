"""Sampling speed, Theorem 5.2.1, splay and lag splay: (5.1)–(5.3), (5.31)–(5.33), (5.38)–(5.39)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marl_sampling.coverage.formation import (
    Spirograph,
    lag_order_parameter,
    lag_splay_control,
    lag_splay_lags,
    lags,
    min_vehicles_brute_force,
    order_parameter,
    phase_order,
    sampling_speed,
    splay_control,
    splay_phases,
    splay_potential,
    swath_coverage,
    vehicles_to_cover,
)

TWO_PI = 2 * math.pi
FAST = {"n_space": 200, "n_time": 100, "rate": 4.0}


def test_sampling_speed_5_1():
    assert sampling_speed(3.0, 4.0, 2.0) == pytest.approx(6.0)
    np.testing.assert_allclose(sampling_speed([1.0, 2.0], 1.0, 2.0), [0.5, 1.0])


@pytest.mark.parametrize(
    "sigma, tau, speed",
    [(0.45, 0.05, 0.5), (0.1, 0.7, 1.0)],  # s = 0.056 (spatially), s = 7 (temporally constrained)
)
def test_theorem_5_2_1_is_the_minimum_in_both_regimes(sigma, tau, speed):
    """A brute-force count of covering vehicles in splay equals Theorem 5.2.1's N."""
    n = vehicles_to_cover(TWO_PI, sigma, tau, speed)
    assert n == min_vehicles_brute_force(TWO_PI, sigma, tau, speed, **FAST)
    assert swath_coverage(TWO_PI, sigma, tau, speed, n - 1, **FAST) < 1.0


def test_theorem_5_2_1_always_suffices():
    """Near s = 1 the elliptic swath is wider than max(sigma, v tau): N covers, and is within a
    factor sqrt(2) of the brute-force minimum."""
    rng = np.random.default_rng(0)
    for _ in range(4):
        sigma, tau, speed = rng.uniform(0.4, 0.9), rng.uniform(0.3, 0.9), rng.uniform(0.5, 1.5)
        n = vehicles_to_cover(TWO_PI, sigma, tau, speed)
        assert swath_coverage(TWO_PI, sigma, tau, speed, n, **FAST) == 1.0
        n_min = min_vehicles_brute_force(TWO_PI, sigma, tau, speed, **FAST)
        assert n_min <= n <= math.ceil(math.sqrt(2) * n_min)


def test_theorem_5_2_1_on_a_dimensional_path():
    # the env's default: a 60 km path, sigma 2 km, tau 4 h, 3 km/h: s = 6, T = 20 h -> 5
    assert vehicles_to_cover(60.0, 2.0, 4.0, 3.0) == 5
    assert vehicles_to_cover(60.0, 2.0, 0.1, 3.0) == 30  # s = 0.15: L / sigma


def test_splay_control_is_minus_the_gradient_of_5_2():
    rng = np.random.default_rng(1)
    for n in (2, 5, 12):
        th = rng.uniform(0, TWO_PI, n)
        h = 1e-6
        grad = [
            (splay_potential(th + h * e) - splay_potential(th - h * e)) / (2 * h) for e in np.eye(n)
        ]
        np.testing.assert_allclose(splay_control(th), -np.array(grad), atol=1e-8)
    assert splay_potential(splay_phases(7)) == pytest.approx(0.0, abs=1e-24)
    np.testing.assert_allclose(splay_control(np.array([1.0])), 0.0)


def integrate(theta, rate, steps, dt=0.05):
    for _ in range(steps):
        theta = theta + dt * rate(theta)
    return theta


@pytest.mark.parametrize("n", [3, 5, 12])
def test_random_phases_converge_to_splay(n):
    """(5.3) plus a constant drift: |p_m| -> 0 for every m <= N/2, equal spacing 2 pi / N."""
    rng = np.random.default_rng(n)
    th = integrate(rng.uniform(0, TWO_PI, n), lambda t: 0.7 + splay_control(t), 4000)
    for m in range(1, n // 2 + 1):
        assert abs(phase_order(th, m)) < 1e-6
    gaps = np.diff(np.sort(np.mod(th, TWO_PI)))
    np.testing.assert_allclose(gaps, TWO_PI / n, atol=1e-5)
    assert abs(order_parameter(th)) < 1e-6  # (5.38)


def test_the_printed_sign_of_5_3_synchronises():
    """(5.3) as printed is +dS/dtheta: it drives the phases together (|p_1| -> 1)."""
    rng = np.random.default_rng(4)
    th = integrate(rng.uniform(0, TWO_PI, 6), lambda t: -splay_control(t), 4000)
    assert abs(order_parameter(th)) > 1 - 1e-6


def test_lag_splay_5_31_converges_and_order_parameters_5_39():
    n = 5
    rng = np.random.default_rng(5)
    th = np.sort(rng.uniform(0, TWO_PI, n))[::-1]  # chain order: k + 1 trails k
    th = integrate(th, lambda t: 0.3 + lag_splay_control(t), 4000)
    np.testing.assert_allclose(lags(th), lag_splay_lags(n), atol=1e-6)
    assert abs(lag_order_parameter(th)) < 1e-6
    assert abs(lag_order_parameter(splay_phases(n))) == pytest.approx(1.0)  # vehicle splay
    assert lag_splay_lags(n).sum() == pytest.approx(TWO_PI)
    assert len(set(np.round(lag_splay_lags(n), 9))) == n
    with pytest.raises(ValueError, match="multiple of 2 pi"):
        lag_splay_control(th, desired=np.ones(n))


def test_spirograph_holds_lag_splay_on_the_rotating_circle():
    sp = Spirograph(
        centre=(0.0, 0.0),
        offset=2.5,
        radius=2.5,
        omega_c=0.3,
        omega_0=0.5,
        gain_l=2.0,
        gain_lag=1.0,
    )
    rng = np.random.default_rng(6)
    xy = rng.uniform(-5, 5, (5, 2))
    order = np.argsort(-sp.phases(xy, 0.0))
    dt, t, track = 0.01, 0.0, []
    for _ in range(4000):
        xy = xy + dt * sp.velocity(xy, t, order)
        t += dt
        track.append(xy.copy())
    c = sp.circle_centre(t)
    np.testing.assert_allclose(np.linalg.norm(xy - c, axis=1), 2.5, atol=0.02)
    th = sp.phases(xy, t)[order]
    np.testing.assert_allclose(lags(th), lag_splay_lags(5), atol=0.02)
    r = np.linalg.norm(np.concatenate(track[-2000:]), axis=1)
    assert r.min() < 0.6 and r.max() > 4.6  # the spirograph sweeps the disc of radius d + rho
