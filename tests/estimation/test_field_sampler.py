"""The sequential ground-truth sampler: its draws have the covariance (2.6)."""

from __future__ import annotations

import numpy as np
import pytest

from marl_sampling.fields.covariance import nonstationary_covariance
from marl_sampling.fields.sampler import NUGGET, FieldSampler
from marl_sampling.fields.scales import ConstantScales, DipScales

# Seven space-time points around the dip of Fig. 5.7, drawn in three sequential batches so that
# every batch after the first is drawn from the conditional on the earlier ones.
POINTS = np.array(
    [
        [0.0, 0.0, 10.0],
        [1.0, 0.5, 10.0],
        [-1.0, 1.0, 10.0],
        [0.2, 0.1, 11.0],
        [2.0, -1.0, 11.5],
        [0.0, 0.0, 12.5],
        [0.5, 0.5, 13.0],
    ]
)
BATCHES = (slice(0, 3), slice(3, 5), slice(5, 7))
N_DRAWS = 5000


def test_empirical_covariance_matches_2_6():
    """Independent realisations (one generator each) have covariance (2.6).

    Monte-Carlo tolerance: for unit-variance Gaussians the empirical second moment of a pair
    with correlation rho has standard deviation sqrt((1 + rho^2) / N); every one of the 28
    distinct entries must lie within 4.5 of those (a chance failure probability below 1e-3
    for a correct sampler; the seeds are fixed, so the test is deterministic).
    """
    scales = DipScales()
    seeds = np.random.SeedSequence(20240611).spawn(N_DRAWS)
    draws = np.empty((N_DRAWS, len(POINTS)))
    for i, seed in enumerate(seeds):
        sampler = FieldSampler(scales, 0.0, rng=np.random.default_rng(seed))
        draws[i] = np.concatenate([sampler.sample(POINTS[b]) for b in BATCHES])
    C = nonstationary_covariance(POINTS, POINTS, scales)
    empirical = draws.T @ draws / N_DRAWS
    z = (empirical - C) / np.sqrt((1.0 + C**2) / N_DRAWS)
    assert np.abs(z).max() < 4.5
    assert np.abs(draws.mean(axis=0)).max() < 4.5 / np.sqrt(N_DRAWS)


def test_same_seed_same_field_and_noise():
    a = FieldSampler(DipScales(), 0.1, rng=np.random.default_rng(3))
    b = FieldSampler(DipScales(), 0.1, rng=np.random.default_rng(3))
    for s in BATCHES:
        np.testing.assert_array_equal(a.sample(POINTS[s]), b.sample(POINTS[s]))


def test_a_point_drawn_again_repeats_its_value():
    """Conditioning on the past: the latent field at an already drawn point is that value."""
    f = FieldSampler(ConstantScales(), 0.0, rng=np.random.default_rng(0))
    first = f.sample(POINTS[:3])
    again = f.sample(POINTS[:3], noisy=False)
    np.testing.assert_allclose(again, first, atol=1e-4)


def test_noise_has_the_stated_variance():
    """The noisy value is the latent draw plus N(0, noise_variance)."""
    f = FieldSampler(ConstantScales(1.0, 1.0, 0.5), 0.25, rng=np.random.default_rng(1))
    noise = []
    for j in range(20):  # batches 100 h apart: each forgets the last, so each is cheap
        pts = np.column_stack([np.linspace(-5, 5, 50), np.zeros(50), np.full(50, 100.0 * j)])
        z = f.sample(pts)
        noise.append(z - f.values[-50:])
    noise = np.concatenate(noise)
    assert abs(noise.var() - 0.25) < 4 * 0.25 * np.sqrt(2 / len(noise))
    assert abs(noise.mean()) < 4 * 0.5 / np.sqrt(len(noise))


def test_past_draws_outside_the_window_are_forgotten():
    f = FieldSampler(ConstantScales(1.0, 1.0, 1.0), 0.0, rng=np.random.default_rng(2))
    f.sample(POINTS[:3])
    f.sample(np.array([[0.0, 0.0, 10.5]]))
    assert len(f.points) == 4
    # C_t = exp(-dt^2 / 2) < 1e-6 for dt > 5.26 h (tau = 1 h): everything before t = 10.5 goes
    f.sample(np.array([[0.0, 0.0, 16.0]]))
    np.testing.assert_array_equal(f.points, [[0.0, 0.0, 16.0]])


def test_kept_factor_stays_exact_through_forgetting():
    """White-box: after many batches (forgetting oldest first), the kept upper factor R and
    whitened values u satisfy R^T R = C(kept, kept) + nugget I and R^T u = f_kept, both in the
    factor's order (``WindowCholesky``), which has re-anchored and updated by then.
    """
    scales = DipScales(base_tau=1.5, temporal_dip=None)
    f = FieldSampler(scales, 0.0, rng=np.random.default_rng(4))
    rng = np.random.default_rng(5)
    for step in range(80):
        f.sample(np.column_stack([rng.uniform(-5, 5, (5, 2)), np.full(5, 0.25 * step)]))
    pts = f.points
    assert 0 < len(pts) < 400 and pts[0, 2] > 0.0
    C = nonstationary_covariance(pts, pts, scales) + NUGGET * np.eye(len(pts))
    R, o = f._factor.R, f._factor.order
    assert 0 < f._factor.n_front < len(pts)  # both parts in use
    np.testing.assert_allclose(R.T @ R, C[np.ix_(o, o)], rtol=0, atol=1e-10)
    np.testing.assert_allclose(R.T @ f._u, f.values[o], rtol=0, atol=1e-10)


def test_bad_input_raises():
    with pytest.raises(ValueError, match="rng must be a numpy.random.Generator"):
        FieldSampler(DipScales(), 0.0, rng=np.random.RandomState(0))
    with pytest.raises(ValueError, match="noise_variance"):
        FieldSampler(DipScales(), -1.0, rng=np.random.default_rng())
    with pytest.raises(ValueError, match="window"):
        FieldSampler(DipScales(), 0.0, 1.5, np.random.default_rng())
    with pytest.raises(ValueError, match="scales"):
        FieldSampler(None, 0.0, rng=np.random.default_rng())
    f = FieldSampler(DipScales(), 0.0, rng=np.random.default_rng())
    with pytest.raises(ValueError, match="points must have shape"):
        f.sample(np.zeros((2, 2)))
    f.sample(POINTS[3:5])
    with pytest.raises(ValueError, match="time order"):
        f.sample(POINTS[:3])
