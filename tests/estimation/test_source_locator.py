"""Downwash source localisation, 3.3.1, (3.49)-(3.50): ``estimation.source_locator``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marl_sampling.estimation.source_locator import SourceLocator, probe_measurement
from marl_sampling.wind.downwash import JetDownwash
from tests.twins.downwash import jet_velocity

GRID = np.linspace(-1.5, 1.5, 121)  # 2.5 cm
Z_SOURCE, Z_PROBE = 2.5, 1.5  # the altitudes of 3.3.3's experiment


def sweep(locator, jet, path, rng, sigma=0.1, predict=True):
    for p in path:
        probes = locator.probe_positions(p)
        if predict:
            locator.predict()
        locator.update(probes, probe_measurement(jet, probes, sigma, rng))


def cross_path(centre=(0.0, 0.0), half=1.2, n=120):
    """A pass along x, then one along y, through ``centre`` at the probe altitude (20 Hz)."""
    s = np.linspace(-half, half, n)
    cx, cy = centre
    a = np.column_stack((cx + s, np.full(n, cy), np.full(n, Z_PROBE)))
    b = np.column_stack((np.full(n, cx), cy + s, np.full(n, Z_PROBE)))
    return np.vstack((a, b))


def test_expected_reuses_the_jet_for_every_candidate():
    loc = SourceLocator(np.linspace(-1, 1, 9), np.linspace(-0.5, 0.5, 5), Z_SOURCE,
                        jet=JetDownwash(W0=3.0, C=0.4, mu=0.2))  # fmt: skip
    rng = np.random.default_rng(0)
    probes = np.column_stack((rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), rng.uniform(1, 2.7, 6)))
    got = loc.expected_vertical_airspeed(probes)
    assert got.shape == (45, 6)
    for g, (xs, ys) in enumerate(loc.filter.grid_points()):
        jet = JetDownwash(source=(xs, ys, Z_SOURCE), W0=3.0, C=0.4, mu=0.2)
        np.testing.assert_allclose(got[g], jet.velocity(probes)[:, 2], rtol=1e-13, atol=0)
        twin = jet_velocity(probes, (xs, ys, Z_SOURCE), 3.0, 0.4, 1.225, 0.2)[:, 2]
        np.testing.assert_allclose(got[g], twin, rtol=1e-12, atol=1e-300)
    assert np.all(got[:, probes[:, 2] >= Z_SOURCE] == 0.0)


def test_squared_likelihood():
    loc = SourceLocator([0.0, 1.0], [0.0], Z_SOURCE, sigma=0.2, process_noise=0.0)
    probe = np.array([[0.0, 0.0, Z_PROBE]])
    w = loc.expected_vertical_airspeed(probe)[:, 0]
    z = w[0] + 0.1
    loc.update(probe, [z])
    ll = -((z - w) ** 2) / 0.2**2  # (3.50), squared
    want = np.exp(ll - ll.max())
    np.testing.assert_allclose(loc.posterior().ravel(), want / want.sum(), rtol=1e-12)


@pytest.mark.parametrize(
    ("source", "centre"), [((0.31, -0.17), (0.0, 0.0)), ((-0.52, 0.64), (-0.4, 0.5))]
)
def test_sweep_under_a_hovering_jet_localises_it(source, centre):
    """Two passes that miss the source by 10-30 cm (the jet's half width is 0.3 m)."""
    rng = np.random.default_rng(1)
    jet = JetDownwash(source=(*source, Z_SOURCE))
    loc = SourceLocator(GRID, GRID, Z_SOURCE)
    sweep(loc, jet, cross_path(centre), rng)
    for which in ("map", "mean"):
        err = np.hypot(*(loc.estimate(which) - source))
        assert err < 0.03, (which, err)
    assert loc.filter.rejected_updates == 0
    np.testing.assert_allclose(loc.source(), [*loc.estimate(), Z_SOURCE])
    assert loc.jet_estimate().source[2] == Z_SOURCE


def test_several_probes_break_the_symmetry_of_one_pass():
    """One straight pass with one probe cannot tell y_s from its mirror image; two probes can."""
    rng = np.random.default_rng(2)
    source = (0.1, 0.25)
    jet = JetDownwash(source=(*source, Z_SOURCE))
    s = np.linspace(-1.2, 1.2, 120)
    path = np.column_stack((s, np.zeros_like(s), np.full_like(s, Z_PROBE)))
    one = SourceLocator(GRID, GRID, Z_SOURCE)
    sweep(one, jet, path, rng)
    py = one.marginal(1)
    mirror = np.argmin(np.abs(GRID + 0.25))
    assert py[mirror - 2 : mirror + 3].sum() > 0.2  # the mirror keeps real mass
    two = SourceLocator(GRID, GRID, Z_SOURCE, probe_offsets=[[0, 0.15, 0], [0, -0.15, 0]])
    sweep(two, jet, path, rng)
    assert np.hypot(*(two.estimate() - source)) < 0.05
    assert two.marginal(1)[mirror - 2 : mirror + 3].sum() < 1e-3


def test_no_detection_keeps_the_posterior_flat():
    rng = np.random.default_rng(3)
    jet = JetDownwash(source=(-1.0, -1.0, Z_SOURCE))
    loc = SourceLocator(GRID, GRID, Z_SOURCE)
    s = np.linspace(-1.2, 1.2, 120)
    path = np.column_stack((np.full_like(s, 1.2), s, np.full_like(s, Z_PROBE)))  # 2.2 m away
    sweep(loc, jet, path, rng)
    p = loc.posterior()
    g = p.size
    assert np.all(np.isfinite(p)) and math.isclose(p.sum(), 1.0)
    # no collapse: more than 1.2 m from the track (x < 0) the posterior is flat to 2%; nearer,
    # candidates whose jet would just reach the probe move by a factor of a few with the noise
    off = GRID < 0.0
    assert p[off].max() / p[off].min() < 1.02
    assert p.max() < 10.0 / g  # the noise moves the edge of the excluded band a little
    assert loc.filter.entropy() > 0.9 * math.log(g)
    far = np.hypot(*(np.meshgrid(GRID, GRID, indexing="ij")[i] - (-1.0, -1.0)[i]
                     for i in range(2))) < 0.5  # fmt: skip
    near_track = np.abs(np.meshgrid(GRID, GRID, indexing="ij")[0] - 1.2) < 0.1
    assert p[far].mean() > 10 * p[near_track].mean()  # negative information only on the track


def test_estimate_drifts_but_stays_valid_with_process_noise():
    rng = np.random.default_rng(4)
    jet = JetDownwash(source=(0.0, 0.0, Z_SOURCE))
    loc = SourceLocator(GRID, GRID, Z_SOURCE, process_noise=0.02)
    sweep(loc, jet, cross_path(half=0.6, n=60), rng)
    peak = loc.posterior().max()
    far = np.array([[1.4, 1.4, Z_PROBE]])
    for _ in range(100):  # no detection for 5 s: the posterior widens, does not collapse
        loc.predict()
        loc.update(far, probe_measurement(jet, far, 0.1, rng))
    assert loc.posterior().max() < peak
    assert np.hypot(*loc.estimate()) < 0.1


def test_probe_positions_rotate_offsets():
    loc = SourceLocator(GRID, GRID, Z_SOURCE, probe_offsets=[[0.2, 0, 0], [0, 0, 0.1]])
    p = loc.probe_positions([1.0, 2.0, 1.5], [0.0, 0.0, math.pi / 2])
    np.testing.assert_allclose(p, [[1.0, 2.2, 1.5], [1.0, 2.0, 1.6]], atol=1e-15)


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match="SourceLocator.sigma must be positive"):
        SourceLocator(GRID, GRID, Z_SOURCE, sigma=0)
    with pytest.raises(ValueError, match="SourceLocator.process_noise must be non-negative"):
        SourceLocator(GRID, GRID, Z_SOURCE, process_noise=-0.1)
    with pytest.raises(ValueError, match="SourceLocator.source_altitude must be finite"):
        SourceLocator(GRID, GRID, np.nan)
    with pytest.raises(ValueError, match="SourceLocator.jet must be a JetDownwash"):
        SourceLocator(GRID, GRID, Z_SOURCE, jet="fan")
    with pytest.raises(ValueError, match=r"GridFilter.axes\[1\] must be strictly increasing"):
        SourceLocator(GRID, GRID[::-1], Z_SOURCE)
    loc = SourceLocator(GRID, GRID, Z_SOURCE)
    with pytest.raises(ValueError, match="measured_vertical_airspeed must have shape"):
        loc.update(np.zeros((2, 3)), [0.0])
    with pytest.raises(ValueError, match="SourceLocator.update probe_positions"):
        loc.update([[0.0, 0.0]], [0.0])
    with pytest.raises(ValueError, match="measured_vertical_airspeed has a non-finite"):
        loc.update([[0.0, 0.0, 1.0]], [np.nan])
    with pytest.raises(ValueError, match="rng must be a numpy.random.Generator"):
        probe_measurement(JetDownwash(), [[0, 0, 0]], 0.1, None)
