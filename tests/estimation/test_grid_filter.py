"""Recursive Bayes on a parameter grid, (2.1)-(2.2): ``marl_sampling.estimation.grid_filter``."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from marl_sampling.estimation.grid_filter import (
    BOUNDARIES,
    UNIFORM_AFTER,
    GridFilter,
    transition_matrix,
)


def gauss_log(x, mean, std):
    return -0.5 * ((np.asarray(x) - mean) / std) ** 2


def test_uniform_prior_and_sums_to_one():
    f = GridFilter([np.linspace(0, 1, 11), np.linspace(-2, 2, 7), np.arange(3.0)])
    assert f.shape == (11, 7, 3) and f.size == 231 and f.ndim == 3
    np.testing.assert_allclose(f.posterior(), 1.0 / 231)
    rng = np.random.default_rng(0)
    for _ in range(5):
        assert f.update(rng.normal(0, 30, f.shape))
        assert math.isclose(f.posterior().sum(), 1.0, rel_tol=1e-12)
        assert math.isclose(np.exp(f.log_posterior).sum(), 1.0, rel_tol=1e-12)
        f.predict([0.1, 0.5, 1.0])
        assert math.isclose(f.posterior().sum(), 1.0, rel_tol=1e-12)
    assert f.grid_points().shape == (231, 3)
    for axis in range(3):
        assert math.isclose(f.marginal(axis).sum(), 1.0, rel_tol=1e-12)
    assert f.n_updates == 5 and f.n_predicts == 5 and f.rejected_updates == 0
    assert f.entropy() < math.log(231)


def test_gaussian_update_matches_conjugate_posterior():
    x = np.linspace(-6.0, 8.0, 2801)
    m0, s0 = 0.5, 1.5  # prior
    f = GridFilter([x], log_prior=gauss_log(x, m0, s0))
    sigma = 0.8
    zs = [1.7, 2.4, 0.9]
    for z in zs:
        assert f.update(gauss_log(x, z, sigma))
    prec = 1 / s0**2 + len(zs) / sigma**2
    s1 = math.sqrt(1 / prec)
    m1 = (m0 / s0**2 + sum(zs) / sigma**2) / prec
    dens = np.exp(gauss_log(x, m1, s1)) / (s1 * math.sqrt(2 * math.pi))
    expected = dens * (x[1] - x[0])
    np.testing.assert_allclose(f.posterior(), expected, atol=1e-9, rtol=0)
    np.testing.assert_allclose(f.mean(), [m1], atol=1e-9)
    var = float(f.posterior() @ (x - m1) ** 2)
    assert math.isclose(var, s1**2, rel_tol=1e-6)
    assert abs(f.map()[0] - m1) <= x[1] - x[0]


def test_callable_update_matches_array_update():
    axes = [np.linspace(0, 1, 5), np.linspace(0, 2, 4)]
    a, b = GridFilter(axes), GridFilter(axes)

    def ll(points):
        assert points.shape == (20, 2)
        return -((points[:, 0] - 0.3) ** 2 + (points[:, 1] - 1.1) ** 2) / 0.1

    a.update(ll)
    b.update(ll(b.grid_points()).reshape(5, 4))
    np.testing.assert_allclose(a.posterior(), b.posterior(), rtol=1e-14)
    # a flat (G,) array works too
    c = GridFilter(axes)
    c.update(ll(c.grid_points()))
    np.testing.assert_allclose(c.posterior(), a.posterior(), rtol=1e-14)


@pytest.mark.parametrize("floor", [-np.inf, -1e308, -1.7e308])
def test_likelihood_underflowing_everywhere_leaves_a_valid_posterior(floor):
    x = np.linspace(0, 1, 21)
    f = GridFilter([x])
    f.update(gauss_log(x, 0.4, 0.1))
    before = f.posterior().copy()
    f.update(np.full(21, floor))
    after = f.posterior()
    assert np.all(np.isfinite(after)) and math.isclose(after.sum(), 1.0, rel_tol=1e-12)
    np.testing.assert_allclose(after, before, rtol=1e-12)
    if floor == -np.inf:
        assert f.rejected_updates == 1 and f.n_updates == 1
    else:  # a constant likelihood carries no information: accepted, no change
        assert f.rejected_updates == 0 and f.n_updates == 2


def test_underflow_relative_to_posterior_is_rejected():
    x = np.linspace(0, 1, 11)
    prior = np.full(11, -np.inf)
    prior[:3] = 0.0
    f = GridFilter([x], log_prior=prior)
    ll = np.full(11, -np.inf)
    ll[8:] = 0.0  # the likelihood lives where the posterior is zero
    assert f.update(ll) is False
    assert f.rejected_updates == 1
    np.testing.assert_allclose(f.posterior()[:3], 1 / 3)
    # huge finite differences stay finite and NaN-free
    f2 = GridFilter([x])
    f2.update(np.where(x > 0.5, -1e308, -1.0))
    f2.update(np.where(x > 0.5, -1.0, -1e308))
    p = f2.posterior()
    assert np.all(np.isfinite(p)) and math.isclose(p.sum(), 1.0)


def test_nan_and_plus_inf_raise():
    f = GridFilter([np.linspace(0, 1, 4)])
    with pytest.raises(ValueError, match="log_likelihood"):
        f.update([0.0, np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="log_likelihood"):
        f.update([0.0, np.inf, 0.0, 0.0])
    with pytest.raises(ValueError, match="log_likelihood must have shape"):
        f.update(np.zeros(5))


@pytest.mark.parametrize("boundary", BOUNDARIES)
@pytest.mark.parametrize("std", [0.003, 0.05, 0.4, 3.0])
def test_transition_matrix_conserves_mass(boundary, std):
    x = np.linspace(0.0, 1.0, 41, endpoint=boundary != "wrap")
    t = transition_matrix(x, std, boundary)
    assert t.shape == (41, 41) and np.all(t >= 0)
    np.testing.assert_allclose(t.sum(axis=0), 1.0, rtol=0, atol=1e-13)


def test_transition_matrix_limits_and_boundaries():
    x = np.linspace(0.0, 1.0, 21)
    np.testing.assert_array_equal(transition_matrix(x, 0.0), np.eye(21))
    np.testing.assert_allclose(transition_matrix(x, 1e-6), np.eye(21), atol=1e-12)
    # very wide blur: reflect and wrap tend to uniform
    for b in ("reflect", "wrap"):
        np.testing.assert_allclose(transition_matrix(x, 50.0, b), 1 / 21, rtol=1e-3)
    # reflect: mass from the first point stays, piles up against the wall
    r = transition_matrix(x, 0.1, "reflect")[:, 0]
    assert r[0] > r[1] > r[2]
    # truncate: column 0 is the one-sided Gaussian renormalised
    tr = transition_matrix(x, 0.1, "truncate")[:, 0]
    assert tr[0] > tr[1] and math.isclose(tr.sum(), 1.0)
    # wrap: symmetric about the source across the seam
    xw = np.arange(20) / 20
    w = transition_matrix(xw, 0.1, "wrap")[:, 0]
    np.testing.assert_allclose(w[1:6], w[-1:-6:-1], rtol=1e-12)
    # interior column of a wide grid: variance of the cell-integrated kernel = s^2 + dx^2/12
    xx = np.linspace(-5, 5, 1001)
    col = transition_matrix(xx, 0.3, "reflect")[:, 500]
    var = float(col @ xx**2)
    assert math.isclose(var, 0.09 + 0.01**2 / 12, rel_tol=1e-6)


def _variances(f: GridFilter) -> np.ndarray:
    return np.array([float(f.marginal(i) @ (a - f.mean()[i]) ** 2) for i, a in enumerate(f.axes)])


def test_predict_conserves_mass_and_widens():
    x = np.linspace(-1.0, 1.0, 101)
    y = np.linspace(0.0, 2.0, 51)
    f = GridFilter([x, y], boundary=("reflect", "truncate"))
    f.update(lambda p: -((p[:, 0] - 0.9) ** 2 + (p[:, 1] - 1.0) ** 2) / 1e-3)
    p0 = f.posterior()
    var0 = _variances(f)
    f.predict([0.1, 0.2])
    p1 = f.posterior()
    # predict is exactly the two operators applied (no other loss), and the mass is unchanged
    tx = f.transition_matrix(0, 0.1)
    ty = f.transition_matrix(1, 0.2)
    np.testing.assert_allclose(tx.sum(axis=0), 1.0, atol=1e-13)
    np.testing.assert_allclose(ty.sum(axis=0), 1.0, atol=1e-13)
    np.testing.assert_allclose(p1, tx @ p0 @ ty.T, atol=1e-15)
    assert math.isclose((tx @ p0 @ ty.T).sum(), 1.0, rel_tol=1e-12)
    var1 = _variances(f)
    assert var1[0] > var0[0] + 0.002 and var1[1] > var0[1] + 0.02
    assert p1.max() < p0.max()
    # the blur near the reflecting edge keeps the mass inside: the peak stays near x = 0.9
    assert abs(f.mean()[0] - 0.9) < 0.05


def test_predict_keeps_far_cells_finite():
    x = np.linspace(0.0, 10.0, 201)
    f = GridFilter([x], process_noise=0.05)
    f.update(gauss_log(x, 1.0, 0.01) * 1.0)  # cells beyond ~1.4 are more than 745 nats down
    assert np.all(np.isfinite(f.log_posterior))
    f.predict()
    lp = f.log_posterior
    assert np.all(np.isfinite(lp))
    assert math.isclose(np.exp(lp).sum(), 1.0, rel_tol=1e-12)
    # and a later likelihood favouring a far cell can still move the posterior there
    for _ in range(3):
        f.update(gauss_log(x, 8.0, 0.01) * 1e3)
    assert abs(f.map()[0] - 8.0) < 0.1


def test_marginals_of_separable_posterior():
    x = np.linspace(0.0, 3.0, 31)
    y = np.linspace(-1.0, 1.0, 21)
    px = np.exp(gauss_log(x, 1.2, 0.4))
    py = np.exp(gauss_log(y, -0.3, 0.25)) * (1 + 0.5 * np.sin(4 * y))
    f = GridFilter([x, y])
    f.update(np.log(px)[:, None] + np.log(py)[None, :])
    np.testing.assert_allclose(f.marginal(0), px / px.sum(), rtol=1e-12)
    np.testing.assert_allclose(f.marginal(1), py / py.sum(), rtol=1e-12)
    np.testing.assert_allclose(f.marginal(-1), f.marginal(1))
    np.testing.assert_allclose(f.posterior(), np.outer(px, py) / (px.sum() * py.sum()), rtol=1e-12)
    i, j = np.argmax(px), np.argmax(py)
    np.testing.assert_array_equal(f.map(), [x[i], y[j]])
    np.testing.assert_allclose(f.mean(), [px @ x / px.sum(), py @ y / py.sum()], rtol=1e-12)


def test_circular_mean_on_a_wrap_axis():
    a = np.arange(36) * (2 * math.pi / 36)
    f = GridFilter([a], boundary="wrap")
    d = (a - 0.05 + math.pi) % (2 * math.pi) - math.pi  # mass around 0.05 rad, across the seam
    f.update(-(d**2) / (2 * 0.2**2))
    m = f.mean()[0]
    assert abs(((m - 0.05 + math.pi) % (2 * math.pi)) - math.pi) < 0.01
    assert -0.5 * a[1] <= m < 2 * math.pi - 0.5 * a[1]
    f.predict(0.3)
    assert abs(((f.mean()[0] - 0.05 + math.pi) % (2 * math.pi)) - math.pi) < 0.01


def test_reset_and_log_prior():
    x = np.linspace(0, 1, 5)
    f = GridFilter([x], log_prior=np.log([1, 2, 3, 2, 1.0]))
    np.testing.assert_allclose(f.posterior(), np.array([1, 2, 3, 2, 1]) / 9)
    f.update([0, 0, 0, 0, -1.0])
    f.reset()
    np.testing.assert_allclose(f.posterior(), 0.2)
    assert f.n_updates == 0


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match=r"GridFilter.axes\[1\] must be strictly increasing"):
        GridFilter([np.arange(3.0), [0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match=r"GridFilter.axes\[0\]"):
        GridFilter([[0.0, np.nan]])
    with pytest.raises(ValueError, match=r"GridFilter.axes\[0\] must be a 1-D array"):
        GridFilter([0.0, 1.0, 2.0])  # three scalars are not one axis
    with pytest.raises(ValueError, match="GridFilter.axes must hold at least one"):
        GridFilter([])
    with pytest.raises(ValueError, match="GridFilter.boundary"):
        GridFilter([np.arange(3.0)], boundary="absorb")
    with pytest.raises(ValueError, match="uniformly spaced"):
        GridFilter([[0.0, 1.0, 3.0]], boundary="wrap")
    with pytest.raises(ValueError, match="GridFilter.process_noise"):
        GridFilter([np.arange(3.0)], process_noise=-1.0)
    with pytest.raises(ValueError, match="log_prior must be finite somewhere"):
        GridFilter([np.arange(3.0)], log_prior=np.full(3, -np.inf))
    with pytest.raises(ValueError, match="log_prior must have shape"):
        GridFilter([np.arange(3.0)], log_prior=np.zeros(4))
    f = GridFilter([np.arange(3.0), np.arange(2.0)])
    with pytest.raises(ValueError, match="process_noise must be a scalar or have 2"):
        f.predict([0.1, 0.1, 0.1])
    with pytest.raises(ValueError, match="axis must be in"):
        f.marginal(2)


@pytest.mark.parametrize("boundary", ["reflect", "wrap"])
def test_a_huge_random_walk_mixes_in_one_step(boundary):
    """``process_noise=1e308`` was an OverflowError, 1e6 a blur over millions of images."""
    x = np.linspace(0.0, 10.0, 21)
    extent = 21 * 0.5 if boundary == "wrap" else 10.5
    just_below = transition_matrix(x, UNIFORM_AFTER * extent * (1 - 1e-9), boundary)
    at = transition_matrix(x, UNIFORM_AFTER * extent, boundary)
    np.testing.assert_allclose(at, just_below, rtol=0, atol=1e-12)  # continuous at the switch
    start = time.perf_counter()
    for std in (1e6, 1e300):
        t = transition_matrix(x, std, boundary)
        np.testing.assert_allclose(t.sum(axis=0), 1.0)
        np.testing.assert_array_equal(t, at)
    assert time.perf_counter() - start < 1.0
    f = GridFilter([x], boundary=boundary)
    f.update(-((x - 3.0) ** 2))
    f.predict(1e300)
    np.testing.assert_allclose(f.posterior(), at[:, 0])
