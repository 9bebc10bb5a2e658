"""Bayesian estimation of decorrelation scales (5.34)-(5.36) and the KL metric (5.37)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marl_sampling.estimation.scales import (
    BLOCK,
    ScaleFilter,
    constant_scale_filter,
    constant_scales,
    dip_scale_filter,
    kl_metric,
    scale_posterior,
)
from marl_sampling.fields.covariance import nonstationary_covariance
from marl_sampling.fields.sampler import FieldSampler
from marl_sampling.fields.scales import ConstantScales, Dip, DipScales

NOISE = 0.01


def sampled_field(scales, n_steps=40, dt=0.5, seed=0, step_km=1.0):
    """Five vehicles on random walks in [-5, 5]^2 km measuring a field drawn by FieldSampler."""
    rng = np.random.default_rng(seed)
    sampler = FieldSampler(scales, NOISE, rng=rng)
    pos = rng.uniform(-5, 5, (5, 2))
    points, values = [], []
    for step in range(n_steps):
        pos = np.clip(pos + rng.normal(0, step_km, pos.shape), -5, 5)
        pts = np.column_stack([pos, np.full(5, dt * step)])
        points.append(pts)
        values.append(sampler.sample(pts))
    return np.concatenate(points), np.concatenate(values)


def dense_log_likelihood(points, values, scales):
    """-1/2 z^T M^-1 z - 1/2 log|M|, (5.34) as docs/ARCHITECTURE.md corrects it, by dense
    linear algebra."""
    M = nonstationary_covariance(points, points, scales) + NOISE * np.eye(len(points))
    sign, logdet = np.linalg.slogdet(M)
    assert sign > 0
    return -0.5 * values @ np.linalg.solve(M, values) - 0.5 * logdet


def test_log_likelihood_is_the_corrected_5_34_and_recursion_equals_batch():
    points, values = sampled_field(ConstantScales(1.5, 1.5, 4.0), n_steps=16)
    sigma, tau = [1.0, 1.5, 2.0], [2.0, 4.0]
    batch = scale_posterior(points, values, NOISE, constant_scales, {"sigma": sigma, "tau": tau})
    for i, s in enumerate(sigma):
        for j, t in enumerate(tau):
            expect = dense_log_likelihood(points, values, ConstantScales(s, s, t))
            assert batch.log_likelihood[i, j] == pytest.approx(expect, abs=1e-8)
    filt = constant_scale_filter(sigma, tau, NOISE)
    for a, b in ((0, 3), (3, 10), (10, 10), (10, 80)):  # uneven pieces, one larger than BLOCK
        post = filt.update(points[a:b], values[a:b])
    assert 80 - 10 > BLOCK and len(filt) == 80
    np.testing.assert_allclose(post.log_likelihood, batch.log_likelihood, rtol=0, atol=1e-8)
    np.testing.assert_allclose(post.log_posterior, batch.log_posterior, rtol=0, atol=1e-8)


def test_posterior_is_normalised_and_marginals_sum_over_the_other_axis():
    points, values = sampled_field(ConstantScales(1.5, 1.5, 4.0), n_steps=8)
    prior = np.log(np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]))
    post = scale_posterior(
        points, values, NOISE, constant_scales, {"sigma": [1, 1.5, 2], "tau": [2, 4]}, prior
    )
    p = post.probabilities
    assert p.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(post.marginal("sigma"), p.sum(axis=1), atol=1e-14)  # (5.36)
    np.testing.assert_allclose(post.marginal("tau"), p.sum(axis=0), atol=1e-14)
    flat = scale_posterior(
        points, values, NOISE, constant_scales, {"sigma": [1, 1.5, 2], "tau": [2, 4]}
    )
    expect = np.exp(flat.log_posterior) * np.exp(prior)  # (5.35): likelihood times prior
    np.testing.assert_allclose(p, expect / expect.sum(), atol=1e-12)
    with pytest.raises(ValueError, match="unknown axis"):
        post.marginal("width")


def test_posterior_mode_finds_the_true_scale_and_kl_falls():
    """Field drawn by FieldSampler with sigma = 1.5 km, tau = 4 h (200 noisy measurements over
    20 h): the posterior mode of sigma (grid spacing 7%) lies within 10% of 1.5 km, and the
    KL metric (5.37) falls as the data come in (after 10, 40 and 200 measurements).
    """
    true_sigma = 1.5
    points, values = sampled_field(ConstantScales(true_sigma, true_sigma, 4.0), seed=0)
    filt = constant_scale_filter(np.geomspace(0.75, 3.0, 21), np.geomspace(2.0, 8.0, 7), NOISE)
    kl = []
    for a, b in ((0, 10), (10, 40), (40, 200)):
        post = filt.update(points[a:b], values[a:b])
        kl.append(post.kl_metric("sigma"))
    assert abs(post.mode()["sigma"] / true_sigma - 1.0) < 0.10
    assert abs(post.marginal_mode("sigma") / true_sigma - 1.0) < 0.10
    assert kl[0] > kl[1] > kl[2]
    assert kl[2] < 0.05 * kl[0]


def test_kl_metric_limits():
    x = np.linspace(0.5, 3.0, 11)
    delta = np.zeros(11)
    delta[4] = 1.0
    assert kl_metric(x, delta) < 1e-3  # a posterior on one node: K ~ 0
    assert kl_metric(x, np.full(11, 1 / 11)) == math.inf  # flat: KL(P || P_1) = 0
    wide = np.exp(-((x - 1.5) ** 2) / (2 * 0.8**2))
    narrow = np.exp(-((x - 1.5) ** 2) / (2 * 0.2**2))
    assert kl_metric(x, narrow / narrow.sum()) < kl_metric(x, wide / wide.sum())
    assert kl_metric([2.0], [1.0]) == 0.0
    with pytest.raises(ValueError, match="sum to 1"):
        kl_metric(x, np.ones(11))
    with pytest.raises(ValueError, match="strictly increasing"):
        kl_metric(x[::-1], delta)
    with pytest.raises(ValueError, match="dirac_width"):
        kl_metric(x, delta, dirac_width=0.0)


def test_dip_parameters_location_estimate_and_invalid_candidates():
    """A field with one dip of (5.15) at (0, 0): over candidate dip locations the posterior
    prefers the true one; candidates whose dip is as deep as the base scale are excluded.
    """
    truth = DipScales(2.0, (Dip(0.0, 0.0, 1.2, 1.5),), base_tau=4.0, temporal_dip=None)
    points, values = sampled_field(truth, seed=1)
    filt = dip_scale_filter(
        base_sigma=2.0,
        x0=[-3.0, 0.0, 3.0],
        y0=[-3.0, 0.0, 3.0],
        strength=[1.2, 2.5],
        width=1.5,
        tau=4.0,
        noise_variance=NOISE,
    )
    post = filt.update(points, values)
    assert post.log_posterior.shape == (1, 3, 3, 2, 1, 1)
    assert np.all(np.isneginf(post.log_posterior[..., 1, :, :]))  # strength 2.5 >= 2.0
    assert post.mode()["x0"] == 0.0 and post.mode()["y0"] == 0.0
    assert post.marginal("x0").sum() == pytest.approx(1.0)


def test_bad_input_raises():
    with pytest.raises(ValueError, match="noise_variance"):
        constant_scale_filter([1.0], [1.0], 0.0)
    with pytest.raises(ValueError, match="strictly increasing"):
        constant_scale_filter([1.0, 1.0], [1.0], 0.1)
    with pytest.raises(ValueError, match="log_prior"):
        constant_scale_filter([1.0, 2.0], [1.0], 0.1, log_prior=np.zeros(3))
    with pytest.raises(ValueError, match="no candidate"):
        constant_scale_filter([-1.0, 0.0], [1.0], 0.1)
    with pytest.raises(ValueError, match="axes"):
        ScaleFilter(constant_scales, {}, 0.1)
    filt = constant_scale_filter([1.0, 2.0], [1.0], 0.1)
    with pytest.raises(ValueError, match="values must have shape"):
        filt.update(np.zeros((2, 3)), np.zeros(3))


def test_pruning_drops_hopeless_candidates_without_changing_the_posterior():
    """PRUNE_NATS: candidates 40 nats behind the best are dropped (their factors freed); the
    posterior equals the exact recursion's to 1e-15 (the dropped mass is below 4e-18 each)."""
    points, values = sampled_field(ConstantScales(1.5, 1.5, 4.0), n_steps=40, seed=2)
    sigma, tau = np.arange(0.5, 3.01, 0.25), [2.0, 4.0, 8.0]
    exact = constant_scale_filter(sigma, tau, NOISE, prune_nats=None)
    pruned = constant_scale_filter(sigma, tau, NOISE)
    for a in range(0, 200, 20):
        post_exact = exact.update(points[a : a + 20], values[a : a + 20])
        post = pruned.update(points[a : a + 20], values[a : a + 20])
        np.testing.assert_allclose(post.probabilities, post_exact.probabilities, atol=1e-15)
        assert post.mode() == post_exact.mode()
    assert exact.tracked == 33
    assert pruned.tracked < 10  # most of the grid is hopeless after 200 measurements
    dropped = np.isneginf(post.log_likelihood)
    assert dropped.sum() == 33 - pruned.tracked
    gap = post_exact.log_posterior[dropped].max() - post_exact.log_posterior.max()
    assert gap < -40.0
    assert sum(L.size for L in pruned._L) < sum(L.size for L in exact._L) / 3
    with pytest.raises(ValueError, match="prune_nats"):
        constant_scale_filter(sigma, tau, NOISE, prune_nats=0.0)
