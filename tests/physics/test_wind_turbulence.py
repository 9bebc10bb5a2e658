"""Frozen Dryden turbulence (2.24)-(2.25) with amplitudes sqrt(2 d_omega Phi)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marl_sampling.wind import from_spec
from marl_sampling.wind.base import KIND_DRYDEN
from marl_sampling.wind.turbulence import DrydenGusts, dryden_add
from tests.twins.turbulence import dryden_series, dryden_velocity

ORIGIN = np.zeros((1, 3))
MINUS_ONE = np.full(1, -1, np.int64)


def record(field: DrydenGusts, times) -> np.ndarray:
    """The gust (K, 3) from the numba kernel at each time."""
    params = field.kernel_spec().params
    out = np.zeros((len(times), 3))
    buf = np.zeros((1, 3))
    for j, t in enumerate(times):
        buf[:] = 0.0
        dryden_add(params, ORIGIN, MINUS_ONE, float(t), buf)
        out[j] = buf[0]
    return out


def test_defaults_construct_and_spec():
    g = DrydenGusts()
    assert g.sigma == (0.5, 0.5, 0.5)
    assert g.time_scale == 0.5 and g.n_modes == 50 and g.band == (1.0, 10.0) and g.seed == 0
    spec = g.kernel_spec()
    assert spec.codes.tolist() == [KIND_DRYDEN]
    p = spec.params
    n = g.n_modes
    assert p.size == 1 + 10 * n and p[0] == n
    np.testing.assert_array_equal(p[1 : 1 + n], g.frequencies)
    np.testing.assert_array_equal(p[1 + n : 1 + 4 * n], g.amplitudes.ravel())
    trig = p[1 + 4 * n :].reshape(3, 2, n)  # per axis: sin phi, cos phi
    np.testing.assert_array_equal(trig[:, 0], np.sin(g.phases))
    np.testing.assert_array_equal(trig[:, 1], np.cos(g.phases))
    # bin centres of N equal bins over the band
    d = 9.0 / 50
    np.testing.assert_allclose(g.frequencies, 1.0 + d * (np.arange(50) + 0.5), rtol=0, atol=1e-14)
    assert np.all((g.phases >= 0) & (g.phases < 2 * math.pi))


def test_scalar_sigma_is_all_axes():
    assert DrydenGusts(sigma=0.5) == DrydenGusts()
    assert hash(DrydenGusts(sigma=0.5)) == hash(DrydenGusts())
    g = DrydenGusts(sigma=(1.0, 0.5, 0.0))
    np.testing.assert_allclose(g.amplitudes[0], 2 * g.amplitudes[1])
    assert np.all(g.amplitudes[2] == 0)
    v = g.velocity(np.zeros((1, 3)), 3.7)
    assert v[0, 2] == 0.0 and v[0, 0] != 0.0


def test_long_run_variance_matches_modes_and_band_integral():
    """The time average of w^2 equals sum A^2/2 (to 0.5%) and int_band Phi (to 1%).

    The record spans 20 periods of d_omega, so every difference-frequency term of w^2 averages out
    exactly; the printed (2.24) amplitudes would give half the variance and fail this.
    """
    g = DrydenGusts(sigma=(0.5, 0.8, 0.3))
    span = 20 * 2 * math.pi / g.bin_width  # ~698 s
    times = np.linspace(0.0, span, 40_000, endpoint=False)  # dt ~ 0.017 s, omega dt <= 0.17
    w = record(g, times)
    mean_square = np.mean(w**2, axis=0)
    np.testing.assert_allclose(mean_square, g.modal_variance(), rtol=5e-3)
    sigma = np.array(g.sigma)
    analytic = sigma**2 * (2 / math.pi) * (math.atan(0.5 * 10.0) - math.atan(0.5 * 1.0))
    np.testing.assert_allclose(g.band_variance(), analytic, rtol=1e-12)
    np.testing.assert_allclose(mean_square, analytic, rtol=1e-2)
    np.testing.assert_allclose(np.mean(w, axis=0), 0.0, atol=0.01 * sigma.min())


def test_long_run_variance_over_a_long_arbitrary_span():
    """Over thousands of seconds not tuned to the bins the variance still matches to 2%."""
    g = DrydenGusts(seed=7)
    times = np.arange(0.0, 5000.0, 0.1)
    w = dryden_series(times, seed=7)
    np.testing.assert_allclose(record(g, times[:2000]), w[:2000], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.mean(w**2, axis=0), g.band_variance(), rtol=2e-2)


def test_periodogram_at_exact_fft_bins():
    """Band (0.5, 10.5), 50 modes: d_omega = 0.2 and omega_n = (3 + n) d_omega; a record of
    4 periods of d_omega puts omega_n on FFT bin 4 (3 + n); the one-sided periodogram there is
    Phi(omega_n) d_omega."""
    g = DrydenGusts(band=(0.5, 10.5), n_modes=50, seed=3)
    m = 4
    span = m * 2 * math.pi / g.bin_width
    k = 1024  # Nyquist pi / dt = 25.6 rad/s > 10.5
    times = np.arange(k) * (span / k)
    w = record(g, times)
    spec = np.fft.rfft(w, axis=0)  # (k/2 + 1, 3)
    power = 2.0 * np.abs(spec) ** 2 / k**2  # mean square of each one-sided component
    idx = m * (3 + np.arange(50))
    np.testing.assert_allclose(2 * math.pi * idx / span, g.frequencies, rtol=1e-12)
    expected = g.spectrum(g.frequencies) * g.bin_width  # (3, N)
    np.testing.assert_allclose(power[idx].T, expected, rtol=0.03)
    # and nothing between the bins
    off = np.setdiff1d(np.arange(1, k // 2), idx)
    assert np.max(power[off]) < 1e-6 * np.min(expected)


def test_spectrum_by_projection_default_band():
    """Default band: the power at each omega_n, by projection on a record of 10 periods of
    d_omega, is Phi(omega_n) d_omega within 3%."""
    g = DrydenGusts(seed=11)
    span = 10 * 2 * math.pi / g.bin_width
    times = np.linspace(0.0, span, 20_000, endpoint=False)
    w = record(g, times)  # (K, 3)
    basis = np.exp(-1j * np.outer(times, g.frequencies))  # (K, N)
    coef = 2.0 / len(times) * (w.T @ basis)  # (3, N) complex amplitudes
    power = np.abs(coef) ** 2 / 2
    np.testing.assert_allclose(power, g.spectrum(g.frequencies) * g.bin_width, rtol=0.03)
    # Dryden's fall: mode 1 carries (1 + (L w_N)^2) / (1 + (L w_1)^2) times the power of mode N
    ratio = power[:, 0] / power[:, -1]
    lt, w1, wn = 0.5, g.frequencies[0], g.frequencies[-1]
    np.testing.assert_allclose(ratio, (1 + (lt * wn) ** 2) / (1 + (lt * w1) ** 2), rtol=0.05)


def test_phases_per_axis_and_seed():
    a, b, c = DrydenGusts(seed=1), DrydenGusts(seed=1), DrydenGusts(seed=2)
    assert a == b and hash(a) == hash(b)
    np.testing.assert_array_equal(a.phases, b.phases)
    np.testing.assert_array_equal(a.velocity(ORIGIN, 2.5), b.velocity(ORIGIN, 2.5))
    assert a != c
    assert not np.allclose(a.phases, c.phases)
    assert not np.allclose(a.velocity(ORIGIN, 2.5), c.velocity(ORIGIN, 2.5))
    for i, j in ((0, 1), (0, 2), (1, 2)):
        assert not np.allclose(a.phases[i], a.phases[j])
    # equal intensities, different phases: the axes differ at almost every time
    w = record(a, np.linspace(0, 50, 500))
    assert np.mean(np.abs(w[:, 0] - w[:, 1]) > 1e-3) > 0.9


def test_from_rng():
    f1 = DrydenGusts.from_rng(np.random.default_rng(5), sigma=1.0)
    f2 = DrydenGusts.from_rng(np.random.default_rng(5), sigma=1.0)
    f3 = DrydenGusts.from_rng(np.random.default_rng(6), sigma=1.0)
    assert f1 == f2 and f1 != f3 and f1.sigma == (1.0, 1.0, 1.0)
    rng = np.random.default_rng(0)
    assert DrydenGusts.from_rng(rng) != DrydenGusts.from_rng(rng)
    with pytest.raises(ValueError, match="Generator"):
        DrydenGusts.from_rng(5)


def test_spatially_constant():
    g = DrydenGusts(seed=4)
    pts = np.random.default_rng(0).uniform(-50, 50, size=(200, 3))
    for t in (0.0, 1.3, 77.0):
        v = g.velocity(pts, t)
        assert np.all(v == v[0]) and np.linalg.norm(v[0]) > 0


def test_kernel_adds():
    g = DrydenGusts(seed=9)
    pts = np.zeros((3, 3))
    out = np.ones((3, 3))
    dryden_add(g.kernel_spec().params, pts, np.full(3, -1, np.int64), 0.8, out)
    np.testing.assert_allclose(out - 1.0, g.velocity(pts, 0.8), rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    "config",
    [
        {},
        {"sigma": (0.2, 1.5, 0.7), "time_scale": 2.0, "n_modes": 7, "band": (0.0, 3.0), "seed": 42},
        {"sigma": 3.0, "time_scale": 0.05, "n_modes": 200, "band": (2.0, 40.0), "seed": 123},
    ],
)
def test_numpy_twin_agrees(config):
    g = DrydenGusts(**config)
    twin_config = {
        "sigma": g.sigma,
        "time_scale": g.time_scale,
        "n_modes": g.n_modes,
        "band": g.band,
        "seed": g.seed,
    }
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(5, 3))
    scale = g.amplitudes.sum(axis=1).max()
    for t in rng.uniform(0, 1000, size=20):
        # the kernel adds the phase by angle addition, the twin inside the sine: they differ by
        # the twin's rounding of omega t + phi, at most half an ulp of it per term
        tol = 1e-15 + scale * np.spacing(g.frequencies.max() * t + 2 * math.pi)
        np.testing.assert_allclose(
            g.velocity(pts, t), dryden_velocity(pts, t, **twin_config), rtol=0, atol=tol
        )


def test_gust_sines_within_an_ulp_and_libm_beyond_the_vectorised_range():
    """The kernel's sine-cosine pairs (``_vecmath.sin_cos_reduced``) give the gust of the C
    library's to rounding; at times whose arguments leave its range the kernel uses the C
    library's, and its angle addition is then (2.24) to the last bit of that formula."""
    g = DrydenGusts(n_modes=50)
    w, a = g.frequencies, g.amplitudes
    sin_ph, cos_ph = np.sin(g.phases), np.cos(g.phases)

    def libm(t):  # sin(w t + phi) = sin(w t) cos(phi) + cos(w t) sin(phi), the kernel's order
        out = [0.0, 0.0, 0.0]
        for j in range(len(w)):
            sn, cs = math.sin(w[j] * t), math.cos(w[j] * t)
            for k in range(3):
                out[k] += a[k, j] * (sn * cos_ph[k, j] + cs * sin_ph[k, j])
        return out

    scale = a.sum(axis=1)
    for t in (0.0, 0.005, 3.7, 9.995, 250.0):
        np.testing.assert_allclose(record(g, [t])[0], libm(t), rtol=0, atol=4e-16 * scale.max())
        direct = [sum(a[k, j] * math.sin(w[j] * t + g.phases[k, j]) for j in range(len(w)))
                  for k in range(3)]  # fmt: skip
        tol = 1e-15 + scale.max() * np.spacing(w.max() * t + 2 * math.pi)
        np.testing.assert_allclose(record(g, [t])[0], direct, rtol=0, atol=tol)
    for t in (2.0e5, 1.0e7, -3.3e8):  # omega_max t beyond 2^20 rad
        np.testing.assert_array_equal(record(g, [t])[0], libm(t))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"sigma": -1.0}, "DrydenGusts.sigma"),
        ({"sigma": (0.5, -0.1, 0.5)}, "DrydenGusts.sigma"),
        ({"sigma": (0.5, 0.5)}, "DrydenGusts.sigma"),
        ({"sigma": float("nan")}, "DrydenGusts.sigma"),
        ({"time_scale": 0.0}, "DrydenGusts.time_scale"),
        ({"time_scale": -2.0}, "DrydenGusts.time_scale"),
        ({"n_modes": 0}, "DrydenGusts.n_modes"),
        ({"n_modes": 2.5}, "DrydenGusts.n_modes"),
        ({"band": (10.0, 1.0)}, "DrydenGusts.band"),
        ({"band": (3.0, 3.0)}, "DrydenGusts.band"),
        ({"band": (-1.0, 10.0)}, "DrydenGusts.band"),
        ({"band": (1.0,)}, "DrydenGusts.band"),
        ({"band": (1.0, float("inf"))}, "DrydenGusts.band"),
        ({"seed": -1}, "DrydenGusts.seed"),
        ({"seed": 1.5}, "DrydenGusts.seed"),
    ],
)
def test_bad_config_raises(kwargs, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        DrydenGusts(**kwargs)


def test_gust_memo_gives_the_same_bits_and_forgets_on_request():
    """``wind_batch_memo`` reads a Dryden component's gust from its memo when asked again at the
    same time (an RK4 step's t + dt/2 twice, its end as the next start) and gives exactly
    ``wind_batch``'s values; a cleared memo is recomputed, a stale one would be reused."""
    from marl_sampling.wind.kernel import new_memo, wind_batch, wind_batch_memo
    from marl_sampling.wind.turbulence import no_gust_table
    from marl_sampling.wind.uniform import UniformWind

    none = no_gust_table()

    spec = (UniformWind(2.0, 0.4) + DrydenGusts(seed=3)).kernel_spec()
    other = DrydenGusts(seed=4).kernel_spec()
    pts = np.random.default_rng(0).uniform(-5.0, 5.0, (7, 3))
    owners = np.full(7, -1, np.int64)
    memo = new_memo(len(spec.codes))
    t, h = 0.37, 0.005
    for t_k in (t, t + 0.5 * h, t + 0.5 * h, t + h, t + h, t + 1.5 * h):
        got, want = np.empty_like(pts), np.empty_like(pts)
        wind_batch_memo(spec.codes, spec.offsets, spec.params, pts, owners, t_k, got, memo, none)
        wind_batch(spec.codes, spec.offsets, spec.params, pts, owners, t_k, want)
        assert got.tobytes() == want.tobytes()
        assert memo[1, 0] == t_k and np.isnan(memo[0, 0])  # only the time-only gust is kept
    # the memo is keyed on time alone: its owner clears it when the field changes
    stale = np.empty_like(pts)
    wind_batch_memo(other.codes, other.offsets, other.params, pts, owners, t + 1.5 * h, stale,
                    memo[1:], none)  # fmt: skip
    fresh = np.empty_like(pts)
    wind_batch(other.codes, other.offsets, other.params, pts, owners, t + 1.5 * h, fresh)
    assert not np.array_equal(stale, fresh)
    memo[:, 0] = np.nan
    wind_batch_memo(other.codes, other.offsets, other.params, pts, owners, t + 1.5 * h, stale,
                    memo[1:], none)  # fmt: skip
    assert stale.tobytes() == fresh.tobytes()


def test_a_bad_wind_spec_names_the_wind():
    with pytest.raises(ValueError, match="wind 'dryden': DrydenGusts.sigma"):
        from_spec({"dryden": {"sigma": -1.0}})
    with pytest.raises(ValueError, match="bad options for wind 'uniform'"):
        from_spec({"uniform": {"nope": 1}})


def test_gust_table_holds_every_time_of_an_integration_with_the_same_bits():
    """``gust_table`` tabulates the modes' sines and cosines at the times ``advance`` and
    ``rk4_into`` ask for (t = k dt, then t + h / 2 and t + h per substep, t += h); ``gust_row``
    finds each of them, and the gust summed from the table is ``dryden_gust``'s, bit for bit,
    also for a field of other phases and amplitudes (the frequencies are the band's)."""
    from marl_sampling.wind.kernel import new_memo, wind_batch, wind_batch_memo
    from marl_sampling.wind.turbulence import _gust_sum, dryden_gust, gust_row, gust_table

    dt, n_sub, steps = 0.02, 4, 40
    h = dt / n_sub
    table = gust_table(DrydenGusts(seed=1).kernel_spec().params, dt, h, n_sub, steps)
    block = DrydenGusts(seed=9, sigma=(0.3, 1.2, 0.7)).kernel_spec().params
    asked = []
    for k in range(steps):
        t = k * dt
        for _ in range(n_sub):
            asked += [t, t + 0.5 * h, t + h]
            t += h
    assert len(set(asked)) > 8 * steps  # k dt and the accumulated end of step k - 1 differ
    for t in asked:
        r = gust_row(table, block, 0, t)
        assert r > 0 and table[r, 0] == t
        assert _gust_sum(block, 0, table, r) == dryden_gust(block, t)
    # through the wind kernel, with its memo: the same bits as without a table
    spec = DrydenGusts(seed=9, sigma=(0.3, 1.2, 0.7)).kernel_spec()
    pts = np.zeros((2, 3))
    owners = np.full(2, -1, np.int64)
    memo = new_memo(1)
    got, want = np.empty_like(pts), np.empty_like(pts)
    for t in asked[:30]:
        wind_batch_memo(spec.codes, spec.offsets, spec.params, pts, owners, t, got, memo, table)
        wind_batch(spec.codes, spec.offsets, spec.params, pts, owners, t, want)
        assert got.tobytes() == want.tobytes()


def test_gust_row_finds_nothing_for_other_times_or_frequencies():
    from marl_sampling.wind.turbulence import gust_row, gust_table, no_gust_table

    dt, n_sub, steps = 0.02, 4, 10
    params = DrydenGusts(seed=1).kernel_spec().params
    table = gust_table(params, dt, dt / n_sub, n_sub, steps)
    assert gust_row(table, params, 0, 3 * dt) > 0
    for t in (3 * dt + 1e-12, -dt, steps * dt + dt, float("nan"), float("inf"), 1e300):
        assert gust_row(table, params, 0, t) == -1
    other_band = DrydenGusts(seed=1, band=(1.0, 9.0)).kernel_spec().params
    other_n = DrydenGusts(seed=1, n_modes=20).kernel_spec().params
    assert gust_row(table, other_band, 0, 3 * dt) == -1
    assert gust_row(table, other_n, 0, 3 * dt) == -1
    assert gust_row(no_gust_table(), params, 0, 0.0) == -1
