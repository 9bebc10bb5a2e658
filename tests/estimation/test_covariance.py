"""The nonstationary covariance (2.6), its split C = C_s C_t, and the scale functions of (5.15)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marl_sampling.fields.covariance import (
    ScaledScales,
    WindowCholesky,
    chol_update_upper,
    covariance_scales,
    nonstationary_covariance,
    pairwise_se,
    se_kernel,
    solve_lower,
    spatial_covariance,
    temporal_covariance,
)
from marl_sampling.fields.scales import (
    ConstantScales,
    DecoupledScales,
    Dip,
    Dip1D,
    DipScales,
    TemporalDip,
)
from tests.twins import gp as twin


def random_points(rng, n, half=5.0, t_max=24.0):
    return np.column_stack(
        [rng.uniform(-half, half, n), rng.uniform(-half, half, n), rng.uniform(0, t_max, n)]
    )


SCALES = [
    ConstantScales(1.5, 0.8, 3.0),
    DipScales(),
    DipScales(2.5, (Dip(-2, 1, 1.0, 1.5), Dip(3, -2, 0.8, 1.0)), 5.0, TemporalDip(8, 3, 4)),
    DecoupledScales(Dip1D(2.0, 1.0, 1.2, 2.0), lambda y: 1.0 + 0.05 * y**2, Dip1D(4, 12, 2, 3)),
]


@pytest.mark.parametrize("scales", SCALES, ids=["constant", "dip", "two_dips", "decoupled"])
def test_kernel_matches_the_matrix_form_of_2_6(scales):
    """The per-axis kernel equals (2.6) built from 3 x 3 determinants and inverses."""
    rng = np.random.default_rng(1)
    a, b = random_points(rng, 40), random_points(rng, 30)
    got = nonstationary_covariance(a, b, scales)
    np.testing.assert_allclose(got, twin.covariance_matrix_form(a, b, scales), rtol=0, atol=1e-13)
    np.testing.assert_allclose(got, twin.covariance(a, b, scales), rtol=0, atol=1e-14)


@pytest.mark.parametrize("scales", SCALES, ids=["constant", "dip", "two_dips", "decoupled"])
def test_split_into_spatial_and_temporal_factors(scales):
    rng = np.random.default_rng(2)
    a, b = random_points(rng, 25), random_points(rng, 20)
    cs, ct = spatial_covariance(a, b, scales), temporal_covariance(a, b, scales)
    np.testing.assert_allclose(nonstationary_covariance(a, b, scales), cs * ct, atol=1e-15)
    np.testing.assert_allclose(cs, twin.spatial(a, b, scales), atol=1e-14)
    np.testing.assert_allclose(ct, twin.temporal(a, b, scales), atol=1e-14)
    # positions alone and times alone give the same factors
    np.testing.assert_allclose(spatial_covariance(a[:, :2], b[:, :2], scales), cs, atol=0)
    np.testing.assert_allclose(temporal_covariance(a[:, 2], b[:, 2], scales), ct, atol=0)


def test_unit_diagonal_symmetry_and_positive_definiteness():
    rng = np.random.default_rng(3)
    p = random_points(rng, 120)
    C = nonstationary_covariance(p, p, DipScales())
    np.testing.assert_allclose(np.diag(C), 1.0, atol=1e-15)
    np.testing.assert_allclose(C, C.T, atol=1e-15)
    assert np.linalg.eigvalsh(C).min() > -1e-10
    assert np.all((C > 0) & (C <= 1.0 + 1e-15))


def test_stationary_limit_and_scale_meaning():
    """Constant scales: C = exp(-1/2 sum (d_a / s_a)^2), e^-1/2 at one scale along any axis."""
    s = ConstantScales(2.0, 1.0, 3.0)
    o = np.zeros((1, 3))
    for axis, scale in enumerate((2.0, 1.0, 3.0)):
        q = np.zeros((1, 3))
        q[0, axis] = scale
        assert nonstationary_covariance(o, q, s)[0, 0] == pytest.approx(math.exp(-0.5), abs=1e-15)
    q = np.array([[1.0, -0.5, 2.0]])
    expect = math.exp(-0.5 * ((1 / 2) ** 2 + 0.5**2 + (2 / 3) ** 2))
    assert nonstationary_covariance(o, q, s)[0, 0] == pytest.approx(expect, abs=1e-15)


@pytest.mark.parametrize("scales", SCALES, ids=["constant", "dip", "two_dips", "decoupled"])
def test_the_one_over_e_reading_is_2_6_without_its_half(scales):
    """``covariance_scales(scales, "one_over_e")`` makes this module's functions evaluate (2.6)
    with exp(-Q) in place of exp(-Q / 2), the matrix form's reference."""
    rng = np.random.default_rng(5)
    a, b = random_points(rng, 30), random_points(rng, 20)
    got = nonstationary_covariance(a, b, covariance_scales(scales, "one_over_e"))
    want = twin.covariance_matrix_form(a, b, scales, exponent=1.0)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
    assert np.abs(got - nonstationary_covariance(a, b, scales)).max() > 0.05
    assert covariance_scales(scales, "printed") is scales


def test_one_over_e_at_one_scale_and_bad_forms():
    """Section 2.2: the scales are the separations at which C = 1/e (constant scales)."""
    s = covariance_scales(ConstantScales(2.0, 1.0, 3.0), "one_over_e")
    o = np.zeros((1, 3))
    for axis, scale in enumerate((2.0, 1.0, 3.0)):
        q = np.zeros((1, 3))
        q[0, axis] = scale
        assert nonstationary_covariance(o, q, s)[0, 0] == pytest.approx(math.exp(-1), abs=1e-15)
    with pytest.raises(ValueError, match="covariance must be one of .* got 'half'"):
        covariance_scales(s, "half")
    with pytest.raises(ValueError, match="ScaledScales.factor"):
        ScaledScales(s, 0.0)


def test_nonstationary_prefactor():
    """At zero separation two points with different scales correlate by the prefactor of (2.6)."""

    class TwoScales:
        def __call__(self, points):
            n = len(points)
            sx = np.where(points[:, 0] > 0, 2.0, 1.0)
            return sx, np.ones(n), np.ones(n)

    a = np.array([[1e-300, 0.0, 0.0]])
    b = np.array([[-1e-300, 0.0, 0.0]])
    expect = math.sqrt(2 * 2.0 * 1.0 / (4.0 + 1.0))
    assert nonstationary_covariance(a, b, TwoScales())[0, 0] == pytest.approx(expect, rel=1e-15)


def test_precomputed_scales_equal_scale_function():
    rng = np.random.default_rng(4)
    a, b = random_points(rng, 10), random_points(rng, 7)
    s = DipScales()
    np.testing.assert_array_equal(
        nonstationary_covariance(a, b, (s(a), s(b))), nonstationary_covariance(a, b, s)
    )
    np.testing.assert_array_equal(
        spatial_covariance(a, b, (s(a), s(b))), spatial_covariance(a, b, s)
    )


def test_kernel_twin_over_k_axes():
    rng = np.random.default_rng(5)
    for k in (1, 2, 3):
        ca, cb = rng.normal(size=(9, k)), rng.normal(size=(6, k))
        sa, sb = rng.uniform(0.5, 2, (9, k)), rng.uniform(0.5, 2, (6, k))
        out = np.empty((9, 6))
        se_kernel(ca, cb, sa, sb, out)
        np.testing.assert_allclose(out, twin.factor(ca, cb, sa, sb), atol=1e-15)


def test_cholesky_update_kernel_matches_refactorisation():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(30, 30))
    R = np.linalg.cholesky(A @ A.T + 30 * np.eye(30)).T.copy()
    X = rng.normal(size=(4, 30))
    expect = twin.chol_update(R, X)
    chol_update_upper(R, X.copy())
    np.testing.assert_allclose(R, expect, rtol=0, atol=1e-12)


def _fifo_covariance(rng, n):
    """M of n points in time order: (2.6) with constant scales plus a nugget, a GP map's M."""
    pts = np.column_stack([rng.uniform(-5, 5, (n, 2)), np.sort(rng.uniform(0, 48, n))])
    return nonstationary_covariance(pts, pts, ConstantScales(2.0, 2.0, 4.0)) + 0.01 * np.eye(n)


def _check_window_factor(wc, M_window):
    R, o = wc.R, wc.order
    assert np.array_equal(np.sort(o), np.arange(len(o))) and np.array_equal(o[o], np.arange(len(o)))
    assert np.array_equal(R, np.triu(R)) and np.all(np.diag(R) > 0)
    np.testing.assert_allclose(R.T @ R, M_window[np.ix_(o, o)], rtol=0, atol=1e-10)


@pytest.mark.parametrize("reanchor", [None, 0.35, 1.0])
def test_window_cholesky_is_the_factor_of_its_window_through_any_fifo(reanchor):
    """Points join in batches of 1-12 and leave in runs of 0-15 (sometimes more than the older
    part holds, sometimes all): after every step R^T R is M of the window in the factor's
    order, R upper with a positive diagonal, ``order`` a permutation that is its own inverse."""
    rng = np.random.default_rng(11)
    M = _fifo_covariance(rng, 400)
    wc, lo, hi, reanchored = WindowCholesky(reanchor), 0, 0, 0
    for _ in range(120):
        k = int(rng.integers(1, 13))
        if hi + k > len(M):
            break
        r12 = wc.solve_t(M[lo:hi, hi : hi + k])
        r22 = np.linalg.cholesky(M[hi : hi + k, hi : hi + k] - r12.T @ r12).T
        wc.extend(r12, r22)
        hi += k
        m = int(rng.integers(0, 16)) if rng.random() > 0.02 else hi - lo
        front = wc.n_front
        wc.drop(m, lambda a=lo + m, b=hi: M[a:b, a:b])
        reanchored += wc.n_front > max(front - m, 0)
        lo = min(lo + m, hi)
        assert len(wc) == hi - lo
        if len(wc):
            _check_window_factor(wc, M[lo:hi, lo:hi])
    assert (reanchored > 0) == (reanchor is not None)
    if reanchor is None:
        assert wc.n_front == 0  # the plain method: time order throughout


def test_window_cholesky_falls_back_to_the_update_when_refactoring_fails():
    """A covariance that potrf rejects (not positive definite by rounding, here plainly
    indefinite) leaves the drop to the rank-m update: the factor stays exact."""
    rng = np.random.default_rng(12)
    M = _fifo_covariance(rng, 60)
    wc = WindowCholesky(0.35)
    wc.extend(np.empty((0, 40)), np.linalg.cholesky(M[:40, :40]).T)
    calls = []
    wc.drop(5, lambda: calls.append(1) or -np.eye(35))
    assert calls and wc.n_front == 0
    _check_window_factor(wc, M[5:40, 5:40])
    with pytest.raises(ValueError, match="reanchor"):
        WindowCholesky(0.0)


def test_solve_lower():
    rng = np.random.default_rng(6)
    L = np.asfortranarray(np.tril(rng.normal(size=(8, 8))) + 8 * np.eye(8))
    B = rng.normal(size=(8, 3))
    np.testing.assert_allclose(L @ solve_lower(L, B), B, atol=1e-13)
    np.testing.assert_allclose(L.T @ solve_lower(L, B[:, 0], trans=1), B[:, 0], atol=1e-13)


def test_bad_input_raises():
    s = ConstantScales()
    with pytest.raises(ValueError, match="points_a must have shape"):
        nonstationary_covariance(np.zeros((3, 2)), np.zeros((2, 3)), s)
    with pytest.raises(ValueError, match="non-finite"):
        nonstationary_covariance(np.array([[0, 0, np.nan]]), np.zeros((2, 3)), s)
    with pytest.raises(ValueError, match="scales must be"):
        nonstationary_covariance(np.zeros((1, 3)), np.zeros((1, 3)), 2.0)

    def negative(points):
        n = len(points)
        return np.ones(n), -np.ones(n), np.ones(n)

    with pytest.raises(ValueError, match=r"sigma_y\[0\] = -1.0"):
        nonstationary_covariance(np.zeros((1, 3)), np.zeros((1, 3)), negative)
    with pytest.raises(ValueError, match="tau must have shape"):
        nonstationary_covariance(
            np.zeros((2, 3)), np.zeros((1, 3)), ((np.ones(2), np.ones(2), np.ones(3)), s((0, 0, 0)))
        )
    with pytest.raises(ValueError, match="pairwise_se"):
        pairwise_se(np.zeros((2, 3)), np.zeros((2, 2)), np.ones((2, 3)), np.ones((2, 2)))


# ------------------------------------------------------------------------------ scale functions
def test_dip_defaults_reproduce_the_fig_5_7_field():
    s = DipScales()
    sx, sy, tau = s(np.array([[0.0, 0.0, 12.0], [50.0, 50.0, 100.0], [0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(sx, [1.0, 2.0, 1.0])  # sigma_0 - mu_1 at the dip, sigma_0 far
    np.testing.assert_array_equal(sx, sy)
    np.testing.assert_allclose(tau, [2.0, 4.0, 4.0 - 2.0 * math.exp(-36.0)])
    assert s.min_tau == 2.0
    # (5.15) with mu_2 = 1 / width^2
    r2 = 1.3**2 + 0.4**2
    assert s.sigma(np.array([[1.3, -0.4]]))[0] == pytest.approx(2.0 - math.exp(-r2 / 4.0))


def test_dip_positivity_checks():
    with pytest.raises(ValueError, match="base_sigma"):
        DipScales(base_sigma=0.0)
    with pytest.raises(ValueError, match="depth"):
        DipScales(1.0, (Dip(0, 0, 1.0, 1.0),))
    with pytest.raises(ValueError, match="depth"):  # two overlapping dips, each alone fine
        DipScales(1.0, (Dip(0, 0, 0.6, 1.0), Dip(0.1, 0, 0.6, 1.0)))
    far = DipScales(1.0, (Dip(-10, 0, 0.6, 1.0), Dip(10, 0, 0.6, 1.0)), temporal_dip=None)
    assert far.sigma(np.array([[-10.0, 0.0], [10.0, 0.0]])).min() == pytest.approx(0.4)
    with pytest.raises(ValueError, match="temporal_dip.strength"):
        DipScales(temporal_dip=TemporalDip(12, 4.0, 1.0))
    with pytest.raises(ValueError, match="Dip.width"):
        Dip(width=0.0)
    with pytest.raises(ValueError, match="dips"):
        DipScales(dips=(1.0,))
    with pytest.raises(ValueError, match="ConstantScales.tau"):
        ConstantScales(1.0, 1.0, -1.0)


def test_decoupled_scales():
    s = DecoupledScales(Dip1D(2.0, 0.0, 1.0, 1.0), 1.5, lambda t: 3.0 + 0.0 * t)
    p = np.array([[0.0, 7.0, 1.0], [0.0, -3.0, 5.0], [4.0, 7.0, 1.0]])
    sx, sy, tau = s(p)
    np.testing.assert_allclose(sx, [1.0, 1.0, 2.0 - math.exp(-16.0)])  # depends on x only
    np.testing.assert_allclose(sy, 1.5)
    np.testing.assert_allclose(tau, 3.0)
    with pytest.raises(ValueError, match=r"sigma_y_of_y\("):
        DecoupledScales(sigma_y_of_y=lambda y: y)  # not positive on the check grid
    with pytest.raises(ValueError, match="Dip1D"):
        Dip1D(1.0, 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="tau_of_t"):
        DecoupledScales(tau_of_t="4")
