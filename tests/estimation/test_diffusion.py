"""The ADI predict step of 4.2.2: mass, analytic modes, order, symmetry, positivity, the twin."""

import math
import tracemalloc

import numpy as np
import pytest

from marl_sampling.estimation.diffusion import ADIDiffuser, adi_diffuse, thomas_coefficients
from tests.twins import diffusion as twin

# The chapter-4 grid: Omega = [-5, 5]^2 m, n = 50 (dx = 10 / n, docs/ARCHITECTURE.md), alpha,
# dt of Fig. 4.3.
EXTENT, N, DX, ALPHA, DT = 10.0, 50, 0.2, 0.5, 0.03


def centres(n, d, x_min=-5.0):
    """Cell centres x_min + (i + 1/2) d."""
    return x_min + (np.arange(n) + 0.5) * d


def cosine_mode(nx, ny, dx, dy, kx=1, ky=1):
    """cos(kx pi (x - x_min) / L_x) cos(ky pi (y - y_min) / L_y) at the cell centres."""
    lx, ly = nx * dx, ny * dy
    x = centres(nx, dx, 0.0)
    y = centres(ny, dy, 0.0)
    return np.outer(np.cos(kx * math.pi * x / lx), np.cos(ky * math.pi * y / ly))


def run(diffuser, u, steps):
    for _ in range(steps):
        diffuser.step(u)
    return u


# --- conservation -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "shape, dx, dy, dt",
    [
        ((50, 50), DX, DX, DT),  # the chapter-4 grid, r = 0.375
        ((50, 30), 0.2, 0.35, 0.03),  # non-square grid and cells
        ((17, 64), 0.1, 0.05, 0.2),  # r_x = 10, r_y = 40: conservation holds for any step
    ],
)
def test_total_mass_conserved_over_1000_steps(shape, dx, dy, dt):
    rng = np.random.default_rng(1)
    u = rng.uniform(0.1, 2.0, shape)
    total = u.sum()
    d = ADIDiffuser(shape, ALPHA, dt, dx, dy)
    drift = 0.0
    for _ in range(1000):
        d.step(u)
        drift = max(drift, abs(u.sum() - total) / total)
    assert drift < 1e-12
    assert np.ptp(u) < np.ptp(rng.uniform(0.1, 2.0, shape))  # and it did diffuse


def test_neumann_operator_has_zero_column_sums():
    """The property behind conservation: 1^T A = 0 for the cell-centred Neumann stencil."""
    for n in (3, 4, 50):
        A = twin.neumann_second_difference(n, 0.3)
        assert np.abs(A.sum(axis=0)).max() < 1e-12
        assert np.array_equal(A, A.T)


# --- analytic modes and order of accuracy -------------------------------------------------------


@pytest.mark.parametrize(
    "nx, ny, dx, dy, kx, ky",
    [(N, N, DX, DX, 1, 1), (N, 40, DX, 0.2, 1, 1), (N, 40, DX, 0.25, 2, 1)],
)
def test_cosine_mode_decays_at_the_analytic_rate(nx, ny, dx, dy, kx, ky):
    lx, ly = nx * dx, ny * dy
    rate = ALPHA * math.pi**2 * ((kx / lx) ** 2 + (ky / ly) ** 2)
    steps = round(1.0 / rate / DT)  # a time of order 1 / rate
    mode = cosine_mode(nx, ny, dx, dy, kx, ky)
    u = run(ADIDiffuser((nx, ny), ALPHA, DT, dx, dy), mode.copy(), steps)
    amplitude = (u * mode).sum() / (mode * mode).sum()
    exact = math.exp(-rate * steps * DT)
    assert abs(amplitude / exact - 1.0) < 0.01
    # the sampled cosine is an eigenvector of the discrete operator: the shape is kept
    assert np.abs(u - amplitude * mode).max() < 1e-12


def test_second_order_convergence_in_dx():
    """dt proportional to dx: error against the exact mode solution falls 4x per halving."""
    t_end, errors = 6.0, []
    for n in (25, 50, 100, 200):
        dx = EXTENT / n
        dt = DT * N / n
        steps = round(t_end / dt)
        mode = cosine_mode(n, n, dx, dx)
        u = run(ADIDiffuser((n, n), ALPHA, dt, dx), mode.copy(), steps)
        exact = math.exp(-ALPHA * math.pi**2 * 2.0 / EXTENT**2 * t_end) * mode
        errors.append(np.abs(u - exact).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.8) & (orders < 2.2)), orders


# --- invariants ---------------------------------------------------------------------------------


def test_mirror_symmetric_field_stays_symmetric():
    rng = np.random.default_rng(2)
    v = rng.random((50, 30))
    d = ADIDiffuser(v.shape, ALPHA, DT, 0.2, 0.3)
    for flip in (lambda a: a[::-1, :], lambda a: a[:, ::-1]):  # x -> -x, y -> -y
        u = run(d, v + flip(v), 200)
        assert np.abs(u - flip(u)).max() < 1e-13 * np.abs(u).max()


def test_transpose_symmetric_field_stays_symmetric_on_a_square_grid():
    """The half steps are not each symmetric in x and y; their product, the text's form, is."""
    rng = np.random.default_rng(3)
    v = rng.random((N, N))
    u = run(ADIDiffuser(v.shape, ALPHA, 0.5, DX), v + v.T, 200)  # r = 6.25
    assert np.abs(u - u.T).max() < 1e-13 * np.abs(u).max()


@pytest.mark.parametrize("r", [0.375, 1.0, 20.0])
def test_constant_field_stays_constant(r):
    u = np.full((50, 30), 3.7)
    run(ADIDiffuser(u.shape, r, 1.0, 1.0, 1.3), u, 100)
    assert np.abs(u - 3.7).max() <= 1e-14 * 3.7


def test_delta_spreads_symmetrically_with_variance_2_alpha_t():
    n, steps = 51, 20
    u = np.zeros((n, n))
    u[25, 25] = 1.0
    run(ADIDiffuser(u.shape, ALPHA, DT, DX), u, steps)
    for image in (u[::-1, :], u[:, ::-1], u.T):
        assert np.abs(u - image).max() < 1e-13 * u.max()
    assert u.argmax() == 25 * n + 25
    assert np.all(np.diff(u[25, 25:]) < 0) and np.all(np.diff(u[25:, 25]) < 0)
    assert u.min() >= 0.0
    # the ADI step adds exactly 2 alpha dt to each second moment (boundaries still far away)
    x = (np.arange(n) - 25) * DX
    var_x = (x[:, None] ** 2 * u).sum() / u.sum()
    var_y = (x[None, :] ** 2 * u).sum() / u.sum()
    t = steps * DT
    assert abs(var_x / (2 * ALPHA * t) - 1) < 1e-8 and abs(var_y / (2 * ALPHA * t) - 1) < 1e-8


# --- positivity ---------------------------------------------------------------------------------


@pytest.mark.parametrize("r", [0.25, 0.5, 1.0])
def test_positivity_kept_for_r_at_most_one(r):
    """Spiky positive data (lognormal, sigma 4): at r = 2 the same data goes negative (below)."""
    rng = np.random.default_rng(4)
    u = rng.lognormal(0.0, 4.0, (40, 30))
    d = ADIDiffuser(u.shape, r * DX**2 / DT, DT, DX)
    assert d.positivity_preserving
    for _ in range(50):
        d.step(u)
        assert u.min() >= 0.0
    delta = np.zeros((40, 30))
    delta[7, 3] = 1.0
    for _ in range(50):
        d.step(delta)
        assert delta.min() >= 0.0


def test_large_r_can_go_negative_as_documented():
    rng = np.random.default_rng(4)
    u = rng.lognormal(0.0, 4.0, (40, 30))
    d = ADIDiffuser(u.shape, 2.0 * DX**2 / DT, DT, DX)  # r = 2
    assert not d.positivity_preserving
    delta = np.zeros((40, 30))
    delta[20, 15] = 1.0
    d.step(delta)
    assert delta.min() < -0.01  # about -0.036: the explicit diagonal 1 - r is negative
    assert min(run(d, u, 1).min() for _ in range(30)) < 0.0


# --- identity and API ---------------------------------------------------------------------------


def test_zero_diffusivity_is_the_identity():
    rng = np.random.default_rng(5)
    u = rng.normal(size=(9, 7))
    u[0, 0] = -0.0
    v = adi_diffuse(u, 0.0, DT, DX)
    assert v is not u and np.array_equal(v, u) and math.copysign(1.0, v[0, 0]) < 0
    d = ADIDiffuser(u.shape, 0, DT, DX)
    w = u.copy()
    out = np.empty_like(u)
    assert d.step(w, out) is out and np.array_equal(out, u)
    assert d.step(w) is w and np.array_equal(w, u)


def test_step_in_place_and_into_out_agree_and_leave_input():
    rng = np.random.default_rng(6)
    u = rng.random((20, 25))
    keep = u.copy()
    d = ADIDiffuser(u.shape, ALPHA, DT, DX, 0.15)
    out = np.empty_like(u)
    assert d.step(u, out) is out
    assert np.array_equal(u, keep)
    assert d.step(u, u) is u and np.array_equal(u, out)
    assert np.array_equal(adi_diffuse(keep, ALPHA, DT, DX, 0.15), out)


def test_step_allocates_nothing():
    d = ADIDiffuser((N, N), ALPHA, DT, DX)
    u = np.random.default_rng(7).random((N, N))
    out = np.empty_like(u)
    d.step(u, out)
    tracemalloc.start()
    try:
        for _ in range(100):
            d.step(u, out)
            d.step(out)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2048  # a grid-sized temporary would be 20 kB


def test_thomas_coefficients_invert_the_implicit_matrix():
    n, s = 9, 0.7
    m, g = thomas_coefficients(n, s)
    d = np.random.default_rng(8).random(n)
    x = np.empty(n)
    x[0] = d[0] * m[0]
    for i in range(1, n):
        x[i] = (d[i] + s * x[i - 1]) * m[i]
    for i in range(n - 2, -1, -1):
        x[i] += g[i] * x[i + 1]
    M = np.eye(n) - s * twin.neumann_second_difference(n, 1.0)
    assert np.abs(M @ x - d).max() < 1e-14
    assert np.all((m > 0) & (m <= 1)) and g[-1] == 0.0


# --- the NumPy / SciPy twin ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "shape, alpha, dt, dx, dy",
    [((N, N), ALPHA, DT, DX, None), ((33, 48), 0.8, 0.1, 0.2, 0.3), ((12, 5), 3.0, 2.0, 0.5, 0.4)],
)
def test_numba_agrees_with_the_solve_banded_twin(shape, alpha, dt, dx, dy):
    rng = np.random.default_rng(9)
    u = rng.random(shape)
    d = ADIDiffuser(shape, alpha, dt, dx, dy)
    rows = twin.BandedADI(shape, alpha, dt, dx, dy, per_row=True)
    both = twin.BandedADI(shape, alpha, dt, dx, dy, per_row=False)
    a, b, c = u.copy(), u.copy(), u.copy()
    for _ in range(20):
        d.step(a)
        b = rows.step(b)
        c = both.step(c)
        assert np.abs(a - b).max() < 1e-12 and np.abs(a - c).max() < 1e-12
    assert (
        np.abs(adi_diffuse(u, alpha, dt, dx, dy) - twin.adi_step_rows(u, alpha, dt, dx, dy)).max()
        < 1e-12
    )


@pytest.mark.parametrize("shape, dy", [((7, 5), 0.25), ((6, 6), None), ((3, 8), 0.1)])
def test_half_steps_solve_the_texts_factorised_equation(shape, dy):
    rng = np.random.default_rng(10)
    u = rng.random(shape)
    a = adi_diffuse(u, ALPHA, 0.05, DX, dy)
    assert np.abs(a - twin.adi_step_text(u, ALPHA, 0.05, DX, dy)).max() < 1e-12


# --- bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, name",
    [
        ((np.ones(10), 0.5, DT, DX), "density"),
        ((np.ones((4, 4, 4)), 0.5, DT, DX), "density"),
        ((np.ones((2, 5)), 0.5, DT, DX), "density"),
        ((np.ones((5, 2)), 0.5, DT, DX), "density"),
        ((np.full((5, 5), np.nan), 0.5, DT, DX), "density"),
        ((np.where(np.eye(5) > 0, np.inf, 1.0), 0.5, DT, DX), "density"),
        (([["a", "b", "c"]] * 3, 0.5, DT, DX), "density"),
        ((np.ones((5, 5)), -0.1, DT, DX), "diffusivity"),
        ((np.ones((5, 5)), np.nan, DT, DX), "diffusivity"),
        ((np.ones((5, 5)), 0.5, 0.0, DX), "dt"),
        ((np.ones((5, 5)), 0.5, -DT, DX), "dt"),
        ((np.ones((5, 5)), 0.5, np.inf, DX), "dt"),
        ((np.ones((5, 5)), 0.5, DT, 0.0), "dx"),
        ((np.ones((5, 5)), 0.5, DT, DX, -1.0), "dy"),
        ((np.ones((5, 5)), 0.5, DT, DX, "wide"), "dy"),
    ],
)
def test_adi_diffuse_rejects_bad_input(args, name):
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        adi_diffuse(*args)


@pytest.mark.parametrize(
    "args, name",
    [
        (((2, 5), 0.5, DT, DX), "shape"),
        (((5,), 0.5, DT, DX), "shape"),
        (((5.0, 5), 0.5, DT, DX), "shape"),
        ((5, 0.5, DT, DX), "shape"),
        (((5, 5), -1.0, DT, DX), "diffusivity"),
        (((5, 5), 0.5, 0, DX), "dt"),
        (((5, 5), 0.5, DT, -DX), "dx"),
        (((5, 5), 0.5, DT, DX, 0.0), "dy"),
    ],
)
def test_diffuser_rejects_bad_construction(args, name):
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        ADIDiffuser(*args)


def test_step_rejects_bad_arrays_and_leaves_them_alone():
    d = ADIDiffuser((6, 5), ALPHA, DT, DX)
    good = np.ones((6, 5))
    for bad, name in [
        (np.ones((5, 6)), "u"),
        (np.ones((6, 5), dtype=np.float32), "u"),
        (np.ones((6, 10))[:, ::2], "u"),
        (good.tolist(), "u"),
    ]:
        with pytest.raises(ValueError, match=rf"^{name}\b"):
            d.step(bad)
    with pytest.raises(ValueError, match=r"^out\b"):
        d.step(good, np.ones((6, 4)))
    big = np.ones((12, 5))
    with pytest.raises(ValueError, match=r"^out\b"):
        d.step(big[:6], big[3:9])  # overlapping, not the same array
    frozen = np.ones((6, 5))
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match=r"^u\b"):
        d.step(frozen)
    nan = np.ones((6, 5))
    nan[3, 2] = np.nan
    out = np.full((6, 5), 7.0)
    inf = np.ones((6, 5))
    inf[0, 4] = -np.inf
    for target in (out, None):
        with pytest.raises(ValueError, match=r"^u\b.*\(3, 2\)"):
            d.step(nan, target)
        with pytest.raises(ValueError, match=r"^u\b.*-inf.*\(0, 4\)"):
            d.step(inf, target)
    assert np.all(out == 7.0) and np.isnan(nan[3, 2]) and np.sum(np.isnan(nan)) == 1
    assert np.sum(inf == 1.0) == 29
    with pytest.raises(ValueError, match=r"^u\b.*\(3, 2\)"):
        ADIDiffuser((6, 5), 0.0, DT, DX).step(nan)
