"""``quadrotor_wind_v0``: checkers, determinism, physics twin, events, reward, baselines."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check
from stable_baselines3.common.env_checker import check_env as sb3_check

from baselines.flight import (
    AttitudePIDPolicy,
    FLEstimatedWindPolicy,
    FLNominalPolicy,
    FLTrueWindPolicy,
)
from marl_sampling import registry
from marl_sampling.control.feedback_linearization import FLGains
from marl_sampling.dynamics.quadrotor import QuadrotorParams, euler_rates_matrix, hover_state
from marl_sampling.envs import quadrotor_wind as qw
from marl_sampling.wind.base import spec_of
from marl_sampling.wind.turbulence import no_gust_table
from tests.twins import quadrotor as twin

P = QuadrotorParams()
HOVER = 2.0 * (P.hover_force - P.force_min) / (P.force_max - P.force_min) - 1.0
CONFIGS = [(task, mode) for task in qw.TASKS for mode in qw.ACTION_MODES]


def hover_action(mode="rotor"):
    if mode == "rotor":
        return np.full(4, HOVER, np.float32)
    return np.array([0.0, 0.0, 0.0, HOVER], np.float32)


def run_episode(env, policy=None, seed=0, actions=None):
    """(observations, rewards, infos) of a whole episode."""
    obs, info = env.reset(seed=seed)
    if policy is not None:
        policy.reset(seed)
    observations, rewards, infos = [obs], [], [info]
    for k in range(env.cfg.horizon):
        a = policy.act(obs) if policy is not None else actions[k % len(actions)]
        obs, r, terminated, truncated, info = env.step(a)
        observations.append(obs)
        rewards.append(r)
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards), infos


# ----------------------------------------------------------------------------- checkers


@pytest.mark.parametrize("task, mode", CONFIGS)
def test_gymnasium_and_sb3_checkers_pass(task, mode):
    config = {"task": task, "action_mode": mode}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning of ours may slip through
        warnings.filterwarnings("ignore", message=".*not having a spec.*")
        gym_check(qw.raw_env(**config), skip_render_check=False)
        sb3_check(qw.raw_env(**config), warn=True)
        gym_check(qw.raw_env(render_mode="rgb_array", **config), skip_render_check=False)


def test_registration_and_gymnasium_make():
    record = registry.spec(qw.ENV_ID)
    assert (record.module, record.kind) == ("marl_sampling.envs.quadrotor_wind", "gymnasium")
    assert record.gymnasium_id == qw.GYMNASIUM_ID
    with pytest.raises(ValueError, match="already registered"):  # another record, same id
        registry.register(qw.ENV_ID, record.module, record.kind, record.gymnasium_id)
    env = gymnasium.make(qw.GYMNASIUM_ID, task="ship_landing")
    assert env.unwrapped.cfg.task == "ship_landing"
    gym_check(env.unwrapped, skip_render_check=False)  # with a spec: every render mode
    assert isinstance(registry.make(qw.ENV_ID, task="proximity"), qw.raw_env)


def test_render_shows_a_frame():
    env = qw.raw_env(task="ship_landing", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 5  # something is drawn
    assert qw.raw_env().render() is None


def test_render_draws_the_wind_in_the_air_only():
    """The side view's arrows are the episode's wind (the airwake over the deck), drawn only
    outside the ship's hull and hangar."""
    env = qw.raw_env(task="ship_landing", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    side = env._fig.axes[0]
    (arrows,) = side.collections  # the quiver; the ship is a patch
    pts = arrows.get_offsets()
    assert len(pts) > 20
    h = env.cfg.step_height
    assert np.all(pts[:, 1] >= 0.0) and not np.any((pts[:, 0] < 0.0) & (pts[:, 1] < h))
    y = env.state[1]
    xyz = np.column_stack((pts[:, 0], np.full(len(pts), y), pts[:, 1]))
    w = env.wind_field.velocity(xyz, env.time)
    np.testing.assert_allclose(arrows.U, w[:, 0])
    np.testing.assert_allclose(arrows.V, w[:, 2])
    env.close()


# ----------------------------------------------------------------------------- determinism


@pytest.mark.parametrize("task", ["hover", "ship_landing", "proximity"])
def test_same_seed_same_episode_other_seed_other_episode(task):
    env_a, env_b = qw.raw_env(task=task), qw.raw_env(task=task)
    rng = np.random.default_rng(5)
    actions = (HOVER + rng.uniform(-0.05, 0.05, (97, 4))).astype(np.float32)
    a = run_episode(env_a, FLNominalPolicy(env_a), seed=3)
    b = run_episode(env_b, FLNominalPolicy(env_b), seed=3)
    assert len(a[1]) > 100  # a real episode, not a crash in the first steps
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[2] == b[2]
    c = run_episode(env_a, FLNominalPolicy(env_a), seed=4)
    assert not np.array_equal(a[0][: len(c[0])], c[0][: len(a[0])])
    assert env_a.wind_parameters != env_b.wind_parameters
    # open-loop actions: bit for bit again, through a reset without a seed in between
    d = run_episode(env_a, seed=11, actions=actions)
    env_a.reset()
    e = run_episode(env_a, seed=11, actions=actions)
    np.testing.assert_array_equal(d[0], e[0])
    np.testing.assert_array_equal(d[1], e[1])


def test_wind_parameters_within_their_documented_ranges():
    cfg = qw.QuadrotorWindConfig()
    for task in qw.TASKS:
        env = qw.raw_env(task=task)
        for seed in range(20):
            _, info = env.reset(seed=seed)
            w = info["wind_parameters"]
            assert cfg.gust_sigma_range[0] <= w["gust_sigma"] <= cfg.gust_sigma_range[1]
            if task in ("hover", "waypoint"):
                assert cfg.wind_speed_range[0] <= w["speed"] <= cfg.wind_speed_range[1]
            elif task == "ship_landing":
                assert cfg.airwake_speed_range[0] <= w["speed"] <= cfg.airwake_speed_range[1]
                assert cfg.vortex_p_range[0] <= w["vortex_p"] <= cfg.vortex_p_range[1]
                assert np.hypot(*(env.target[:2] - (2.0, 0.0))) <= cfg.pad_jitter * math.sqrt(2)
                assert env.target[2] == 0.0
            else:
                lo, hi = cfg.downwash_vi_range
                assert lo <= w["induced_velocity"] <= hi
                np.testing.assert_allclose(env.other_vehicle, (0.0, 0.0, 2.0))


# ----------------------------------------------------------------------------- physics


def test_rotor_mode_step_matches_the_numpy_twin():
    """One env step is dt / physics_dt RK4 steps of the twin at the mapped forces."""
    for task in qw.TASKS:
        env = qw.raw_env(task=task, pitot_sigma=0.0)
        env.reset(seed=2)
        action = np.array([0.1, -0.3, 0.05, -0.2], np.float32)
        forces = P.force_min + 0.5 * (action.astype(np.float64) + 1.0) * (P.force_max - P.force_min)
        for _ in range(5):
            s = env.state[None]
            t = env.time
            for j in range(env.cfg.substeps):
                tau = t + j * env.cfg.physics_dt
                s = twin.rk4(s, forces[None], env.wind_field.velocity, tau, env.cfg.physics_dt, P)
            obs, *_ = env.step(action)
            np.testing.assert_allclose(env.state, s[0], rtol=1e-9, atol=1e-10)
            np.testing.assert_allclose(env.rotor_forces, forces)
        # the observation: every part as documented, the pitot noise-free here
        d = qw.decode_observation(obs, env.cfg)
        x = env.state
        np.testing.assert_allclose(d["position"], x[:3], atol=1e-5)
        np.testing.assert_allclose(d["velocity"], x[3:6], atol=1e-5)
        np.testing.assert_allclose(d["attitude"], x[6:9], atol=1e-5)
        np.testing.assert_allclose(d["body_rates"], x[9:12], atol=1e-5)
        R = twin.rotation(x[6], x[7], x[8])[0]
        w = env.wind_field.velocity(x[None, :3], env.time)[0]
        np.testing.assert_allclose(d["airspeed"], R.T @ (w - x[3:6]), atol=1e-5)
        np.testing.assert_allclose(d["target"], env.target, atol=1e-6)
        assert d["time"] == pytest.approx(env.time, abs=1e-6)
        np.testing.assert_allclose(qw.state_from_observation(obs), x, atol=1e-5)


def test_pitot_noise_has_the_documented_sigma():
    still = {"wind_speed_range": (0.0, 0.0), "gust_sigma_range": (0.0, 0.0)}
    env = qw.raw_env(task="hover", pitot_sigma=0.1, **still)
    env.reset(seed=0)  # at rest in hover forces: an equilibrium
    sl = env.observation_layout["airspeed"]
    errs = []
    for _ in range(400):
        obs, *_ = env.step(hover_action())
        x = env.state
        R = twin.rotation(x[6], x[7], x[8])[0]
        w = env.wind_field.velocity(x[None, :3], env.time)[0]
        errs.append(obs[sl] * 10.0 - R.T @ (w - x[3:6]))
    assert np.std(errs) == pytest.approx(0.1, rel=0.1)
    assert abs(np.mean(errs)) < 0.02


def euler_and_rate_accelerations(state, forces):
    """(phi, theta, psi)'' by a finite difference of the twin's Euler rates, and omega'."""
    d = twin.derivatives(state[None], forces[None], None, 0.0, P, aero=False)[0]
    h = 1e-7
    d_ahead = twin.derivatives((state + h * d)[None], forces[None], None, 0.0, P, aero=False)[0]
    return (d_ahead[6:9] - d[6:9]) / h, d[9:12]


def test_attitude_mode_inner_loop_obeys_its_documented_laws():
    """The forces of one physics step give the PD roll and pitch accelerations, the yaw-rate
    law and the commanded thrust, on the nominal model (the twin with aero=False)."""
    cfg = qw.QuadrotorWindConfig(action_mode="attitude")
    g = FLGains()
    rng = np.random.default_rng(0)
    for _ in range(20):
        s = hover_state((0.0, 0.0, 1.0), rng.uniform(-1, 1))
        s[6:8] = rng.uniform(-0.05, 0.05, 2)
        s[9:12] = rng.normal(scale=0.05, size=3)
        a = np.array(
            [*rng.uniform(-0.08, 0.08, 2), rng.uniform(-1, 1), HOVER + rng.uniform(-0.1, 0.1)]
        )
        limits = np.zeros(qw.N_LIMITS)
        limits[qw.L_TILT], limits[qw.L_YAW_RATE] = cfg.max_tilt, cfg.max_yaw_rate
        limits[qw.L_GROUND_Z] = -100.0
        forces, wind_cm = np.zeros((1, 4)), np.zeros((1, 3))
        f_prev = np.full(4, P.hover_force)
        spec = spec_of(None)  # still air
        state = s[None].copy()
        memo = np.zeros((0, 4))  # still air: no gust to remember
        wind = (spec.codes, spec.offsets, spec.params, memo, no_gust_table())
        qw.advance(state, a, True, wind, 0.0, 1e-4, 1, P.as_array(), g.as_array(), limits, f_prev,
                   forces, wind_cm, qw.step_workspace(), True)  # fmt: skip
        F = forces[0]
        assert np.all((F > P.force_min) & (F < P.force_max))  # unsaturated: the laws hold
        thrust = 4.0 * (P.force_min + 0.5 * (a[3] + 1.0) * (P.force_max - P.force_min))
        assert F.sum() == pytest.approx(thrust, rel=1e-9)
        euler_acc, omega_dot = euler_and_rate_accelerations(s, F)
        W = np.empty((3, 3))
        euler_rates_matrix(s[6], s[7], W)
        rates = W @ s[9:12]
        for i in range(2):
            want = g.attitude_kp * (a[i] * cfg.max_tilt - s[6 + i]) - g.attitude_kd * rates[i]
            assert euler_acc[i] == pytest.approx(want, rel=1e-4, abs=1e-3)
        cap = 2.0 * P.moment_coefficient * min(thrust / 4 - P.force_min, P.force_max - thrust / 4)
        cap /= P.inertia[2]
        want_r = np.clip(g.yaw_kd * (a[2] * cfg.max_yaw_rate - s[11]), -cap, cap)
        assert omega_dot[2] == pytest.approx(want_r, rel=1e-6, abs=1e-6)


def test_attitude_mode_tracks_roll_and_yaw_rate_commands():
    env = qw.raw_env(
        task="hover", action_mode="attitude", wind_speed_range=(0, 0), gust_sigma_range=(0, 0)
    )
    env.reset(seed=0)
    for _ in range(100):  # 2 s: the yaw authority (c_m) is small
        env.step(np.array([0.25, 0.0, 0.5, HOVER], np.float32))
    x = env.state
    assert x[6] == pytest.approx(0.25 * env.cfg.max_tilt, abs=0.01)
    assert x[11] == pytest.approx(0.5 * env.cfg.max_yaw_rate, abs=0.02)


# ----------------------------------------------------------------------------- episode ends


def test_ground_strike_ends_the_episode_with_the_crash_cost():
    env = qw.raw_env(task="hover")
    env.reset(seed=0)
    for _ in range(200):
        obs, r, terminated, truncated, info = env.step(np.full(4, -1.0, np.float32))
        if terminated:
            break
    assert info["event"] == "ground_strike" and not truncated and not info["is_success"]
    steps = round(info["time"] / env.cfg.dt)
    assert r < -env.cfg.crash_cost * (env.cfg.horizon - steps) + 1e-9
    with pytest.raises(ValueError, match="reset"):
        env.step(np.zeros(4, np.float32))


@pytest.mark.parametrize(
    "config, action, event",
    [
        ({"task": "hover"}, [1.0, -1.0, 0.0, 0.0], "flip"),
        ({"task": "ship_landing"}, [-1.0, -1.0, -1.0, -1.0], "deck_strike"),
        (
            {"task": "ship_landing", "ship_start": (-0.5, 0.0, 1.5), "start_jitter": 0.0},
            [-1.0, -1.0, -1.0, -1.0],
            "hangar_strike",
        ),
        ({"task": "hover", "max_distance": 1.0}, [0.5, 0.5, 0.5, 0.5], "out_of_bounds"),
        (
            {"task": "proximity", "proximity_offset": 0.0, "downwash_vi_range": (2.0, 2.0)},
            [1.0, 1.0, 1.0, 1.0],
            "collision",
        ),
    ],
)
def test_each_failure_is_reported(config, action, event):
    env = qw.raw_env(**config)
    env.reset(seed=1)
    for _ in range(env.cfg.horizon):
        _, _, terminated, truncated, info = env.step(np.asarray(action, np.float32))
        if terminated or truncated:
            break
    assert terminated and info["event"] == event and not info["is_success"]


def test_truncation_at_the_horizon():
    env = qw.raw_env(task="hover", horizon=30)
    pol = FLTrueWindPolicy(env)
    obs, rewards, infos = run_episode(env, pol, seed=0)
    assert len(rewards) == 30 and infos[-1]["event"] == "none" and infos[-1]["is_success"]


# ----------------------------------------------------------------------------- reward


def test_reward_terms_match_the_documentation_on_a_hand_built_state():
    cfg = qw.QuadrotorWindConfig()
    target = np.array([1.0, 2.0, 1.0])
    s = hover_state(target + (0.3, 0.4, 0.0))
    s[5] = 1.0  # 0.5 m off, climbing at 1 m/s
    hover = np.full(4, P.hover_force)
    r, terms = qw.reward(cfg, s, target, hover, failed=False, steps_left=10)
    assert r == pytest.approx(-0.6)  # the docstring's example
    assert terms == pytest.approx({"position": -0.5, "velocity": -0.1, "effort": 0.0, "crash": 0})
    forces = hover + 0.1 * (P.force_max - P.force_min)  # u_k = 0.1 on every rotor
    r, terms = qw.reward(cfg, s, target, forces, failed=True, steps_left=10)
    assert terms["effort"] == pytest.approx(-0.1 * 0.01)
    assert terms["crash"] == pytest.approx(-4.0 * 10)
    assert r == pytest.approx(-0.5 - 0.1 - 0.001 - 40.0)


def test_env_reward_is_the_documented_function_of_its_state():
    env = qw.raw_env(task="waypoint")
    env.reset(seed=4)
    pol = FLNominalPolicy(env)
    obs = env.reset(seed=4)[0]
    for _ in range(40):
        obs, r, terminated, _, info = env.step(pol.act(obs))
        assert not terminated
        want, _ = qw.reward(env.cfg, env.state, env.target, env.rotor_forces, False, 0)
        assert r == pytest.approx(want, rel=1e-12)
        assert info["position_error"] == pytest.approx(np.linalg.norm(env.state[:3] - env.target))


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"task": "loop"}, "task"),
        ({"action_mode": "velocity"}, "action_mode"),
        ({"dt": 0.021}, "physics_dt"),
        ({"horizon": 0}, "horizon"),
        ({"max_tilt": 2.0}, "max_tilt"),
        ({"wind_speed_range": (3.0, 1.0)}, "wind_speed_range"),
        ({"gust_sigma_range": (-1.0, 1.0)}, "gust_sigma_range"),
        ({"vortex_p_range": (-2.0, 1.0)}, "vortex_p_range"),
        ({"downwash_vi_range": 3.0}, "downwash_vi_range"),
        ({"pitot_sigma": -0.1}, "pitot_sigma"),
        ({"home": (0.0, 0.0)}, "home"),
        ({"task": "ship_landing", "ship_pad": (-1.0, 0.0, 0.0)}, "ship_pad"),
        ({"max_distance": 50.0}, "max_distance"),
        ({"crash_cost": float("nan")}, "crash_cost"),
        ({"quadrotor": "pelican"}, "quadrotor"),
        ({"wind": 3.0}, "unknown"),
    ],
)
def test_bad_config_raises_naming_the_field(overrides, match):
    with pytest.raises(ValueError, match=match):
        qw.raw_env(**overrides)


def test_bad_render_mode_raises():
    with pytest.raises(ValueError, match="render_mode"):
        qw.raw_env(render_mode="ascii")


@pytest.mark.parametrize(
    "action, match",
    [
        (np.zeros(3, np.float32), "shape"),
        (np.zeros((1, 4), np.float32), "shape"),
        (np.array([0.0, np.nan, 0.0, 0.0], np.float32), "finite"),
        (np.array([0.0, 0.0, np.inf, 0.0]), "finite"),
        ("up", "action"),
    ],
)
def test_bad_action_raises_and_changes_nothing(action, match):
    env = qw.raw_env(task="hover")
    env.reset(seed=0)
    before = env.state
    with pytest.raises(ValueError, match=match):
        env.step(action)
    np.testing.assert_array_equal(env.state, before)
    assert env.time == 0.0


def test_out_of_box_actions_are_clipped():
    env_a, env_b = qw.raw_env(), qw.raw_env()
    env_a.reset(seed=0)
    env_b.reset(seed=0)
    a = env_a.step(np.array([3.0, -7.0, 0.2, 0.1]))[0]
    b = env_b.step(np.array([1.0, -1.0, 0.2, 0.1]))[0]
    np.testing.assert_array_equal(a, b)


# ----------------------------------------------------------------------------- baselines


def mean_return(cls, seeds, **config):
    env = qw.raw_env(**config)
    return float(np.mean([run_episode(env, cls(env), seed=s)[1].sum() for s in seeds]))


def test_aero_compensation_with_the_true_wind_beats_the_nominal_controller_in_strong_wind():
    strong = {"task": "hover", "wind_speed_range": (5.0, 5.0), "gust_sigma_range": (0.5, 0.5)}
    compensated = mean_return(FLTrueWindPolicy, range(3), **strong)
    nominal = mean_return(FLNominalPolicy, range(3), **strong)
    assert compensated > 2.0 * nominal  # returns are negative: less than half the cost
    assert nominal > -200.0  # the nominal controller still flies


def test_estimated_wind_controller_lands_on_the_ship_in_most_seeds():
    env = qw.raw_env(task="ship_landing")
    events = [run_episode(env, FLEstimatedWindPolicy(env), seed=s)[2][-1] for s in range(6)]
    landed = [info["is_success"] for info in events]
    assert sum(landed) >= 5, events
    assert all(info["event"] == "landed" for info, ok in zip(events, landed) if ok)


def test_attitude_pid_holds_hover_and_the_baselines_check_their_env():
    env = qw.raw_env(task="hover", action_mode="attitude")
    _, _, infos = run_episode(env, AttitudePIDPolicy(env), seed=0)
    assert infos[-1]["event"] == "none" and infos[-1]["is_success"]
    with pytest.raises(ValueError, match="action_mode"):
        FLNominalPolicy(env)
    with pytest.raises(ValueError, match="action_mode"):
        AttitudePIDPolicy(qw.raw_env())
    with pytest.raises(ValueError, match="quadrotor_wind_v0"):
        FLNominalPolicy(object())
    assert FLTrueWindPolicy.privileged
    assert not any(
        c.privileged for c in (FLNominalPolicy, FLEstimatedWindPolicy, AttitudePIDPolicy)
    )
    action = FLEstimatedWindPolicy(qw.raw_env()).act(qw.raw_env().reset(seed=0)[0])
    assert action.shape == (4,) and action.dtype == np.float32


@pytest.mark.parametrize("task", ["hover", "waypoint"])
def test_the_time_only_kernel_steps_as_the_general_one(task):
    """Rotor actions in a uniform wind with gusts take ``step_batch_time_only`` (no reference
    counts, ``rk4_time_only``, the point-dependent winds left out); ``step_batch`` on the same
    arrays gives the same bits."""
    from marl_sampling.envs.quadrotor_wind import QuadrotorWindBatch

    cfg = qw.QuadrotorWindConfig(task=task, action_mode="rotor")
    a, b = QuadrotorWindBatch(cfg, 3), QuadrotorWindBatch(cfg, 3)
    for i in range(3):
        a.reset_copy(i, seed=20 + i)
        b.reset_copy(i, seed=20 + i)
    assert not a.spatial.any() and a.gusts.shape[0] > 1
    b._threaded = True  # keeps b on its own kernel, step_batch
    b._kernel = qw.step_batch
    rng = np.random.default_rng(5)
    live = np.ones(3, bool)
    for _ in range(40):
        act = rng.uniform(-0.2, 0.2, (3, 4))
        a.advance(live, act)
        b.advance(live, act)
        for name in ("x", "obs", "reward", "event", "wind_cm", "forces", "memo", "k"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
