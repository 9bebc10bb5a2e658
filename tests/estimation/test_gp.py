"""Mapping error (2.7), optimal interpolation, and the incremental ``GPMap``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marl_sampling.estimation.gp import GPMap, estimate, mapping_error, windowed_errors
from marl_sampling.fields.covariance import temporal_covariance
from marl_sampling.fields.scales import ConstantScales, DipScales, TemporalDip
from tests.twins import gp as twin


def grid_points(n=12, half=5.0):
    g = np.linspace(-half, half, n)
    X, Y = np.meshgrid(g, g, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel()])


def at_time(xy, t):
    return np.column_stack([xy, np.full(len(xy), float(t))])


def random_points(rng, n, half=5.0, t_max=24.0):
    return np.column_stack([rng.uniform(-half, half, (n, 2)), np.sort(rng.uniform(0, t_max, n))])


def test_error_in_unit_interval_and_non_increasing_with_measurements():
    rng = np.random.default_rng(0)
    scales = DipScales()
    query = at_time(grid_points(), 12.0)
    meas = random_points(rng, 60, t_max=20.0)
    previous = np.ones(len(query))
    assert np.array_equal(mapping_error(query, meas[:0], scales, 0.05), previous)
    for d in range(5, 61, 5):
        e = mapping_error(query, meas[:d], scales, 0.05)
        assert np.all((e >= 0.0) & (e <= 1.0))
        assert np.all(e <= previous + 1e-12)
        previous = e
    assert previous.mean() < 0.9


def test_near_zero_at_a_measured_point_with_small_noise():
    scales = DipScales()
    meas = np.array([[0.0, 0.0, 12.0], [3.0, -2.0, 11.0], [-4.0, 1.0, 13.0]])
    noise = 1e-6
    e = mapping_error(meas, meas, scales, noise)
    assert np.all(e < 2 * noise)  # a single exact-ish measurement leaves ~ noise / (1 + noise)


def test_stationary_limit_equals_the_textbook_formula():
    """Constant scales: k = exp(-1/2 sum_a (d_a / l_a)^2), var = 1 - k^T (K + s^2 I)^-1 k."""
    rng = np.random.default_rng(1)
    scales = ConstantScales(1.5, 0.8, 3.0)
    lengths = np.array([1.5, 0.8, 3.0])
    meas, query = random_points(rng, 40), random_points(rng, 30)

    def k(a, b):
        d = (a[:, None, :] - b[None, :, :]) / lengths
        return np.exp(-0.5 * np.sum(d**2, axis=2))

    noise = 0.02
    Kinv = np.linalg.inv(k(meas, meas) + noise * np.eye(len(meas)))
    ks = k(meas, query)
    textbook = 1.0 - np.einsum("dq,de,eq->q", ks, Kinv, ks)
    got = mapping_error(query, meas, scales, noise)
    np.testing.assert_allclose(got, textbook, rtol=0, atol=1e-10)
    np.testing.assert_allclose(
        got, twin.mapping_error_dense(query, meas, scales, noise), rtol=0, atol=1e-10
    )


def test_nonstationary_matches_dense_twin():
    rng = np.random.default_rng(2)
    scales = DipScales()
    meas, query = random_points(rng, 50), random_points(rng, 40)
    np.testing.assert_allclose(
        mapping_error(query, meas, scales, 0.01),
        twin.mapping_error_dense(query, meas, scales, 0.01),
        rtol=0,
        atol=1e-10,
    )
    z = rng.normal(size=50)
    np.testing.assert_allclose(
        estimate(query, meas, z, scales, 0.01, mean=0.7),
        twin.estimate_dense(query, meas, z, scales, 0.01, mean=0.7),
        rtol=0,
        atol=1e-9,
    )


def test_estimate_interpolates_with_tiny_noise():
    rng = np.random.default_rng(3)
    scales = DipScales()
    xy = grid_points(4, 4.0)  # 16 well separated points
    meas = at_time(xy, 12.0)
    z = rng.normal(size=len(meas))
    np.testing.assert_allclose(estimate(meas, meas, z, scales, 1e-10), z, atol=1e-6)
    np.testing.assert_allclose(estimate(meas, meas, z, scales, 1e-10, mean=2.0), z, atol=1e-6)
    far = np.array([[500.0, 500.0, 12.0]])
    assert estimate(far, meas, z, scales, 1e-10, mean=2.0)[0] == pytest.approx(2.0)
    assert np.array_equal(estimate(far, meas[:0], z[:0], scales, 0.1, mean=2.0), [2.0])


def test_bad_input_raises():
    s = DipScales()
    q, d = np.zeros((2, 3)), np.ones((3, 3))
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="noise_variance"):
            mapping_error(q, d, s, bad)
    with pytest.raises(ValueError, match="query_points must have shape"):
        mapping_error(np.zeros((2, 2)), d, s, 0.1)
    with pytest.raises(ValueError, match="measurement_points must have shape"):
        mapping_error(q, np.zeros((3, 4)), s, 0.1)
    with pytest.raises(ValueError, match="values must have shape"):
        estimate(q, d, np.zeros(2), s, 0.1)
    with pytest.raises(ValueError, match="scales"):
        mapping_error(q, d, None, 0.1)

    def zero_tau(points):
        n = len(points)
        return np.ones(n), np.ones(n), np.zeros(n)

    with pytest.raises(ValueError, match=r"tau\[0\] = 0.0"):
        mapping_error(q, d, zero_tau, 0.1)
    with pytest.raises(ValueError, match="grid_xy must have shape"):
        GPMap(np.zeros((4, 3)), s, 0.1)
    with pytest.raises(ValueError, match="noise_variance"):
        GPMap(grid_points(3), s, 0.0)
    with pytest.raises(ValueError, match="correlation_threshold"):
        GPMap(grid_points(3), s, 0.1, correlation_threshold=1.0)
    m = GPMap(grid_points(3), s, 0.1)
    m.append(np.array([[0.0, 0.0, 5.0]]))
    with pytest.raises(ValueError, match="time order"):
        m.append(np.array([[0.0, 0.0, 4.0]]))
    with pytest.raises(ValueError, match="values must have shape"):
        m.append(np.array([[0.0, 0.0, 6.0]]), values=np.zeros(2))
    with pytest.raises(ValueError, match="estimate_at needs values"):
        m.estimate_at(5.0)


EPISODE_SCALES = {
    "fig_5_7_defaults": DipScales(),  # window ~21 h: drops only in the last hours
    "short_tau": DipScales(base_tau=1.5, temporal_dip=TemporalDip(12.0, 0.75, 2.0)),
}


@pytest.mark.parametrize("name", list(EPISODE_SCALES))
def test_gpmap_follows_mapping_error_through_an_episode(name):
    """Five vehicles on random walks in [-5, 5]^2 km, one measurement each every 0.25 h for
    24 h: after every append / drop_stale, error_at agrees with a from-scratch mapping_error
    on the kept measurements to 1e-8, and estimate_at with estimate.
    """
    scales = EPISODE_SCALES[name]
    rng = np.random.default_rng(5)
    xy = grid_points(30)
    noise = 0.01
    gmap = GPMap(xy, scales, noise)
    pos = rng.uniform(-5, 5, (5, 2))
    dropped_total, worst = 0, 0.0
    for step in range(96):
        t = 0.25 * step
        pos = np.clip(pos + rng.normal(0, 0.3, pos.shape), -5, 5)
        pts = at_time(pos, t)
        gmap.append(pts, rng.normal(size=5))
        kept_before = gmap.points
        dropped = gmap.drop_stale(t)
        if dropped:  # all dropped ones were stale, the first kept one is not
            ct = temporal_covariance(np.array([t]), kept_before[: dropped + 1, 2], scales)[0]
            assert np.all(ct[:dropped] < gmap.correlation_threshold)
            assert ct[dropped] >= gmap.correlation_threshold
        dropped_total += dropped
        e = gmap.error_at(t)
        ref = mapping_error(at_time(xy, t), gmap.points, scales, noise)
        worst = max(worst, float(np.abs(e - ref).max()))
        if step % 16 == 15:
            np.testing.assert_allclose(
                gmap.estimate_at(t, mean=0.3),
                estimate(at_time(xy, t), gmap.points, gmap.values, scales, noise, mean=0.3),
                rtol=0,
                atol=1e-8,
            )
    assert worst < 1e-8
    assert dropped_total > 0 and len(gmap) + dropped_total == 96 * 5


def test_gpmap_forgets_everything_after_a_long_gap():
    scales = ConstantScales(1.0, 1.0, 1.0)
    gmap = GPMap(grid_points(5), scales, 0.1)
    gmap.append(np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.5]]))
    assert gmap.drop_stale(100.0) == 2 and len(gmap) == 0
    np.testing.assert_array_equal(gmap.error_at(100.0), 1.0)
    gmap.append(np.array([[0.0, 0.0, 100.0]]))
    q = at_time(grid_points(5), 100.0)
    np.testing.assert_allclose(
        gmap.error_at(100.0), mapping_error(q, gmap.points, scales, 0.1), atol=1e-14
    )


@pytest.mark.parametrize("name", list(EPISODE_SCALES))
@pytest.mark.parametrize("threshold", [1e-4, 1e-8])
def test_windowed_errors_equal_each_slice_from_scratch(name, threshold):
    """Eight vehicles for 48 h (a measurement each every 0.25 h), hourly slices: the sliding map
    gives every slice's error as the direct formula on that slice's correlated set, to 1e-8."""
    scales = EPISODE_SCALES[name]
    rng = np.random.default_rng(11)
    pos = rng.uniform(-5, 5, (8, 2))
    pts = []
    for step in range(1, 193):
        pos = np.clip(pos + rng.normal(0, 0.4, pos.shape), -5, 5)
        pts.append(at_time(pos, 0.25 * step))
    pts = np.concatenate(pts)
    xy = grid_points(10)
    times = np.linspace(0.0, 48.0, 49)
    fast = windowed_errors(xy, pts, times, scales, 0.01, threshold)
    ref = twin.windowed_errors_direct(xy, pts, times, scales, 0.01, threshold)
    assert fast.shape == (49, 100)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-8)
    # the windows really slide: neither the first slice nor the last sees every measurement
    rho = temporal_covariance(np.array([0.0, 48.0]), pts[:, 2], scales)
    assert np.all((rho < threshold).any(axis=1))


def test_windowed_errors_empty_slices_and_bad_input():
    scales = ConstantScales(3.0, 3.0, 0.5)
    xy = grid_points(4)
    pts = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.5, 0.5, 20.0]])
    times = [0.0, 1.0, 10.0, 20.0, 40.0]
    out = windowed_errors(xy, pts, times, scales, 0.1, 1e-6)
    ref = twin.windowed_errors_direct(xy, pts, times, scales, 0.1, 1e-6)
    np.testing.assert_allclose(out, ref, atol=1e-12)
    np.testing.assert_array_equal(out[[2, 4]], 1.0)  # nothing correlated: the prior
    assert out[1].min() < 0.5 and out[3].min() < 0.5
    np.testing.assert_array_equal(windowed_errors(xy, np.empty((0, 3)), [0.0], scales, 0.1), 1.0)
    with pytest.raises(ValueError, match="times must be ascending"):
        windowed_errors(xy, pts, [2.0, 1.0], scales, 0.1)
    with pytest.raises(ValueError, match="time order"):
        windowed_errors(xy, pts[::-1], [0.0, 30.0], scales, 0.1, 1e-6)
