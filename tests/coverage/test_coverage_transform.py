"""The transformation to a locally stationary field, section 5.3, (5.4)–(5.21), Fig. 5.3."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from marl_sampling.coverage.transform import (
    check_invertible,
    coupled_transform,
    decoupled_transform,
    incidence_matrix,
    spatial_edge_lengths,
)
from marl_sampling.fields.covariance import nonstationary_covariance
from marl_sampling.fields.scales import ConstantScales, DecoupledScales, Dip, Dip1D, DipScales

BOUNDS = (-5.0, 5.0, -5.0, 5.0)


def test_incidence_matrix_gives_differences_along_the_lattice_edges():
    B, edges = incidence_matrix(4, 3)
    assert B.shape == (12, 3 * 3 + 4 * 2)
    np.testing.assert_allclose(B.T @ np.ones(12), 0.0)  # a Laplacian: constants in its kernel
    X = np.arange(12.0) ** 2
    np.testing.assert_allclose(B.T @ X, X[edges[:, 1]] - X[edges[:, 0]])
    i, j = np.divmod(edges, 3)  # node index = i ny + j
    steps = np.abs(i[:, 1] - i[:, 0]) + np.abs(j[:, 1] - j[:, 0])
    assert np.all(steps == 1)  # 4-neighbour edges only


def test_edge_length_makes_5_4_hold_between_neighbours():
    """(5.5): the R-domain separation of two nodes reproduces their covariance (2.6)."""
    rng = np.random.default_rng(0)
    scales = DipScales()
    a = rng.uniform(-3, 3, (50, 2))
    b = a + rng.normal(0, 0.3, (50, 2))
    pa, pb = (np.column_stack([p, np.zeros(len(p))]) for p in (a, b))
    sa, sb = scales(pa), scales(pb)
    d = spatial_edge_lengths(a, b, np.column_stack(sa[:2]), np.column_stack(sb[:2]))
    c = np.array(
        [nonstationary_covariance(pa[k : k + 1], pb[k : k + 1], scales)[0, 0] for k in range(50)]
    )
    np.testing.assert_allclose(np.exp(-0.5 * d**2), c, rtol=1e-12)  # (2.6) with sigma_R = 1


@pytest.mark.parametrize("build", [coupled_transform, decoupled_transform])
def test_a_stationary_field_maps_to_a_uniform_scaling(build):
    tr = build(ConstantScales(2.0, 1.5, 4.0), BOUNDS, (21, 17), (0.0, 24.0))
    X, Y = np.meshgrid(tr.x_nodes, tr.y_nodes, indexing="ij")
    np.testing.assert_allclose(tr.X, X / 2.0, atol=1e-12)
    np.testing.assert_allclose(tr.Y, Y / 1.5, atol=1e-12)
    np.testing.assert_allclose(tr.T, tr.t_nodes / 4.0, atol=1e-12)
    J = tr.jacobian(np.random.default_rng(1).uniform(-5, 5, (10, 2)))
    np.testing.assert_allclose(J, np.broadcast_to(np.diag([0.5, 1 / 1.5]), J.shape), atol=1e-12)


def test_a_dip_stretches_the_mapped_grid_around_it():
    """Fig. 5.3: the lattice is stretched where the scale dips and the boundary bulges."""
    tr = coupled_transform(DipScales(), BOUNDS)
    areas = tr.cell_areas()
    n = areas.shape[0]
    centre, corner = areas[n // 2, n // 2], areas[0, 0]
    assert np.unravel_index(np.argmax(areas), areas.shape) in {
        (19, 19),
        (19, 20),
        (20, 19),
        (20, 20),
    }
    assert centre > 1.8 * corner
    mid = tr.shape[1] // 2
    width_mid = tr.X[-1, mid] - tr.X[0, mid]
    width_edge = tr.X[-1, 0] - tr.X[0, 0]
    assert width_mid > width_edge * 1.02  # the boundary curves outward around the dip
    assert width_edge > 10.0 / 2.0  # wider than the stationary image of the base scale


def test_round_trip_r_to_R_to_r_returns_within_a_grid_cell():
    tr = coupled_transform(DipScales(dips=(Dip(3.0, 3.0, 1.2, 1.5),)), BOUNDS)
    rng = np.random.default_rng(2)
    r = rng.uniform(-5, 5, (500, 2))
    back = tr.inverse(tr.forward(r))
    cell = tr.x_nodes[1] - tr.x_nodes[0]
    assert np.abs(back - r).max() < 1e-3 * cell  # the bilinear inverse is exact to rounding
    nodes = np.column_stack([g.ravel() for g in np.meshgrid(tr.x_nodes, tr.y_nodes, indexing="ij")])
    np.testing.assert_allclose(
        tr.inverse(np.column_stack([tr.X.ravel(), tr.Y.ravel()])), nodes, atol=1e-9
    )
    R = tr.forward(rng.uniform(-4.9, 4.9, (200, 2)))  # R-points inside the mapped domain
    np.testing.assert_allclose(tr.forward(tr.inverse(R)), R, atol=1e-9)


def test_inverse_outside_the_mapped_lattice():
    tr = coupled_transform(DipScales(), BOUNDS, (21, 21))
    far = np.array([[50.0, 0.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match="outside the mapped lattice"):
        tr.inverse(far)
    out = tr.inverse(far, outside="nan")
    assert np.isnan(out[0]).all() and np.isfinite(out[1]).all()


def test_theorem_5_3_1_fold_raises():
    """A very deep, narrow dip (sigma falls to 2.5 % of the base over 0.3 km) folds the mapped
    lattice: the log term of (5.5) dominates there, at any lattice spacing (the "stringent
    conditions for invertibility" of 5.3.2); a milder dip does not."""
    sharp = DipScales(dips=(Dip(0.0, 0.0, 1.95, 0.3),))
    with pytest.raises(ValueError, match="Theorem 5.3.1.*folds"):
        coupled_transform(sharp, BOUNDS)
    tr = coupled_transform(sharp, BOUNDS, check=False)
    assert np.any(tr.cell_areas() <= 0)
    for n in (21, 81):
        with pytest.raises(ValueError, match="folds"):
            coupled_transform(sharp, BOUNDS, (n, n))
    coupled_transform(DipScales(dips=(Dip(0.0, 0.0, 1.5, 1.0),)), BOUNDS, (81, 81))


def test_theorem_5_3_1_edge_monotonicity_raises():
    """sigma_x oscillates between the nodes (equal at every node, steep between): the edge
    length stops growing with the separation, the derivative condition of Theorem 5.3.1."""
    wiggle = DecoupledScales(sigma_x_of_x=lambda x: 1.0 + 0.8 * np.sin(4 * np.pi * x))
    with pytest.raises(ValueError, match="Theorem 5.3.1.*does not grow"):
        coupled_transform(wiggle, BOUNDS)
    tr = coupled_transform(wiggle, BOUNDS, check=False)
    assert np.all(tr.cell_areas() > 0)  # no fold: only the edge condition catches it
    with pytest.raises(ValueError, match="does not grow"):
        check_invertible(tr, wiggle)


def test_time_transform_and_its_dip():
    scales = DipScales()  # tau halves at t = 12 h
    tr = coupled_transform(scales, BOUNDS, (11, 11), (0.0, 24.0))
    rate = tr.time_rate(np.array([1.0, 12.0, 23.0]))
    assert rate[1] > 1.8 * rate[0] and rate[0] == pytest.approx(0.25, rel=1e-3)
    t = np.linspace(0, 24, 50)
    np.testing.assert_allclose(tr.inverse_time(tr.forward_time(t)), t, atol=1e-12)


def test_decoupled_lattice_and_analytic_transform_agree_and_the_proof_slip():
    """For decoupled scales the lattice (5.16) and the analytic (5.19) agree to the order of the
    log term, and the lattice converges to int sqrt(1 + s'^2/2) / s (module docstring)."""
    dip = Dip1D(2.0, 0.0, 1.0, 2.0)
    scales = DecoupledScales(dip, 2.0, 4.0)
    analytic = decoupled_transform(scales, BOUNDS, (161, 5))
    lattice = coupled_transform(scales, BOUNDS, (161, 5))

    def sigma(x):
        return 2.0 - np.exp(-(x**2) / 4.0)

    def slope(x):
        return 0.5 * x * np.exp(-(x**2) / 4.0)

    exact_5_19 = quad(lambda x: 1.0 / sigma(x), 0.0, 5.0)[0]
    with_log = quad(lambda x: np.sqrt(1.0 + slope(x) ** 2 / 2.0) / sigma(x), 0.0, 5.0)[0]
    assert analytic.X[-1, 0] == pytest.approx(exact_5_19, rel=1e-6)
    assert lattice.X[-1, 0] == pytest.approx(with_log, rel=1e-3)
    assert abs(lattice.X[-1, 0] / analytic.X[-1, 0] - 1.0) < 0.02
    np.testing.assert_allclose(analytic.Y[0], analytic.y_nodes / 2.0, atol=1e-12)


def test_decoupled_transform_refuses_coupled_scales():
    with pytest.raises(ValueError, match="coupled"):
        decoupled_transform(DipScales(), BOUNDS)


def test_bad_arguments():
    with pytest.raises(ValueError, match="bounds"):
        coupled_transform(ConstantScales(), (0, 0, 0, 1))
    with pytest.raises(ValueError, match="shape"):
        coupled_transform(ConstantScales(), BOUNDS, (1, 5))
    with pytest.raises(ValueError, match="time_range"):
        coupled_transform(ConstantScales(), BOUNDS, time_range=(5.0, 1.0))
