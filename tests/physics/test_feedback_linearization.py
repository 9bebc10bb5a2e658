"""The layered feedback-linearization controller of 3.1.2 and the experiment of Fig. 3.4."""

import math

import numpy as np
import pytest

from eval.reproduce.experiments.flight import waypoint_hold_in_wind
from marl_sampling.control.feedback_linearization import (
    FeedbackLinearization,
    FLGains,
    inner_decoupling,
    solve4,
)
from marl_sampling.dynamics.quadrotor import (
    QuadrotorParams,
    euler_rates_matrix,
    hover_state,
    quadrotor_derivatives,
    rk4_step,
    rotation_matrix,
    rotor_terms,
)
from marl_sampling.wind.uniform import UniformWind
from tests.twins import quadrotor as twin

P = QuadrotorParams()


def test_solve4_matches_numpy():
    rng = np.random.default_rng(0)
    for _ in range(50):
        A = rng.normal(size=(4, 4))
        b = rng.normal(size=4)
        x = np.empty(4)
        assert solve4(A.copy(), b.copy(), x)
        np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)
    assert not solve4(np.zeros((4, 4)), np.ones(4), np.empty(4))


def euler_second_derivative(state, deriv, h=1e-6):
    """(phi, theta, psi)'' from the model's derivatives: d/dt (W(phi, theta) omega)."""
    W0, W1 = np.empty((3, 3)), np.empty((3, 3))
    euler_rates_matrix(state[6], state[7], W0)
    ahead = state + h * deriv
    euler_rates_matrix(ahead[6], ahead[7], W1)
    return (W1 @ ahead[9:12] - W0 @ state[9:12]) / h


@pytest.mark.parametrize("aero", [True, False])
def test_decoupling_predicts_the_models_output_accelerations(aero):
    """y_in'' = drift + Delta F must equal what the 6-DOF model does with F, in a uniform wind."""
    rng = np.random.default_rng(1)
    wind = np.array([2.5, -1.0, 0.5])
    quad = P
    for _ in range(10):
        s = hover_state(rng.normal(size=3))
        s[3:6] = rng.normal(scale=2.0, size=3)
        s[6:9] = rng.uniform(-0.5, 0.5, 3)
        s[9:12] = rng.normal(scale=0.5, size=3)
        F = rng.uniform(1.0, 8.0, 4)
        R, W = np.empty((3, 3)), np.empty((3, 3))
        rotation_matrix(s[6], s[7], s[8], R)
        euler_rates_matrix(s[6], s[7], W)
        A_f, A_M, drag, vi = np.empty((3, 4)), np.empty((3, 4)), np.empty(3), np.empty(4)
        rotor_terms(s, R, np.tile(wind, (5, 1)), quad.as_array(), aero, A_f, A_M, drag, vi)
        Delta, drift = np.empty((4, 4)), np.empty(4)
        inner_decoupling(s, R, W, A_f, A_M, drag, quad.as_array(), Delta, drift)
        predicted = drift + Delta @ F
        if aero:
            field = UniformWind(math.hypot(wind[0], wind[1]), math.atan2(wind[1], wind[0]), wind[2])
            d = quadrotor_derivatives(s, F[None], field, 0.0, quad)[0]
        else:  # the nominal model: the rigid quadrotor of the NumPy twin
            d = twin.derivatives(s[None], F[None], None, 0.0, quad, aero=False)[0]
        actual = np.concatenate([euler_second_derivative(s, d), [d[5]]])
        np.testing.assert_allclose(predicted, actual, rtol=1e-4, atol=1e-4)


def fly(ctrl, state, steps, dt, command, wind=None, estimate=None):
    states = [state]
    for k in range(steps):
        f = command(ctrl, state, dt, estimate)
        state = rk4_step(state, f, wind, k * dt, dt, ctrl.params)
        states.append(state)
    return np.array(states)


def test_waypoint_step_in_still_air_converges():
    ctrl = FeedbackLinearization(P, aero=True)
    goal = np.array([1.0, -1.0, 2.0])
    s = hover_state((0, 0, 1))[None]
    traj = fly(ctrl, s, 2000, 0.005, lambda c, x, dt, e: c.waypoint(x, goal, yaw=0.3, dt=dt))
    assert np.linalg.norm(traj[-1, 0, :3] - goal) < 0.02
    assert abs(traj[-1, 0, 8] - 0.3) < 0.01
    assert np.abs(traj[:, 0, 6:8]).max() < FLGains().max_tilt + 0.05


def test_velocity_tracking_in_wind_with_the_wind_known():
    wind = UniformWind(3.0, 2.0)
    ctrl = FeedbackLinearization(P, aero=True)
    s = hover_state((0, 0, 1))[None]
    v_cmd = np.array([[0.5, 0.2]])

    def cmd(c, x, dt, e):
        return c.velocity(x, v_cmd, 1.0, dt=dt, wind_estimate=wind.vector)

    traj = fly(ctrl, s, 1600, 0.005, cmd, wind=wind)
    np.testing.assert_allclose(traj[-1, 0, 3:5], v_cmd[0], atol=0.01)
    assert abs(traj[-1, 0, 2] - 1.0) < 0.01


@pytest.mark.slow
def test_fig3_4_aerodynamic_model_has_lower_overshoot_and_settling_time():
    _, m = waypoint_hold_in_wind()
    assert m["aero_overshoot_m"] < 0.5 * m["nominal_overshoot_m"]
    assert m["aero_settling_s"] < m["nominal_settling_s"]
    assert m["nominal_overshoot_m"] > 0.05  # the wind really disturbs the nominal vehicle


def test_bad_gains_and_inputs_raise():
    with pytest.raises(ValueError, match="FLGains.attitude_kp"):
        FLGains(attitude_kp=-1.0)
    with pytest.raises(ValueError, match="max_tilt"):
        FLGains(max_tilt=2.0)
    ctrl = FeedbackLinearization()
    s = hover_state()[None]
    with pytest.raises(ValueError, match="position"):
        ctrl.waypoint(s, (0, 0), dt=0.01)
    with pytest.raises(ValueError, match="dt"):
        ctrl.waypoint(s, (0, 0, 1), dt=0.0)
    with pytest.raises(ValueError, match="wind_estimate"):
        ctrl.waypoint(s, (0, 0, 1), dt=0.01, wind_estimate=(np.nan, 0, 0))
