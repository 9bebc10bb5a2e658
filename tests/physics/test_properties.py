"""Property tests (hypothesis) of the estimators, the wind fields, the quadrotor and the fleet.

Each property is a law of the maths the module documents, checked for random inputs in the
documented domain:

* LRT (``estimation/lrt.py``): a frame without a detection never raises a cell's log-likelihood
  ratio where the module promises it (P_d + P_f > 1: the criterion lies below m / 2), and never by
  more than m (c - m / 2) / N elsewhere; the update does not depend on the order of the
  vehicles; normalisation leaves the mean at zero.
* ADI (``estimation/diffusion.py``): the plain sum is conserved, a constant field stays constant
  bit for bit, and for r = alpha dt / dx^2 <= 1 (per axis) a non-negative field stays
  non-negative and the minimum never falls.
* GP (``estimation/gp.py``): the mapping error lies in [0, 1], never grows when a measurement is
  added, and ``GPMap`` equals the direct formula after any sequence of appends and drops.
* Grid Bayes filter (``estimation/grid_filter.py``): the posterior sums to one and stays finite
  for any log-likelihood without NaN or +inf (underflow to -1e308 or -inf everywhere included).
* Wind (``wind/``): every field is finite at any finite point; ``WindSum`` is linear.
* Quadrotor (``dynamics/quadrotor.py``): finite derivatives for bounded states, forces and
  winds; the fleet (``fleet.py``, quadrotor mode) never returns NaN in strong random winds.

``MARL_PROPERTY_SCALE=20 pytest tests/physics/test_properties.py`` multiplies the examples per test.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from marl_sampling._validation import seed_value
from marl_sampling.dynamics.quadrotor import (
    POINTS_PER_VEHICLE,
    QuadrotorParams,
    derivs_from_wind,
    induced_velocity,
    quadrotor_derivatives,
)
from marl_sampling.estimation.diffusion import ADIDiffuser, adi_diffuse
from marl_sampling.estimation.gp import GPMap, mapping_error
from marl_sampling.estimation.grid_filter import GridFilter
from marl_sampling.estimation.lrt import LikelihoodRatioTracker, sensor_responses, z_transform
from marl_sampling.fields.scales import ConstantScales, Dip, DipScales, TemporalDip
from marl_sampling.fleet import Fleet, FleetConfig
from marl_sampling.wind import (
    DrydenGusts,
    JetDownwash,
    RotorDownwash,
    ShipAirwake,
    UniformWind,
    WindSum,
)
from marl_sampling.wind.kernel import wind_batch

# examples per test; MARL_PROPERTY_SCALE=20 (say) runs a deeper search
_SCALE = float(os.environ.get("MARL_PROPERTY_SCALE", "1"))
FAST = settings(
    max_examples=int(40 * _SCALE), deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
SLOW = settings(
    max_examples=int(15 * _SCALE), deadline=None, suppress_health_check=[HealthCheck.too_slow]
)

seeds = st.integers(0, 2**32 - 1)


def finite(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


# ----------------------------------------------------------------------------- LRT


@st.composite
def sensors(draw, promise=True):
    """(P_d, P_f) with 0 < P_f < P_d < 1 (and P_d + P_f > 1 when ``promise``)."""
    p_f = draw(finite(0.02, 0.6))
    lo = max(p_f, 1.0 - p_f) if promise else p_f
    p_d = draw(finite(lo + 0.005, 0.995))
    assume(p_f < p_d < 1.0 and (not promise or p_d + p_f > 1.0))
    return p_d, p_f


def frame(rng, n_vehicles, n_det, half=5.0):
    centres = rng.uniform(-1.2 * half, 1.2 * half, (n_vehicles, 2))
    radii = rng.uniform(0.0, 2.0, n_vehicles)
    owner = rng.integers(0, n_vehicles, n_det).astype(np.int64)
    det = centres[owner] + rng.normal(0.0, 0.5, (n_det, 2))
    return centres, radii, det, owner


def tracker(p_d, p_f, n, n_vehicles, rho=0.5):
    return LikelihoodRatioTracker(n=n, p_d=p_d, p_f=p_f, rho_target=rho, n_vehicles=n_vehicles)


@FAST
@given(sensors(), st.integers(1, 8), st.integers(3, 40), seeds)
def test_lrt_a_frame_without_detections_never_raises_a_cell(sensor, n_vehicles, n, seed):
    p_d, p_f = sensor
    rng = np.random.default_rng(seed)
    tr = tracker(p_d, p_f, n, n_vehicles)
    tr.P = rng.normal(0.0, 5.0, tr.P.shape)
    for _ in range(3):
        centres, radii, _, _ = frame(rng, n_vehicles, 0)
        _, _, z_miss = sensor_responses(rng, p_f, tr.m, 0, 0, n_vehicles)
        before = tr.P.copy()
        tr.update(centres, radii, np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0), z_miss,
                  normalise=False)  # fmt: skip
        assert np.all(tr.P <= before)


@FAST
@given(sensors(promise=False), st.integers(1, 6), seeds)
def test_lrt_a_miss_raises_a_cell_by_at_most_the_criterion_margin(sensor, n_vehicles, seed):
    """For any P_d > P_f a no-detection response z < c adds m (z - m/2) / N <= m (c - m/2) / N
    (positive only when P_d + P_f < 1, where the criterion c lies above m / 2)."""
    p_d, p_f = sensor
    rng = np.random.default_rng(seed)
    tr = tracker(p_d, p_f, 20, n_vehicles)
    c = -float(z_transform(p_f))
    bound = tr.m * max(c - 0.5 * tr.m, 0.0) / n_vehicles
    centres, radii, _, _ = frame(rng, n_vehicles, 0)
    radii[:] = 1.0
    _, _, z_miss = sensor_responses(rng, p_f, tr.m, 0, 0, n_vehicles)
    tr.update(centres, radii, np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0), z_miss,
              normalise=False)  # fmt: skip
    assert np.all(tr.P <= n_vehicles * bound + 1e-12)  # N overlapping footprints at most


@FAST
@given(sensors(promise=False), st.integers(1, 8), st.integers(0, 8), st.integers(3, 30), seeds)
def test_lrt_update_is_invariant_to_the_order_of_vehicles(sensor, n_vehicles, n_det, n, seed):
    p_d, p_f = sensor
    rng = np.random.default_rng(seed)
    centres, radii, det, owner = frame(rng, n_vehicles, n_det)
    m = tracker(p_d, p_f, n, n_vehicles).m
    true = rng.random(n_det) < 0.5
    z_t, z_f, z_miss = sensor_responses(rng, p_f, m, int(true.sum()), int((~true).sum()),
                                        n_vehicles)  # fmt: skip
    z_det = np.empty(n_det)
    z_det[true], z_det[~true] = z_t, z_f
    perm = rng.permutation(n_vehicles)
    inv = np.argsort(perm)  # vehicle j of the original is vehicle inv[j] of the permuted frame
    a, b = tracker(p_d, p_f, n, n_vehicles), tracker(p_d, p_f, n, n_vehicles)
    P0 = rng.normal(0.0, 3.0, a.P.shape)
    a.P, b.P = P0.copy(), P0.copy()
    a.update(centres, radii, det, owner, z_det, z_miss, normalise=False)
    b.update(centres[perm], radii[perm], det, inv[owner], z_det, z_miss[perm], normalise=False)
    np.testing.assert_allclose(a.P, b.P, rtol=0, atol=1e-10 * (1 + np.abs(P0).max()))
    np.testing.assert_array_equal(a.seen, b.seen)


@FAST
@given(sensors(promise=False), st.integers(1, 8), st.integers(0, 8), st.integers(3, 30), seeds)
def test_lrt_normalisation_keeps_the_mean_at_zero(sensor, n_vehicles, n_det, n, seed):
    p_d, p_f = sensor
    rng = np.random.default_rng(seed)
    tr = tracker(p_d, p_f, n, n_vehicles)
    tr.P = rng.normal(0.0, 10.0, tr.P.shape)
    for _ in range(4):
        centres, radii, det, owner = frame(rng, n_vehicles, n_det)
        z_t, _, z_miss = sensor_responses(rng, p_f, tr.m, n_det, 0, n_vehicles)
        tr.update(centres, radii, det, owner, z_t, z_miss)
        assert abs(tr.P.mean()) <= 1e-12 * (1.0 + np.abs(tr.P).max())
        tr.predict()
        assert np.all(np.isfinite(tr.P))


# ----------------------------------------------------------------------------- ADI


@st.composite
def diffusion_problems(draw, max_r=None):
    """(field, alpha, dt, dx, dy) on a random grid; r_x, r_y <= max_r when given."""
    nx, ny = draw(st.integers(3, 24)), draw(st.integers(3, 24))
    field = draw(hnp.arrays(np.float64, (nx, ny), elements=finite(-1e3, 1e3)))
    dx, dy = draw(finite(0.01, 10.0)), draw(finite(0.01, 10.0))
    dt = draw(finite(1e-4, 10.0))
    top = 50.0 if max_r is None else max_r
    r = draw(finite(0.0, top))  # the larger of r_x, r_y
    alpha = r * min(dx, dy) ** 2 / dt
    return field, alpha, dt, dx, dy


@FAST
@given(diffusion_problems(), st.integers(1, 5))
def test_adi_conserves_the_sum(problem, steps):
    u, alpha, dt, dx, dy = problem
    d = ADIDiffuser(u.shape, alpha, dt, dx, dy)
    out = u.copy()
    for _ in range(steps):
        d.step(out)
    scale = np.abs(u).sum() + 1.0
    assert abs(out.sum() - u.sum()) <= 1e-12 * scale * steps * max(u.shape)
    np.testing.assert_array_equal(adi_diffuse(u, alpha, dt, dx, dy), d.step(u, out=out.copy()))


@FAST
@given(diffusion_problems(max_r=1.0), st.integers(1, 5))
def test_adi_keeps_positivity_for_r_at_most_one(problem, steps):
    u, alpha, dt, dx, dy = problem
    d = ADIDiffuser(u.shape, alpha, dt, dx, dy)
    assume(d.positivity_preserving)
    nonneg = np.abs(u)
    lo = u.min()
    for _ in range(steps):
        d.step(nonneg)
        d.step(u)
        assert nonneg.min() >= 0.0
        assert u.min() >= lo  # the discrete maximum principle
        lo = u.min()


@FAST
@given(diffusion_problems(), finite(-1e6, 1e6), st.integers(1, 4))
def test_adi_keeps_a_constant_field_constant(problem, value, steps):
    u, alpha, dt, dx, dy = problem
    c = np.full(u.shape, value)
    d = ADIDiffuser(u.shape, alpha, dt, dx, dy)
    for _ in range(steps):
        d.step(c)
    np.testing.assert_array_equal(c, np.full(u.shape, value))


# ----------------------------------------------------------------------------- GP


@st.composite
def scale_functions(draw):
    if draw(st.booleans()):
        return ConstantScales(draw(finite(0.3, 5.0)), draw(finite(0.3, 5.0)), draw(finite(0.5, 8)))
    base = draw(finite(1.0, 4.0))
    dips = tuple(
        Dip(
            draw(finite(-5, 5)),
            draw(finite(-5, 5)),
            # two dips may overlap: each below half the base keeps the scale positive
            draw(finite(-1.0, 0.45 * base)),
            draw(finite(0.3, 4.0)),
        )  # fmt: skip
        for _ in range(draw(st.integers(0, 2)))
    )
    tau = draw(finite(1.0, 8.0))
    temporal = None
    if draw(st.booleans()):
        temporal = TemporalDip(draw(finite(0.0, 24.0)), draw(finite(-2.0, 0.8 * tau)),
                               draw(finite(0.5, 4.0)))  # fmt: skip
    return DipScales(base_sigma=base, dips=dips, base_tau=tau, temporal_dip=temporal)


def space_time_points(rng, n, half=5.0, t_max=24.0):
    return np.column_stack(
        [rng.uniform(-half, half, n), rng.uniform(-half, half, n), rng.uniform(0, t_max, n)]
    )


@FAST
@given(scale_functions(), finite(1e-4, 10.0), st.integers(0, 30), seeds)
def test_gp_mapping_error_is_a_variance_that_measurements_only_reduce(scales, noise, n, seed):
    rng = np.random.default_rng(seed)
    q = space_time_points(rng, 25)
    d = space_time_points(rng, n)
    if n > 2:  # near-duplicate measurements, the hard case for the factorisation
        d[1] = d[0] + 1e-9
    previous = np.ones(len(q))
    for k in range(n + 1):
        err = mapping_error(q, d[:k], scales, noise)
        assert np.all(np.isfinite(err))
        assert np.all((err >= 0.0) & (err <= 1.0))
        assert np.all(err <= previous + 1e-9)
        previous = err


@SLOW
@given(
    scale_functions(),
    finite(1e-3, 1.0),
    st.sampled_from([1e-6, 1e-4, 0.05, 0.5]),
    st.lists(st.tuples(st.integers(0, 4), finite(0.0, 6.0), st.booleans()), max_size=12),
    seeds,
)
def test_gp_map_equals_the_direct_formula(scales, noise, threshold, ops, seed):
    """Any sequence of (append k points after a time step, drop stale or not)."""
    rng = np.random.default_rng(seed)
    grid = rng.uniform(-5, 5, (12, 2))
    gmap = GPMap(grid, scales, noise, threshold)
    t = 0.0
    for k, dt, drop in ops:
        t += dt
        pts = np.column_stack([rng.uniform(-5, 5, (k, 2)), np.full(k, t)])
        gmap.append(pts, rng.normal(size=k))
        if drop:
            gmap.drop_stale(t)
        t_query = t + rng.uniform(0.0, 2.0)
        q = np.column_stack([grid, np.full(len(grid), t_query)])
        direct = mapping_error(q, gmap.points, scales, noise)
        np.testing.assert_allclose(gmap.error_at(t_query), direct, rtol=0, atol=1e-8)
        assert np.all((gmap.error_at(t_query) >= 0) & (gmap.error_at(t_query) <= 1))
        if drop and len(gmap):
            assert gmap.temporal_weights(t)[0] >= threshold  # the oldest kept is not stale


# ----------------------------------------------------------------------------- grid filter

# log-likelihood values: ordinary, huge, underflowing, -inf (never NaN or +inf)
log_values = st.one_of(
    finite(-50.0, 50.0),
    st.sampled_from([-1e308, -1.7976931348623157e308, 1e308, -1e300, -745.0, -np.inf, 0.0]),
)


@st.composite
def filters_and_likelihoods(draw):
    shape = tuple(draw(st.lists(st.integers(1, 7), min_size=1, max_size=3)))
    axes = [np.linspace(0.0, 1.0, n) if n > 1 else np.array([0.5]) for n in shape]
    boundary = draw(st.sampled_from(["reflect", "truncate"]))
    n_updates = draw(st.integers(1, 6))
    lls = [draw(hnp.arrays(np.float64, shape, elements=log_values)) for _ in range(n_updates)]
    uniform = [draw(st.sampled_from([-1e308, -np.inf, -800.0])) for _ in range(2)]
    noise = draw(st.sampled_from([None, 0.0, 0.05, 0.3, 2.0]))
    return axes, boundary, lls, uniform, noise


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # -1e308 - 1e308
@FAST
@given(filters_and_likelihoods())
def test_grid_filter_posterior_sums_to_one_and_stays_finite(problem):
    axes, boundary, lls, uniform, noise = problem
    f = GridFilter(axes, boundary=boundary)

    def check():
        p = f.posterior()
        assert np.all(np.isfinite(p)) and np.all(p >= 0)
        assert abs(p.sum() - 1.0) <= 1e-9
        lp = f.log_posterior
        assert not np.any(np.isnan(lp)) and not np.any(lp == np.inf)
        assert np.all(np.isfinite(f.mean())) and np.isfinite(f.entropy())

    for ll in lls:
        accepted = f.update(ll)
        check()
        if noise:
            f.predict(noise)
            check()
        if not accepted:  # the fallback: the posterior is left as it was
            assert f.rejected_updates > 0
    for value in uniform:  # a likelihood that underflows everywhere
        before = f.posterior()
        f.update(np.full(f.shape, value))
        check()
        # flat (or rejected): no information, the posterior is unchanged
        np.testing.assert_allclose(f.posterior(), before, rtol=1e-12, atol=1e-300)


# ----------------------------------------------------------------------------- wind

coords = st.one_of(finite(-50.0, 50.0), finite(-1e18, 1e18), st.sampled_from([0.0, 1.0, -1.0]))
points3 = st.lists(st.tuples(coords, coords, coords), min_size=1, max_size=12)


@st.composite
def airwakes(draw):
    return ShipAirwake(
        speed=draw(finite(0.0, 20.0)),
        step_height=draw(finite(0.05, 10.0)),
        vortex_p=draw(finite(-0.999, 10.0)),
        vortex_s=draw(finite(0.01, 10.0)),
        origin=(draw(finite(-5, 5)), draw(finite(-5, 5)), draw(finite(-5, 5))),
        heading=draw(finite(-10.0, 10.0)),
        vortex_core=draw(st.one_of(st.just(0.0), finite(0.0, 3.0))),
    )


@st.composite
def rotor_downwashes(draw):
    n = draw(st.integers(1, 6))
    hubs = draw(hnp.arrays(np.float64, (n, 3), elements=finite(-5, 5)))
    axes = draw(hnp.arrays(np.float64, (n, 3), elements=finite(-1, 1)))
    assume(np.all(np.linalg.norm(axes, axis=1) > 1e-3))
    return RotorDownwash(
        hubs=hubs,
        induced_velocity=draw(finite(0.0, 15.0)),
        axes=axes,
        owners=tuple(draw(st.integers(-1, 3)) for _ in range(n)),
        rotor_radius=draw(finite(0.01, 1.0)),
        k=draw(finite(0.0, 5.0)),
        h=draw(finite(0.01, 1.0)),
    )


@st.composite
def jets(draw):
    return JetDownwash(
        source=(draw(finite(-5, 5)), draw(finite(-5, 5)), draw(finite(-5, 5))),
        W0=draw(finite(0.0, 20.0)),
        C=draw(finite(0.01, 3.0)),
        rho=draw(finite(0.1, 2.0)),
        mu=draw(finite(1e-5, 2.0)),
    )


@st.composite
def drydens(draw):
    lo = draw(finite(0.0, 5.0))
    return DrydenGusts(
        sigma=(draw(finite(0, 5)), draw(finite(0, 5)), draw(finite(0, 5))),
        time_scale=draw(finite(0.01, 10.0)),
        n_modes=draw(st.integers(1, 60)),
        band=(lo, lo + draw(finite(0.01, 20.0))),
        seed=draw(st.integers(0, 2**31)),
    )


@st.composite
def uniforms(draw):
    return UniformWind(draw(finite(0, 30)), draw(finite(-10, 10)), draw(finite(-10, 10)))


wind_fields = st.one_of(airwakes(), rotor_downwashes(), jets(), drydens(), uniforms())


@FAST
@given(wind_fields, points3, finite(-1e4, 1e4))
def test_every_wind_field_is_finite_everywhere(field, points, t):
    pts = np.array(points, dtype=np.float64)
    v = field.velocity(pts, t)  # raises ValueError on a non-finite velocity
    assert v.shape == pts.shape and np.all(np.isfinite(v))


@FAST
@given(airwakes(), st.data())
def test_the_airwake_is_finite_at_its_special_points(wake, data):
    """The separation corner, the foot of the step, the vortex centre, the reattachment point,
    the deck and the hangar faces (with small offsets)."""
    h = wake.step_height
    xz = [(0.0, h), (0.0, 0.0), wake.vortex_xz, wake.reattachment_xz, (1.0, 0.0), (0.0, 0.5 * h),
          (-1.0, h)]  # fmt: skip
    eps = data.draw(st.sampled_from([0.0, 1e-12, -1e-12, 1e-6, -1e-6]))
    pts = wake.to_inertial([x + eps for x, _ in xz], [z + eps for _, z in xz])
    v = wake.velocity(pts)
    assert np.all(np.isfinite(v))  # (with vortex_core = 0 the point vortex may be very fast)


@FAST
@given(st.lists(wind_fields, min_size=1, max_size=4), points3, finite(-1e3, 1e3))
def test_wind_sum_is_linear(fields, points, t):
    pts = np.array(points, dtype=np.float64)
    total = WindSum(fields)
    expect = np.zeros_like(pts)
    for f in fields:
        expect += f.velocity(pts, t)
    np.testing.assert_array_equal(total.velocity(pts, t), expect)
    # nested sums flatten; + builds the same sum
    nested = fields[0]
    for f in fields[1:]:
        nested = nested + f
    if len(fields) > 1:
        np.testing.assert_array_equal(nested.velocity(pts, t), expect)
    # the numba form of the sum agrees with the Python sum
    spec = total.kernel_spec()
    out = np.empty_like(pts)
    wind_batch(spec.codes, spec.offsets, spec.params, pts, np.full(len(pts), -1, np.int64),
               float(t), out)  # fmt: skip
    np.testing.assert_allclose(out, expect, rtol=1e-12, atol=1e-9)


# ----------------------------------------------------------------------------- quadrotor


@st.composite
def vehicle_states(draw, n):
    s = np.empty((n, 12))
    for i in range(n):
        s[i, 0:3] = [draw(finite(-100, 100)) for _ in range(3)]
        s[i, 3:6] = [draw(finite(-30, 30)) for _ in range(3)]
        s[i, 6] = draw(finite(-math.pi, math.pi))
        s[i, 7] = draw(finite(-1.55, 1.55))  # |theta| < pi/2: the Euler angles' domain
        s[i, 8] = draw(finite(-10, 10))
        s[i, 9:12] = [draw(finite(-30, 30)) for _ in range(3)]
    return s


@FAST
@given(st.integers(1, 4).flatmap(lambda n: st.tuples(vehicle_states(n), st.just(n))), st.data())
def test_quadrotor_derivatives_are_finite(state_n, data):
    state, n = state_n
    params = QuadrotorParams()
    forces = data.draw(hnp.arrays(np.float64, (n, 4), elements=finite(0.0, params.force_max)))
    # arbitrary winds at every hub and centre of mass
    winds = data.draw(hnp.arrays(np.float64, (n * POINTS_PER_VEHICLE, 3), elements=finite(-40, 40)))
    out = np.empty_like(state)
    derivs_from_wind(state, forces, winds, params.as_array(), out)
    assert np.all(np.isfinite(out))
    field = data.draw(st.one_of(uniforms(), airwakes(), drydens()))
    d = quadrotor_derivatives(state, forces, field, data.draw(finite(0, 1e3)), params)
    assert np.all(np.isfinite(d))


@st.composite
def strong_winds(draw):
    parts = []
    if draw(st.booleans()):
        parts.append(UniformWind(draw(finite(0, 12)), draw(finite(-4, 4)), draw(finite(-3, 3))))
    if draw(st.booleans()):
        parts.append(ShipAirwake(speed=draw(finite(0, 12)), vortex_core=draw(finite(0, 1.5))))
    parts.append(DrydenGusts(sigma=draw(finite(0, 3.0)), seed=draw(st.integers(0, 2**31))))
    return parts[0] if len(parts) == 1 else WindSum(parts)


@SLOW
@given(
    strong_winds(),
    st.integers(1, 4),
    st.booleans(),
    st.sampled_from(["oracle", "none", "nominal"]),
    finite(0.3, 3.0),
    seeds,
)
def test_the_fleet_never_returns_nan(wind, n, downwash, compensation, altitude, seed):
    rng = np.random.default_rng(seed)
    cfg = FleetConfig(n_vehicles=n, max_speed=3.0, altitude=altitude, dynamics="quadrotor",
                      wind=wind, mutual_downwash=downwash, compensation=compensation)  # fmt: skip
    fleet = Fleet(cfg)
    # closely spaced, some stacked: every vehicle in the others' wakes
    start = np.column_stack([rng.uniform(-0.5, 0.5, (n, 2)), altitude + rng.uniform(0, 1.0, n)])
    fleet.reset(start)
    for _ in range(12):
        cmd = rng.uniform(-10.0, 10.0, (n, 2))
        fleet.advance(cmd, dt=float(rng.choice([0.005, 0.05, 0.25])),
                      altitude=altitude + rng.uniform(-0.5, 0.5, n))  # fmt: skip
        for arr in (fleet.state, fleet.wind, fleet.rotor_forces):
            assert np.all(np.isfinite(arr))
        assert fleet.crashed.dtype == np.bool_
    # a crashed vehicle holds still and is reported
    assert np.all(fleet.velocities[fleet.crashed] == 0.0)


# ----------------------------------------------------------------------------- issue 18


@FAST
@given(finite(0.1, 20.0), finite(0.0, 1e12), finite(-1e12, 1e12))
def test_induced_velocity_never_divides_by_zero(vh, mu, climb):
    """(3.2)'s Newton root: finite, non-negative and at most the hover value for any air speed,
    even where the axial root rounds to 0 (a climb of 1e12 m/s), which divided by zero."""
    v = induced_velocity(vh, mu, climb)
    assert math.isfinite(v) and 0.0 <= v <= vh * (1 + 1e-12)


@SLOW
@given(st.sampled_from([1e4, 1e6, 1e8]), seeds)
def test_the_fleet_survives_gusts_far_beyond_the_envs_bound(sigma, seed):
    """The fleet itself takes any gust (the envs bound them at MAX_WIND_SPEED): a ZeroDivisionError
    came out of its substeps at sigma = 1e6; now the vehicles crash and nothing is NaN."""
    cfg = FleetConfig(n_vehicles=2, dynamics="quadrotor", wind=DrydenGusts(sigma=sigma, seed=seed))
    fleet = Fleet(cfg)
    fleet.reset(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]]))
    for _ in range(3):
        fleet.advance(np.ones((2, 2)), 0.03)
        assert np.all(np.isfinite(fleet.state))


@FAST
@given(st.one_of(st.integers(), st.booleans(), st.floats(), st.text(max_size=3), st.none()))
def test_one_seed_rule(seed):
    """``None`` or an integer >= 0 (NumPy integers too); anything else a ValueError."""
    ok = seed is None or (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0)
    if ok:
        assert seed_value(seed) == seed
        if seed is not None and seed < 2**63:
            assert seed_value(np.int64(seed)) == seed
    else:
        with pytest.raises(ValueError, match="seed must be None or an integer >= 0"):
            seed_value(seed)
