"""The flight experiments of 3.1.3 (Fig. 3.5), 3.1.4 (Fig. 3.6) and 3.3.2 (Fig. 3.10)."""

import functools

import numpy as np
import pytest

from baselines.potential_field import potential_field_velocity
from eval.reproduce.experiments.flight import (
    AVOIDANCE_STARTS,
    downwash_avoidance,
    proximity_flight,
    ship_landing,
    ship_surface,
)
from marl_sampling.wind.airwake import ShipAirwake

# the flight experiments of Figs. 3.4-3.10 (eval/reproduce/experiments/flight.py), flown in full
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def landing():
    return ship_landing(seed=0)


def test_ship_landing_touches_down_on_the_pad(landing):
    record, merits = landing
    assert merits["landed"], merits
    assert merits["landing_error_m"] < 0.15  # the stated tolerance
    assert 0.0 < merits["touchdown_speed_m_s"] < 0.5  # a gentle touchdown
    np.testing.assert_allclose(record.states[0, 0, :3], (4.0, 0.0, 2.0))


def test_ship_landing_never_passes_through_the_ship(landing):
    record, merits = landing
    x, z = record.states[:, 0, 0], record.states[:, 0, 2]
    surface = ship_surface(ShipAirwake(), x)
    assert np.all(z >= surface)  # z >= 0 over the deck, >= h over the hangar
    assert merits["min_clearance_m"] > 0.0


def test_ship_landing_estimates_the_prevailing_speed(landing):
    record, merits = landing
    est = record.estimates
    speeds, marg = est["speeds"], est["speed_marginal"]
    assert marg.shape == (len(est["t"]), len(speeds))
    np.testing.assert_allclose(marg.sum(axis=1), 1.0)
    assert np.ptp(marg[0]) < 1e-12  # a flat prior
    assert abs(merits["speed_estimate_m_s"] - 3.0) <= 0.2
    assert marg[-1][np.abs(speeds - 3.0) <= 0.2].sum() > 0.9


@pytest.fixture(scope="module")
def proximity():
    return proximity_flight(seed=0)


def test_proximity_flight_compensated_vehicle_settles(proximity):
    record, merits = proximity
    assert merits["compensated_final_error_m"] < 0.05
    assert merits["compensated_drop_m"] < 0.15
    assert np.abs(record.states[:, 0, :3] - (0.0, 0.0, 1.0)).max() < 0.05  # the upper one holds


def test_proximity_flight_nominal_vehicle_falls_through_the_wake(proximity):
    _, merits = proximity
    assert merits["nominal_drop_m"] > 1.0  # the sharp descent of 3.1.4
    assert merits["nominal_drop_m"] > 10 * merits["compensated_drop_m"]


def test_proximity_flight_estimates_the_induced_velocity(proximity):
    record, merits = proximity
    est = record.estimates
    assert abs(merits["vi_estimate_m_s"] - merits["vi_true_m_s"]) < 0.3
    first = np.ptp(est["vi_marginal"][est["t"] < 1.0], axis=1)
    assert np.all(first < 1e-12)  # flat before the wake is met
    assert est["vi_marginal"][-1].max() > 0.5


@pytest.fixture(scope="module")
def avoidance():
    planner = functools.partial(potential_field_velocity, k_w=1.5)
    return downwash_avoidance(planner, duration=20.0)


def test_straight_lines_cross_the_significant_downwash(avoidance):
    _, merits = avoidance
    assert merits["straight_line_crosses"]
    assert 0.4 < merits["significant_radius_m"] < 0.45  # |w| > 0.5 m/s, 1 m below the source


def test_the_planner_avoids_the_downwash_and_reaches_the_goal(avoidance):
    record, merits = avoidance
    for r in range(len(AVOIDANCE_STARTS)):
        assert not merits[f"run{r}_entered"], (r, merits[f"run{r}_min_distance_m"])
        assert merits[f"run{r}_reached"], r
        assert merits[f"run{r}_map_error_m"] < 0.15
    assert set(record.estimates["posteriors"]) == {0.0, 4.0, 8.0}  # 30 s lies past the end


def test_the_straight_line_enters_the_downwash():
    _, merits = downwash_avoidance(starts=AVOIDANCE_STARTS[1:3], duration=10.0)
    assert merits["run0_entered"] and merits["run1_entered"]
    assert merits["run0_reached"] and merits["run1_reached"]
