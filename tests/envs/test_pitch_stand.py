"""The pitch stand of 3.2: model (3.29)–(3.37), controller (3.38)–(3.43), Fig. 3.8, the env."""

import math
import warnings

import numpy as np
import pytest

from baselines.pitch_fl import PitchFeedbackLinearizationPolicy
from eval.reproduce.experiments.pitch import closed_loop_tracking, open_loop_settling
from eval.reproduce.figures.pitch import fig3_8
from marl_sampling.control.pitch_control import (
    PitchFeedbackLinearization,
    PitchGains,
    fl_coefficients,
    linearizing_input,
)
from marl_sampling.dynamics import quadrotor
from marl_sampling.dynamics.pitch_stand import (
    PitchStandParams,
    axial_flow,
    balancing_differential,
    induced_velocity,
    pitch_derivatives,
    rk4_step,
    rotor_terms,
    rotor_thrust,
)
from marl_sampling.envs import pitch_stand as env_module
from marl_sampling.envs.pitch_stand import PitchStandConfig, raw_env
from marl_sampling.estimation.wind_estimator import WindSpeedFilter

P = PitchStandParams()
RHO_A = P.air_density * P.disc_area


# ----------------------------------------------------------------------------- rotor, (3.31)–(3.32)


def test_induced_velocity_is_the_physical_root_of_3_31_and_3_32():
    omega, w = np.meshgrid(np.linspace(1.0, 900.0, 60), np.linspace(-12.0, 15.0, 55))
    vi = induced_velocity(omega, w, P)
    s = vi + w
    assert np.all(s > 0)  # net flow through the disc along the thrust
    momentum = 2.0 * RHO_A * vi * s  # (3.31)
    blade = P.thrust_coefficient * omega**2 - P.inflow_coefficient * s * omega  # (3.32)
    np.testing.assert_allclose(momentum, blade, rtol=1e-12, atol=1e-12 * blade.max())
    np.testing.assert_allclose(rotor_thrust(omega, w, P), blade, rtol=1e-12, atol=1e-12)
    # the other root of the quadratic reverses the flow through the disc
    for o, ww in [(500.0, 0.0), (300.0, 8.0), (800.0, -5.0)]:
        roots = np.roots(
            [2 * RHO_A, P.inflow_coefficient * o - 2 * RHO_A * ww, -P.thrust_coefficient * o**2]
        )
        assert min(roots) < 0 < max(roots)
        assert axial_flow(o, ww, P) == pytest.approx(max(roots), rel=1e-12)


def test_induced_velocity_limits_and_monotonicity():
    # Omega -> 0: no thrust, the flow tends to max(w, 0) continuously
    for w in (-3.0, 0.0, 2.0):
        assert axial_flow(0.0, w, P) == max(w, 0.0)
        assert axial_flow(1e-6, w, P) == pytest.approx(max(w, 0.0), abs=1e-6)
        assert rotor_thrust(0.0, w, P) == 0.0
    # thrust falls with climb and rises (bounded by k_1 Omega^2) in descent
    w = np.linspace(-30.0, 10.0, 400)
    T = rotor_thrust(500.0, w, P)
    assert np.all(np.diff(T) < 0)
    assert np.all(T < P.thrust_coefficient * 500.0**2)
    # blades at negative incidence above w = k_1 Omega / k_2: negative thrust, still finite
    w_zero = P.thrust_coefficient * 500.0 / P.inflow_coefficient
    assert rotor_thrust(500.0, w_zero - 0.5, P) > 0 > rotor_thrust(500.0, w_zero + 0.5, P)
    # no cancellation at extreme inflows
    assert np.all(np.isfinite(induced_velocity(900.0, np.array([-1e4, 1e4]), P)))


def test_axial_momentum_theory_agrees_with_the_quadrotor_root():
    """In climb (w >= 0) (3.31) is the quadrotor's (3.2) with mu = 0 at the same thrust."""
    for omega in (200.0, 500.0, 850.0):
        for w in (0.0, 1.0, 4.0, 7.0):
            if w >= P.thrust_coefficient * omega / P.inflow_coefficient:
                continue  # negative thrust: blades at negative incidence
            T = float(rotor_thrust(omega, w, P))
            vh = math.sqrt(T / (2.0 * RHO_A))
            vi_quad = quadrotor.induced_velocity(vh, 0.0, w)
            assert float(induced_velocity(omega, w, P)) == pytest.approx(vi_quad, rel=1e-10)


# ------------------------------------------------------------------------ moments, (3.34)–(3.37)


def frame(theta, alpha):
    b1 = np.array([math.cos(theta), 0.0, math.sin(theta)])
    b2 = np.array([0.0, 1.0, 0.0])
    b3 = np.cross(b1, b2)
    c3 = math.cos(alpha) * b3 - math.sin(alpha) * b1  # (3.24)
    return b1, b2, b3, c3


def test_thrust_moment_is_r_cross_t_and_b3_is_the_rotor_axis():
    rng = np.random.default_rng(0)
    for _ in range(20):
        theta = rng.uniform(-2, 2)
        state = np.array([[theta, rng.normal()]])
        speeds = rng.uniform(200, 800, (1, 2))
        terms = rotor_terms(state, speeds, rng.uniform(0, 8), P)
        a = float(terms.alpha[0])
        b1, b2, b3, c3 = frame(theta, a)
        assert b3 == pytest.approx([-math.sin(theta), 0.0, math.cos(theta)])  # b3 = b1 x b2
        l, d = P.arm_length, P.rotor_offset
        m = np.cross(l * b1 + d * b3, terms.thrust_1[0] * c3)
        m += np.cross(-l * b1 + d * b3, terms.thrust_2[0] * c3)
        assert float(m @ b2) == pytest.approx(float(terms.thrust_moment[0]), rel=1e-12, abs=1e-14)
        acc = -(terms.thrust_moment + terms.structural_moment) / P.inertia
        assert terms.theta_ddot == pytest.approx(acc)
        # with omega = -theta_dot b2, rotor 1 at l b1 moves along +b3 at l theta_dot: (3.29)
        omega_vec = -state[0, 1] * b2
        v_rotor = np.cross(omega_vec, l * b1)
        assert v_rotor == pytest.approx(l * state[0, 1] * b3)


def test_rotor_gyroscopic_moment_has_no_pitch_component():
    """(-theta_dot b2) x (J Omega c3) lies in the b1-b3 plane: the J term printed in the pitch
    equation (3.26)–(3.27) is not there; the b3 component is the yaw reaction (3.28)."""
    for theta, alpha, rate in [(0.3, 0.02, 1.5), (1.2, -0.01, -0.7)]:
        b1, b2, b3, c3 = frame(theta, alpha)
        J, o1, o2 = P.rotor_inertia, 600.0, 450.0
        d3 = c3  # alpha_1 = alpha_2 (3.33)
        gyro = np.cross(-rate * b2, J * o1 * c3 - J * o2 * d3)
        assert gyro @ b2 == pytest.approx(0.0, abs=1e-15)
        m3 = rate * (-J * o1 * math.sin(alpha) + J * o2 * math.sin(alpha))
        assert gyro @ b3 == pytest.approx(m3, rel=1e-12)  # (3.28) as printed


def mirror(state, speeds):
    return np.stack([math.pi - state[:, 0], -state[:, 1]], 1), speeds[:, ::-1].copy()


def test_mirror_symmetry_about_the_vertical():
    """Reflecting the stand about theta = pi/2 and swapping the rotors negates theta''."""
    rng = np.random.default_rng(1)
    state = np.stack([rng.uniform(-2, 3, 50), rng.normal(0, 2, 50)], 1)
    speeds = rng.uniform(100, 900, (50, 2))
    wind = rng.uniform(0, 8, 50)
    f = pitch_derivatives(state, speeds, wind, P)
    g = pitch_derivatives(*mirror(state, speeds), wind, P)
    np.testing.assert_allclose(g[:, 1], -f[:, 1], rtol=1e-10, atol=1e-10)
    # the printed J term of (3.37) breaks this symmetry (one more sign that it is a slip)
    printed = PitchStandParams(printed_gyroscopic_term=True)
    f = pitch_derivatives(state, speeds, wind, printed)
    g = pitch_derivatives(*mirror(state, speeds), wind, printed)
    assert np.max(np.abs(g[:, 1] + f[:, 1])) > 1e-3


def test_still_air_is_rotation_invariant_and_dissipative():
    rng = np.random.default_rng(2)
    rate = rng.normal(0, 3, 40)
    speeds = np.full((40, 2), 550.0)
    a = pitch_derivatives(np.stack([rng.uniform(-2, 2, 40), rate], 1), speeds, 0.0, P)
    b = pitch_derivatives(np.stack([rng.uniform(-2, 2, 40), rate], 1), speeds, 0.0, P)
    np.testing.assert_allclose(a, b, rtol=1e-12)  # no theta dependence without wind
    # equal speeds: the rising rotor loses thrust, the falling one gains: d(I theta_dot^2/2)/dt < 0
    assert np.all(rate * a[:, 1] < 0)


@pytest.mark.parametrize("wind", [0.5, 4.0, 8.0])
def test_pi_2_is_a_stable_equilibrium_of_the_open_loop(wind):
    """At theta = pi/2 both rotor axes face the wind: equal inflows, and alpha = 0 by (3.33)."""
    speeds = np.array([[500.0, 500.0]])
    x0 = np.array([[0.5 * math.pi, 0.0]])
    terms = rotor_terms(x0, speeds, wind, P)
    assert terms.alpha[0] == pytest.approx(0.0, abs=1e-15)
    assert terms.thrust_1[0] == pytest.approx(terms.thrust_2[0], rel=1e-12)
    assert pitch_derivatives(x0, speeds, wind, P)[0, 1] == pytest.approx(0.0, abs=1e-12)
    h = 1e-6
    jac = np.empty((2, 2))
    for j in range(2):
        e = np.zeros((1, 2))
        e[0, j] = h
        jac[:, j] = (
            pitch_derivatives(x0 + e, speeds, wind, P) - pitch_derivatives(x0 - e, speeds, wind, P)
        )[0] / (2 * h)
    assert np.all(np.linalg.eigvals(jac).real < 0)


def test_balance_of_thrust_and_structural_moment_off_pi_2():
    theta, wind, omega = math.pi / 4, 4.0, 500.0
    u = balancing_differential(theta, wind, omega, P)
    terms = rotor_terms([[theta, 0.0]], [[omega + u, omega - u]], wind, P)
    assert terms.structural_moment[0] < 0  # the flap pushes theta towards pi/2 ...
    assert u < 0  # ... so rotor 2 (the lower end) must out-pull rotor 1
    assert terms.thrust_moment[0] == pytest.approx(-terms.structural_moment[0], rel=1e-9)
    assert abs(u) < 0.05 * omega
    with pytest.raises(ValueError, match="no differential speed"):
        balancing_differential(theta, wind, omega, PitchStandParams(structural_coefficient=1e-2))


def test_rk4_is_fourth_order():
    x0 = np.array([[0.1, 0.5]])
    speeds = np.array([[560.0, 470.0]])

    def run(dt, T=1.0):
        x = x0
        for _ in range(int(round(T / dt))):
            x = rk4_step(x, speeds, 5.0, dt, P)
        return x

    ref = run(0.0005)
    e1 = np.abs(run(0.02) - ref).max()
    e2 = np.abs(run(0.01) - ref).max()
    assert 10 < e1 / e2 < 20


def test_bad_inputs_raise_naming_the_field():
    x = np.zeros((2, 2))
    with pytest.raises(ValueError, match="rotor_speeds"):
        pitch_derivatives(x, [[500.0, -1.0], [500.0, 500.0]], 1.0, P)
    with pytest.raises(ValueError, match="rotor_speeds"):
        pitch_derivatives(x, [[500.0, 500.0]], 1.0, P)
    with pytest.raises(ValueError, match="wind_speed"):
        pitch_derivatives(x, np.full((2, 2), 500.0), -1.0, P)
    with pytest.raises(ValueError, match="state"):
        pitch_derivatives([[np.nan, 0.0]], [[500.0, 500.0]], 1.0, P)
    with pytest.raises(ValueError, match="dt"):
        rk4_step(x, np.full((2, 2), 500.0), 1.0, 0.0, P)
    with pytest.raises(ValueError, match="PitchStandParams.inertia"):
        PitchStandParams(inertia=-0.1)
    with pytest.raises(ValueError, match="PitchStandParams.structural_coefficient"):
        PitchStandParams(structural_coefficient=math.inf)


# ------------------------------------------------------------------------ control, (3.38)–(3.43)


def simplified_acceleration(theta, rate, u, wind, omega, params):
    """(3.38) with Omega_1,2 = Omega +- u, as the text's assumptions give it (l on the whole
    thrust; one v_i), written independently of ``fl_coefficients``."""
    p = params
    alpha = p.flap_constant * wind * math.cos(theta)
    v = wind * math.sin(theta + alpha)
    vi = float(induced_velocity(omega, v, p))
    o1, o2 = omega + u, omega - u
    t1 = p.thrust_coefficient * o1**2 - p.inflow_coefficient * (v + p.arm_length * rate + vi) * o1
    t2 = p.thrust_coefficient * o2**2 - p.inflow_coefficient * (v - p.arm_length * rate + vi) * o2
    bracket = -p.arm_length * t1 + p.arm_length * t2
    bracket -= p.structural_coefficient * (o1**2 + o2**2) * alpha
    return -bracket / p.inertia


def test_corrected_3_42_matches_the_simplified_model():
    rng = np.random.default_rng(3)
    for _ in range(50):
        theta, rate = rng.uniform(-1.5, 2.5), rng.normal(0, 2)
        u, wind, omega = rng.normal(0, 80), rng.uniform(0, 8), rng.uniform(300, 700)
        a, b, c = fl_coefficients(theta, rate, wind, omega, P)
        got = a * u * u + b * u + c
        assert got == pytest.approx(
            simplified_acceleration(theta, rate, u, wind, omega, P), rel=1e-9
        )


def test_3_43_root_reaches_nu_and_is_the_near_one():
    rng = np.random.default_rng(4)
    theta = rng.uniform(-1, 2.5, 200)
    rate = rng.normal(0, 2, 200)
    wind = rng.uniform(0, 8, 200)
    nu = rng.normal(0, 30, 200)
    a, b, c = fl_coefficients(theta, rate, wind, 500.0, P)
    u = linearizing_input(a, b, c, nu)
    np.testing.assert_allclose(a * u * u + b * u + c, nu, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(u, (nu - c) / b, rtol=1e-2)  # a is small: near the affine root
    printed = -b / (2 * a) - np.sqrt(b * b - 4 * a * (c - nu)) / (2 * a)  # (3.43) as printed
    assert np.min(np.abs(printed)) > 10 * 900.0  # beyond any rotor speed
    # a = 0 (no wind, or theta = pi/2): finite and affine, where the printed form is 0/0
    a0, b0, c0 = fl_coefficients(0.5 * math.pi, 0.3, 4.0, 500.0, P)
    assert a0 == pytest.approx(0.0, abs=1e-18)
    assert float(linearizing_input(0.0, b0, c0, 2.0)) == pytest.approx((2.0 - c0) / b0)


def test_exact_linearization_of_the_simplified_plant():
    """On a plant that satisfies the text's assumptions exactly, theta'' = nu after (3.43)."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        theta, rate, wind, nu = (
            rng.uniform(0, 1.5),
            rng.normal(),
            rng.uniform(0, 6),
            rng.normal(0, 20),
        )
        a, b, c = fl_coefficients(theta, rate, wind, 500.0, P)
        u = float(linearizing_input(a, b, c, nu))
        assert simplified_acceleration(theta, rate, u, wind, 500.0, P) == pytest.approx(
            nu, abs=1e-8
        )


def test_controller_holds_the_balancing_speed_and_validates():
    ctrl = PitchFeedbackLinearization(P, nominal_speed=500.0)
    x = np.array([[0.0, 0.0]])
    for _ in range(800):
        speeds = ctrl.rotor_speeds(x, math.pi / 4, 4.0, 0.01)
        x = rk4_step(x, speeds, 4.0, 0.01, P)
    assert x[0, 0] == pytest.approx(math.pi / 4, abs=1e-3)
    u = balancing_differential(math.pi / 4, 4.0, 500.0, P)
    assert 0.5 * (speeds[0, 0] - speeds[0, 1]) == pytest.approx(u, abs=0.05)
    with pytest.raises(ValueError, match="nominal_speed"):
        PitchFeedbackLinearization(P, nominal_speed=1000.0)
    with pytest.raises(ValueError, match="wind_speed"):
        ctrl.rotor_speeds(x, 0.5, -1.0, 0.01)
    with pytest.raises(ValueError, match="PitchGains.kd"):
        PitchGains(kd=-1.0)


# ----------------------------------------------------------------------------- Fig. 3.8


@pytest.mark.parametrize("wind", [2.0, 4.0, 6.0])
def test_open_loop_settles_at_pi_2(wind):
    record, m = open_loop_settling(wind_speed=wind, duration=10.0)
    assert m["final_error"] < 1e-3
    assert m["settling_s"] < 6.0
    assert np.all(np.abs(record.states[:, 0]) < 0.75 * math.pi)  # within the env's stops


def test_closed_loop_tracks_pi_4_with_the_bayes_estimate():
    _, m = closed_loop_tracking()  # 4 m/s wind, noisy pitch, rate and anemometer
    assert m["rms_error"] < 0.005  # rad, second half of the run
    assert m["max_error"] < 0.01
    assert m["settling_s"] < 2.5  # into 0.05 rad
    assert m["overshoot"] < 0.1
    assert m["wind_estimate_error"] < 0.3
    _, blind = closed_loop_tracking(estimate="none")
    assert blind["overshoot"] > m["overshoot"]  # the wind-blind controller overshoots more


def test_wind_speed_filter_converges():
    rng = np.random.default_rng(6)
    f = WindSpeedFilter(sigma=0.5)
    for _ in range(400):
        est = f.update(3.2 + 0.5 * rng.standard_normal())
    assert est == pytest.approx(3.2, abs=0.15)
    assert f.posterior().sum() == pytest.approx(1.0)
    f.reset()
    assert f.estimate == pytest.approx(5.0)  # uniform prior on [0, 10]


@pytest.mark.slow
def test_fig3_8(tmp_path):
    m = fig3_8(tmp_path)
    assert (tmp_path / "fig3_8.png").stat().st_size > 10_000
    assert m["open_final_error"] < 1e-3
    assert m["closed_rms_error"] < 0.005


# ----------------------------------------------------------------------------- pitch_stand_v0


def test_env_passes_gymnasium_and_sb3_checkers():
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unbounded observation Box, no spec
        gym_check(raw_env(), skip_render_check=False)
        gym_check(raw_env(render_mode="rgb_array"), skip_render_check=False)
        sb3_check(raw_env(), warn=True)
    for name in ("env", "raw_env"):
        assert hasattr(env_module, name)
    assert isinstance(env_module.env(horizon=10), raw_env)


def rollout(env, seed, steps=60):
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards), info


def test_env_determinism():
    a = rollout(raw_env(), 7)
    b = rollout(raw_env(), 7)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    c = rollout(raw_env(), 8)
    assert not np.array_equal(a[0][0], c[0][0])
    env = raw_env()
    first = rollout(env, 7)
    again = rollout(env, 7)  # re-seeding the same instance replays the episode
    np.testing.assert_array_equal(first[0], again[0])


def test_env_observation_reward_and_task():
    env = raw_env()
    obs, info = env.reset(seed=3)
    c = env.cfg
    assert c.target_range[0] <= info["target"] <= c.target_range[1]
    assert c.wind_range[0] <= info["wind_speed"] <= c.wind_range[1]
    for _ in range(40):
        obs, r, *_, info = env.step(np.array([0.02, -0.01]))
    lay = env.observation_layout
    assert obs[lay["theta"]] * math.pi == pytest.approx(info["theta"], abs=5 * c.angle_noise)
    assert obs[lay["theta_dot"]] * c.rate_scale == pytest.approx(
        info["theta_dot"], abs=5 * c.rate_noise
    )
    assert obs[lay["target"]] * math.pi == pytest.approx(info["target"], rel=1e-6)
    assert obs[lay["wind_speed"]] * c.wind_scale == pytest.approx(info["wind_speed"], abs=0.3)
    expected = -(info["error"] ** 2) - c.effort_weight * 0.5 * (0.02**2 + 0.01**2)
    assert r == pytest.approx(expected, rel=1e-9)
    np.testing.assert_allclose(info["rotor_speeds"], [502.0, 499.0])
    # the true wind, or none, on request
    env = raw_env(wind_estimate="true")
    obs, info = env.reset(seed=3)
    assert obs[3] * 10.0 == pytest.approx(info["wind_speed"], rel=1e-6)
    obs, info = raw_env(wind_estimate="none").reset(seed=3)
    assert obs[3] == 0.0


def test_env_termination_clipping_and_truncation():
    env = raw_env(wind_range=(0.0, 0.0))
    env.reset(seed=0)
    for _ in range(500):
        obs, r, term, trunc, info = env.step(np.array([5.0, -5.0]))  # clipped to (1, -1)
        if term:
            break
    assert term and not trunc and info["crashed"]
    assert abs(info["theta"]) >= env.cfg.angle_limit
    assert r < -env.cfg.crash_cost + 1e-9
    np.testing.assert_allclose(info["rotor_speeds"], [600.0, 400.0])
    with pytest.raises(ValueError, match="finished episode"):
        env.step(np.zeros(2))
    env = raw_env(horizon=5)
    env.reset(seed=0)
    for _ in range(5):
        *_, term, trunc, _ = env.step(np.zeros(2))
    assert trunc and not term


def test_env_bad_config_and_action_raise():
    with pytest.raises(ValueError, match="unknown PitchStandConfig option"):
        raw_env(horizn=10)
    with pytest.raises(ValueError, match="speed_span"):
        raw_env(speed_span=600.0)
    with pytest.raises(ValueError, match="speed_max"):
        raw_env(nominal_speed=850.0)
    with pytest.raises(ValueError, match="target_range"):
        raw_env(target_range=(0.0, 3.0))
    with pytest.raises(ValueError, match="wind_estimate"):
        raw_env(wind_estimate="oracle")
    with pytest.raises(ValueError, match="wind_scale"):
        raw_env(wind_range=(0.0, 12.0))
    with pytest.raises(ValueError, match="dt"):
        raw_env(dt=-0.01)
    with pytest.raises(ValueError, match="render_mode"):
        raw_env(render_mode="ansi")
    with pytest.raises(ValueError, match="PitchStandParams.arm_length"):
        raw_env(params=PitchStandParams(arm_length=0.0))
    assert raw_env(config=PitchStandConfig(horizon=7)).cfg.horizon == 7
    env = raw_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))


def test_env_render_rgb_array():
    env = raw_env(render_mode="rgb_array")
    env.reset(seed=1)
    env.step(np.zeros(2))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 1.0  # something was drawn
    assert raw_env().render() is None
    env.close()


def episode_return(env, policy, seed):
    obs, _ = env.reset(seed=seed)
    if policy is not None:
        policy.reset(seed)
    total = 0.0
    while True:
        action = policy.act(obs) if policy is not None else np.zeros(2, np.float32)
        obs, r, term, trunc, info = env.step(action)
        total += r
        if term or trunc:
            return total, info


def test_baseline_beats_zero_action():
    env = raw_env()
    policy = PitchFeedbackLinearizationPolicy(env)
    assert not policy.privileged
    for seed in range(3):
        fl, info = episode_return(env, policy, seed)
        assert abs(info["error"]) < 0.02  # it tracks the target at the end of the episode
        zero, _ = episode_return(env, None, seed)
        assert fl > zero
        assert fl > 0.3 * zero - 1e-9  # and by a wide margin (returns are negative)
    action = policy.act(env.reset(seed=0)[0])
    assert action.shape == (2,) and action.dtype == np.float32
    assert env.action_space.contains(action)
