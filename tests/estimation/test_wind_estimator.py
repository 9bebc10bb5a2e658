"""Wind estimation (2.26)-(2.27): ``marl_sampling.estimation.wind_estimator``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from eval.reproduce.experiments.wind_estimation import fig2_3_experiment
from marl_sampling.estimation.wind_estimator import (
    AirwakeEstimator,
    DownwashEstimator,
    UniformWindEstimator,
    airspeed_log_likelihood,
    body_rotations,
    candidate_fields,
    expected_airspeed,
    measured_wind,
    pitot_measurement,
)
from marl_sampling.wind.airwake import ShipAirwake
from marl_sampling.wind.base import KIND_AIRWAKE, KIND_ROTOR_DOWNWASH
from marl_sampling.wind.downwash import RotorDownwash
from marl_sampling.wind.uniform import UniformWind
from tests.twins import wind_estimator as twin


def random_states(rng, n):
    wind = rng.normal(0, 2, (n, 3))
    vel = rng.normal(0, 1, (n, 3))
    att = rng.uniform([-0.6, -0.6, -math.pi], [0.6, 0.6, math.pi], (n, 3))
    return wind, vel, att


# ----------------------------------------------------------------------------- (2.26)


def test_expected_airspeed_matches_twin_and_is_body_frame():
    rng = np.random.default_rng(0)
    w, v, att = random_states(rng, 50)
    got = expected_airspeed(w, v, att)
    np.testing.assert_allclose(got, twin.expected_airspeed(w, v, att), atol=1e-13)
    # nose along +y (yaw pi/2), at rest, wind blowing towards +y: the air moves along the body +x
    np.testing.assert_allclose(
        expected_airspeed([0, 1.0, 0], [0, 0, 0], [0, 0, math.pi / 2]), [[1.0, 0, 0]], atol=1e-15
    )
    # flying at 2 m/s along +x in still air, level: relative air along body -x
    np.testing.assert_allclose(expected_airspeed([0, 0, 0], [2.0, 0, 0], [0, 0, 0]), [[-2, 0, 0]])
    # a single row broadcasts
    one = expected_airspeed(w[0], v, att)
    np.testing.assert_allclose(one, twin.expected_airspeed(np.tile(w[0], (50, 1)), v, att))
    # (2.26) inverted
    np.testing.assert_allclose(measured_wind(v, att, got), w, atol=1e-13)
    r = body_rotations(att)
    np.testing.assert_allclose(r @ np.swapaxes(r, 1, 2), np.tile(np.eye(3), (50, 1, 1)), atol=1e-14)


def test_pitot_measurement_noise():
    rng = np.random.default_rng(1)
    w, v, att = random_states(rng, 4000)
    clean = expected_airspeed(w, v, att)
    np.testing.assert_array_equal(pitot_measurement(w, v, att, 0.0, rng), clean)
    noisy = pitot_measurement(w, v, att, 0.1, np.random.default_rng(2))
    d = noisy - clean
    assert abs(d.mean()) < 0.005 and abs(d.std() - 0.1) < 0.003
    again = pitot_measurement(w, v, att, 0.1, np.random.default_rng(2))
    np.testing.assert_array_equal(noisy, again)
    with pytest.raises(ValueError, match="rng must be a numpy.random.Generator"):
        pitot_measurement(w, v, att, 0.1, 7)
    with pytest.raises(ValueError, match="sigma must be non-negative"):
        pitot_measurement(w, v, att, -0.1, rng)


def test_inertial_form_is_the_literal_likelihood():
    """The estimators' inertial-frame evaluation equals (2.27) on (2.26) literally."""
    rng = np.random.default_rng(3)
    est = UniformWindEstimator(speeds=np.linspace(0, 2, 9), directions=np.arange(12) * np.pi / 6)
    _, v, att = random_states(rng, 3)
    z = rng.normal(0, 1, (3, 3))
    winds = np.array([est.field(p).vector for p in est.filter.grid_points()])  # (G, 3)
    expected = np.stack([twin.expected_airspeed(np.tile(wg, (3, 1)), v, att) for wg in winds])
    literal = airspeed_log_likelihood(z, expected, est.sigma)
    fast = est._log_likelihood(np.zeros((3, 3)), measured_wind(v, att, z)).ravel()
    np.testing.assert_allclose(fast, literal, rtol=1e-10, atol=1e-9)
    # (2.27)'s exponent: no 1/2, sigma squared
    one = airspeed_log_likelihood([[0.1, 0, 0]], [[[0.0, 0, 0]]], 0.1)
    np.testing.assert_allclose(one, [-1.0])


# ----------------------------------------------------------------------------- kernel


def test_candidate_fields_airwake_matches_twin():
    template = ShipAirwake(origin=(1.0, -0.5, 0.2), heading=0.4, step_height=1.3)
    est = AirwakeEstimator(template, vortex_p=[0.3, 1.0, 2.5], vortex_s=[1.0, 3.0])
    rng = np.random.default_rng(4)
    pts = template.to_inertial(
        rng.uniform(0.1, 5, 40), rng.uniform(0.1, 3, 40), rng.normal(0, 1, 40)
    )
    got = est.unit_fields(pts)
    ps = [(p, s) for p in (0.3, 1.0, 2.5) for s in (1.0, 3.0)]
    want = twin.airwake_candidates(pts, ps, 1.3, (1.0, -0.5, 0.2), 0.4, template.vortex_core)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-11)
    # and each one is ShipAirwake at unit speed
    f = ShipAirwake(speed=1.0, origin=(1.0, -0.5, 0.2), heading=0.4, step_height=1.3,
                    vortex_p=2.5, vortex_s=1.0)  # fmt: skip
    np.testing.assert_allclose(got[4], f.velocity(pts), rtol=1e-13)


def test_candidate_fields_downwash_matches_twin():
    kh = [(0.0, 0.127), (1.0, 0.127), (2.0, 0.3)]
    est = DownwashEstimator((0.2, -0.1, 1.5), (0.1, -0.05, 0.3), k_values=[0.0, 1.0, 2.0],
                            h_values=[0.127, 0.3])  # fmt: skip
    rng = np.random.default_rng(5)
    pts = np.column_stack((rng.uniform(-0.2, 0.6, 400), rng.uniform(-0.5, 0.3, 400),
                           rng.uniform(0.0, 1.5, 400)))  # fmt: skip
    got = est.unit_fields(pts)
    assert np.count_nonzero(got[:, :, 2]) > 20
    want = twin.downwash_candidates(pts, (0.2, -0.1, 1.5), (0.1, -0.05, 0.3),
                                    [(k, h) for k in (0.0, 1.0, 2.0) for h in (0.127, 0.3)],
                                    0.21, 0.03, 0.127)  # fmt: skip
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    for i, (k, h) in enumerate(kh[:2]):
        f = RotorDownwash.quadrotor((0.2, -0.1, 1.5), (0.1, -0.05, 0.3), induced_velocity=1.0,
                                    k=k, h=h)  # fmt: skip
        np.testing.assert_allclose(got[2 * i], f.velocity(pts), rtol=1e-13)
    out = np.empty((0, 3, 3))
    candidate_fields(KIND_AIRWAKE, np.zeros((0, 10)), np.zeros((3, 3)), out)  # no candidates
    assert KIND_ROTOR_DOWNWASH != KIND_AIRWAKE


# ----------------------------------------------------------------------------- estimators


def test_uniform_estimator_converges_and_reports():
    rng = np.random.default_rng(6)
    truth = UniformWind(speed=1.37, heading=2.2)
    est = UniformWindEstimator()
    for _ in range(40):
        pos = rng.normal(0, 1, 3)
        _, v, att = random_states(rng, 1)
        z = pitot_measurement(truth.velocity(pos[None]), v, att, 0.1, rng)
        assert est.update(pos, v, att, z)
    e = est.estimate()
    assert abs(e["speed"] - 1.37) < 0.03 and abs(e["direction"] - 2.2) < 0.05
    m = est.estimate("mean")
    assert abs(m["speed"] - 1.37) < 0.03 and abs(m["direction"] - 2.2) < 0.05
    w = est.wind_estimate(np.zeros((5, 3)))
    assert w.shape == (5, 3)
    np.testing.assert_allclose(w, np.tile(truth.vector, (5, 1)), atol=0.06)
    assert est.marginal("speed").shape == (121,) and est.marginal("direction").shape == (144,)
    assert est.posterior().shape == (121, 144)
    est.predict(process_noise=(0.05, 0.05))
    assert est.marginal("speed").max() < 1.0


def test_uniform_estimator_wraps_direction():
    rng = np.random.default_rng(7)
    truth = UniformWind(speed=0.8, heading=-0.02)  # just below 0: across the seam
    est = UniformWindEstimator()
    for _ in range(10):
        z = pitot_measurement(truth.velocity([[0, 0, 0]]), [0, 0, 0], [0, 0, 0.5], 0.1, rng)
        est.update([0, 0, 0], [0, 0, 0], [0, 0, 0.5], z)
    d = est.estimate("mean")["direction"]
    assert abs((d + 0.02 + math.pi) % (2 * math.pi) - math.pi) < 0.06


def test_airwake_estimator_on_a_landing_approach():
    rng = np.random.default_rng(8)
    truth = ShipAirwake(speed=2.84, vortex_p=1.9, vortex_s=3.7)
    est = AirwakeEstimator()
    a, b = np.array([4.0, 0.0, 2.0]), np.array([2.0, 0.0, 0.3])
    v = (b - a) / 10.0
    att = np.array([0.05, -0.1, 0.2])
    pts = a + np.outer(np.arange(0, 10, 0.05), v)
    for p in pts:
        assert est.update(p, v, att, pitot_measurement(truth.velocity(p[None]), v, att, 0.1, rng))
    e = est.estimate()
    assert abs(e["speed"] - 2.84) <= 0.15
    err = np.abs(est.wind_estimate(pts) - truth.velocity(pts)).max()
    assert err < 0.2  # the truth lies between grid points (0.1 m/s, 0.25 and 0.5 in p, s)
    xz = est.vortex_location()
    assert np.hypot(xz[0] - truth.vortex_xz[0], xz[1] - truth.vortex_xz[1]) < 0.3
    # inside the ship every hypothesis predicts still air: no information
    before = est.posterior().copy()
    est.update([-1.0, 0.0, 0.5], [0, 0, 0], [0, 0, 0], [0.02, -0.01, 0.0])
    np.testing.assert_allclose(est.posterior(), before, rtol=1e-12)


def test_downwash_estimator_flat_outside_then_converges():
    rng = np.random.default_rng(9)
    src = (0.0, 0.0, 1.0)
    truth = RotorDownwash.quadrotor(src, induced_velocity=4.23, k=1.1)
    est = DownwashEstimator(src)
    att = np.zeros(3)
    v = np.array([-0.25, 0.0, 0.0])
    # far from the wake: every hypothesis predicts still air, the posterior stays flat
    for x in np.linspace(2.0, 1.0, 20):
        p = np.array([x, 0.0, 0.5])
        est.update(p, v, att, pitot_measurement(truth.velocity(p[None]), v, att, 0.1, rng))
    np.testing.assert_allclose(est.posterior(), 1.0 / est.filter.size, rtol=1e-12)
    # two passes under rotors 1 and 2 at two depths identify v_i and k
    for z in (0.85, 0.5):
        for x in np.linspace(0.6, -0.6, 97):
            p = np.array([x, 0.0, z])
            est.update(p, v, att, pitot_measurement(truth.velocity(p[None]), v, att, 0.1, rng))
    e = est.estimate()
    assert abs(e["induced_velocity"] - 4.23) <= 0.15 and abs(e["k"] - 1.1) <= 0.25
    assert e["h"] == 0.127
    under = np.array([[0.21, 0.0, 0.5], [-0.21, 0.0, 0.85], [0.0, 0.21, 0.6]])
    np.testing.assert_allclose(est.wind_estimate(under), truth.velocity(under), atol=0.2)
    # moving the other vehicle moves the estimated wake with it
    est.set_source((1.0, 0.0, 1.0))
    w = est.wind_estimate([[1.21, 0.0, 0.5]])
    assert w[0, 2] < -7.0


def test_downwash_update_can_move_the_source():
    est = DownwashEstimator((0.0, 0.0, 1.0))
    f = RotorDownwash.quadrotor((0.5, 0.0, 1.0), induced_velocity=4.0)
    p = np.array([0.71, 0.0, 0.5])
    z = expected_airspeed(f.velocity(p[None]), [0, 0, 0], [0, 0, 0])
    est.update(p, [0, 0, 0], [0, 0, 0], z, source_position=(0.5, 0.0, 1.0))
    assert est.source_position == (0.5, 0.0, 1.0)
    assert est.marginal("induced_velocity").max() > 0.1


def test_bad_input_names_the_field():
    est = UniformWindEstimator()
    with pytest.raises(ValueError, match="UniformWindEstimator.update measured_airspeed"):
        est.update([0, 0, 0], [0, 0, 0], [0, 0, 0], [0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="UniformWindEstimator.update attitude must have shape"):
        est.update(np.zeros((3, 3)), [0, 0, 0], np.zeros((2, 3)), [0, 0, 0])
    with pytest.raises(ValueError, match="UniformWindEstimator.sigma must be positive"):
        UniformWindEstimator(sigma=0.0)
    with pytest.raises(ValueError, match="UniformWindEstimator.speeds must be >= 0"):
        UniformWindEstimator(speeds=[-1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="UniformWindEstimator.directions must be uniformly"):
        UniformWindEstimator(directions=np.linspace(0, math.pi, 10))
    with pytest.raises(ValueError, match="AirwakeEstimator.vortex_s must be > 0"):
        AirwakeEstimator(vortex_s=[0.0, 1.0])
    with pytest.raises(ValueError, match="AirwakeEstimator.vortex_p must be > -1"):
        AirwakeEstimator(vortex_p=[-1.0, 1.0])
    with pytest.raises(ValueError, match="AirwakeEstimator.template must be a ShipAirwake"):
        AirwakeEstimator(template=UniformWind())
    with pytest.raises(ValueError, match="DownwashEstimator.source_position"):
        DownwashEstimator((0.0, 1.0))
    with pytest.raises(ValueError, match="DownwashEstimator.k_values must be >= 0"):
        DownwashEstimator((0, 0, 1), k_values=[-1.0, 1.0])
    with pytest.raises(ValueError, match="DownwashEstimator.h_values must be > 0"):
        DownwashEstimator((0, 0, 1), h_values=[0.0, 1.0])
    with pytest.raises(ValueError, match="parameter must be one of"):
        est.marginal("heading")
    with pytest.raises(ValueError, match="which must be 'map' or 'mean'"):
        est.parameters("median")
    with pytest.raises(ValueError, match="expected must have shape"):
        airspeed_log_likelihood(np.zeros((2, 3)), np.zeros((4, 3, 3)), 0.1)


# ----------------------------------------------------------------------------- Fig. 2.3


@pytest.mark.slow
def test_fig2_3_map_converges():
    rec = fig2_3_experiment(seconds=8.0, rng=np.random.default_rng(0))
    assert rec.t.shape == (161,) and rec.speed_marginal.shape == (161, 121)
    assert rec.t[0] == 0.0 and math.isclose(rec.t[1], 0.05)
    np.testing.assert_allclose(rec.speed_marginal[0], 1 / 121)  # the prior
    np.testing.assert_allclose(rec.speed_marginal.sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(rec.direction_marginal.sum(axis=1), 1.0, rtol=1e-12)
    err = rec.errors()
    assert err[-1, 0] <= 0.05 and err[-1, 1] <= 0.05
    assert rec.converged_time() < 2.0
    assert err[1:].max(axis=0)[1] < 0.2  # no excursion after the first reading
    # the vehicle really moved and turned
    assert np.ptp(rec.states[:, 0]) > 0.3 and np.ptp(rec.states[:, 8]) > 0.5
