"""target_detection_v0: config, spaces, observations, captures, modes, determinism, bad input."""

import math

import numpy as np
import pytest

import marl_sampling
from marl_sampling.camera import footprints, observe
from marl_sampling.envs import target_detection
from marl_sampling.envs.target_detection import TargetDetectionConfig, raw_env
from marl_sampling.estimation.lrt import log_likelihood_ratio, sensitivity
from marl_sampling.wind.turbulence import DrydenGusts
from marl_sampling.wind.uniform import UniformWind

ENV = "target_detection_v0"


def test_defaults_are_those_of_fig_4_3():
    c = TargetDetectionConfig()
    assert (c.n_vehicles, c.n_targets, c.diffusivity, c.threshold) == (10, 3, 0.5, -15.0)
    assert (c.max_speed, c.p_detect, c.p_false, c.grid_n, c.dt) == (0.3, 0.95, 0.10, 50, 0.03)
    assert c.bounds == (-5.0, 5.0, -5.0, 5.0)
    env = marl_sampling.make(ENV)
    assert env.tracker.dx == pytest.approx(10 / 50)  # docs/ARCHITECTURE.md: 10/n, not 2/n
    assert env.possible_agents == [f"quad_{i}" for i in range(10)]


def test_spaces_and_layout():
    env = marl_sampling.make(ENV, n_vehicles=4, n_neighbours=5, crop=7)
    obs, infos = env.reset(seed=0)
    lay = env.observation_layout
    assert lay["neighbours"].stop == 7 * 7 + 5 + 3 * 5
    for a in env.agents:
        assert env.observation_space(a) is env.observation_space(a)
        assert env.observation_space(a).contains(obs[a])
        nb = obs[a][lay["neighbours"]]
        np.testing.assert_array_equal(nb[10:], [1, 1, 1, 0, 0])  # 3 real teammates, 2 padded
        np.testing.assert_array_equal(nb[6:10], 0.0)
    assert env.state().shape == env.state_space.shape
    assert set(infos["quad_0"]) >= {"captures", "false_declarations", "coverage", "collisions"}


def test_observation_matches_the_world():
    env = marl_sampling.make(ENV, n_vehicles=3)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(40):
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
    lay = env.observation_layout
    T = env.tracker.temperature
    xy = env.fleet.xy
    i, j = env.tracker.cell_of(xy)
    for k, a in enumerate(env.agents):
        o = obs[a]
        crop = o[lay["crop"]].reshape(11, 11)
        assert crop[5, 5] == pytest.approx(T[i[k], j[k]] / 15.0, rel=1e-5)
        if 1 <= i[k] < 49:
            assert crop[6, 5] == pytest.approx(T[i[k] + 1, j[k]] / 15.0, rel=1e-5)  # rows: +x
        np.testing.assert_allclose(o[lay["position"]], xy[k] / 5.0, rtol=1e-6)
        others = [m for m in range(3) if m != k]
        nearest = min(others, key=lambda m: np.linalg.norm(xy[m] - xy[k]))
        np.testing.assert_allclose(
            o[lay["neighbours"]][:2], (xy[nearest] - xy[k]) / 5.0, rtol=1e-5, atol=1e-7
        )
        assert o[lay["time"]][0] == pytest.approx(40 / 3000)


def test_outside_the_domain_the_crop_is_hot():
    env = marl_sampling.make(ENV, n_vehicles=1)
    env.reset(seed=0)
    env.fleet.reset([[-4.95, 0.0]])
    obs = env.task.observations()[0, 0]  # the observation the next step would return
    crop = obs[env.observation_layout["crop"]].reshape(11, 11)
    assert np.all(crop[:5] == crop.max())  # rows below x = -5 hold the map's maximum


def test_a_parked_vehicle_captures_a_static_target_and_it_is_replaced():
    env = marl_sampling.make(ENV, n_vehicles=1, n_targets=1, target_motion="static", horizon=400)
    env.reset(seed=1)
    target = env.target_positions[0]
    env.fleet.reset([target])
    total = 0.0
    for _ in range(400):
        _, r, _, _, info = env.step({"quad_0": np.zeros(2)})
        total += r["quad_0"]
        if info["quad_0"]["total_captures"]:
            break
    assert info["quad_0"]["total_captures"] == 1 and total >= 1.0
    assert np.linalg.norm(env.target_positions[0] - target) > 1e-9  # a new target appeared


def test_a_cold_spot_without_a_target_is_a_charged_false_declaration():
    env = marl_sampling.make(
        ENV,
        n_vehicles=2,
        n_targets=1,
        target_motion="static",
        false_declaration_cost=2.0,
        collision_cost=0.5,
    )
    env.reset(seed=2)
    env._targets.positions[:] = (4.5, 4.5)
    env.fleet.reset([[-3.0, -3.0], [-3.1, -3.0]])  # a colliding pair far from the spot
    env.tracker.P[20, 30] = 40.0  # T = -40 < T_0 where there is no target
    _, r, _, _, info = env.step({a: np.zeros(2) for a in env.agents})
    i = info["quad_0"]
    assert (i["captures"], i["false_declarations"], i["collisions"]) == (0, 1, 1)
    assert r["quad_0"] == pytest.approx(-2.0 - 0.5)
    assert r["quad_1"] == r["quad_0"]  # shared


def test_actions_norm_clipped_and_bad_actions_raise():
    env = marl_sampling.make(ENV, n_vehicles=2)
    env.reset(seed=0)
    before = env.fleet.xy
    env.step({"quad_0": np.array([10.0, 0.0]), "quad_1": np.array([0.0, 0.5])})
    moved = env.fleet.xy - before
    np.testing.assert_allclose(moved[0], [0.3 * 0.03, 0.0], atol=1e-12)
    np.testing.assert_allclose(moved[1], [0.0, 0.15 * 0.03], atol=1e-12)
    with pytest.raises(ValueError, match="quad_1"):
        env.step({"quad_0": np.zeros(2), "quad_1": np.array([np.nan, 0.0])})
    with pytest.raises(ValueError, match="quad_0.*shape"):
        env.step({"quad_0": np.zeros(3), "quad_1": np.zeros(2)})
    with pytest.raises(ValueError, match="no action"):
        env.step({"quad_0": np.zeros(2)})
    with pytest.raises(ValueError, match="unknown agent"):
        env.step({"quad_0": np.zeros(2), "quad_1": np.zeros(2), "quad_7": np.zeros(2)})


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"rho_target": 2.0}, "footprint"),
        ({"grid_n": 2}, "grid_n"),
        ({"p_detect": 0.1, "p_false": 0.2}, "p_false < p_detect"),
        ({"bogus": 1}, "unknown"),
        ({"crop": 4}, "odd"),
        ({"target_motion": "flying"}, "target_motion"),
        ({"threshold": 3.0}, "negative"),
        ({"obstacles": ((0, 0, -1),)}, "obstacles"),
        ({"dynamics": "plane"}, "dynamics"),
        ({"n_vehicles": 0}, "n_vehicles"),
        ({"sensor_model": "binary"}, "sensor_model.*'binary'"),
        ({"sensor_model": None}, "sensor_model"),
        ({"info_gain_sharing": "mine"}, "info_gain_sharing"),
    ],
)
def test_bad_config_is_rejected_with_the_reason(kwargs, match):
    with pytest.raises(ValueError, match=match):
        marl_sampling.make(ENV, **kwargs)


def test_own_info_gain_splits_the_team_gain_among_the_agents_and_nothing_else_changes():
    """info_gain_sharing='own': agent i's reward is the shared terms plus its own frame's gain;
    the agents' gains add up to the team's (the default, every agent the sum) on the same
    episode, and the episode itself (observations, captures) is the same."""
    cfg = {"n_vehicles": 4, "horizon": 150, "info_gain_weight": 1.0, "collision_cost": 0.0,
           "false_declaration_cost": 0.0}  # fmt: skip
    team = marl_sampling.make_vec(ENV, 3, **cfg)
    own = marl_sampling.make_vec(ENV, 3, info_gain_sharing="own", **cfg)
    o_team, _ = team.reset(seed=4)
    o_own, _ = own.reset(seed=4)
    rng = np.random.default_rng(0)
    spread = 0.0
    for _ in range(cfg["horizon"] - 1):
        a = rng.uniform(-1, 1, (3, 4, 2))
        o_team, r_team, *_, info = team.step(a)
        o_own, r_own, *_, info_own = own.step(a)
        np.testing.assert_array_equal(o_own, o_team)
        np.testing.assert_array_equal(info_own["captures"], info["captures"])
        assert np.all(r_team == r_team[:, :1])  # the team reward: the same for every agent
        captures = info["captures"][:, 0]
        np.testing.assert_allclose(
            r_own.sum(axis=1) - 3 * captures, r_team[:, 0], rtol=1e-12, atol=1e-15
        )
        assert np.all(r_own - captures[:, None] > 0)  # a gain is positive
        spread = max(spread, float(np.ptp(r_own, axis=1).max()))
    assert spread > 1e-3  # the agents' own gains differ


def run_episode(seed, steps, **cfg):
    env = marl_sampling.make(ENV, horizon=steps, **cfg)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    while env.agents:
        acts = {a: rng.uniform(-1, 1, 2) for a in env.agents}
        obs, r, _, _, info = env.step(acts)
        out.append(
            (np.stack(list(obs.values())), r["quad_0"], info["quad_0"]["coverage"], env.state())
        )
    return out


@pytest.mark.parametrize(
    "cfg",
    [
        {},
        {"target_motion": "rolling", "obstacles": ((1.0, 1.0, 0.8),)},
        {
            "dynamics": "quadrotor",
            "n_vehicles": 3,
            "wind": UniformWind(1.0, 0.3) + DrydenGusts(seed=1),
        },
    ],
)
def test_same_seed_same_episode_different_seed_different(cfg):
    a, b, c = run_episode(5, 60, **cfg), run_episode(5, 60, **cfg), run_episode(6, 60, **cfg)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1] == y[1] and x[2] == y[2]
        np.testing.assert_array_equal(x[3], y[3])
    assert any(not np.array_equal(x[0], z[0]) for x, z in zip(a, c))


def test_reset_with_the_same_seed_reproduces_the_first_episode():
    env = marl_sampling.make(ENV, horizon=30)
    first, _ = env.reset(seed=9)
    while env.agents:
        env.step({a: np.ones(2) for a in env.agents})
    again, _ = env.reset(seed=9)
    for a in first:
        np.testing.assert_array_equal(first[a], again[a])


def test_rolling_targets_stay_out_of_obstacles_and_in_the_domain():
    obstacles = ((0.0, 0.0, 1.5), (3.0, -3.0, 1.0))
    env = marl_sampling.make(
        ENV, n_targets=8, target_motion="rolling", obstacles=obstacles, horizon=1000
    )
    env.reset(seed=4)
    start = env.target_positions
    for _ in range(1000):
        env.step({a: np.zeros(2) for a in env.agents})
        p = env.target_positions
        assert np.all(np.abs(p) <= 5.0)
        for x, y, r in obstacles:
            assert np.all(np.linalg.norm(p - (x, y), axis=1) >= r - 1e-6)
    assert np.linalg.norm(env.target_positions - start, axis=1).mean() > 0.3  # they roll


def test_quadrotor_mode_flies_and_its_footprints_follow_attitude():
    env = marl_sampling.make(
        ENV,
        dynamics="quadrotor",
        n_vehicles=3,
        horizon=50,
        wind=UniformWind(2.0, 0.0) + DrydenGusts(sigma=0.5),
    )
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        obs, r, _, _, info = env.step({a: np.array([1.0, 0.0]) for a in env.agents})
        assert all(np.all(np.isfinite(o)) for o in obs.values())
    assert not info["quad_0"]["crashed"]
    assert np.all(env.fleet.velocities[:, 0] > 0.2)
    pos = np.array([[0.0, 0.0, 1.0]])
    c0, r0 = footprints(pos, math.radians(35))
    c1, _ = footprints(pos, math.radians(35), attitudes=np.array([[0.0, 0.2, 0.0]]))
    assert r0[0] == pytest.approx(math.tan(math.radians(35)))
    assert c1[0, 0] < c0[0, 0] - 0.15  # pitching nose-down (theta > 0) looks behind (-x)


def env_responses(monkeypatch, steps=1000, **cfg):
    """The responses z the env's tracker updates took over an episode of random actions, by
    kind (true reports, false alarms, footprint remainders), read from its ``update_batch``."""
    kinds = ([], [], [])
    real = target_detection.update_batch

    def spy(*args):
        det_target, n_det, z, z_off = args[10:14]  # update_batch's arguments, in its order
        N = args[6].shape[1]  # radii (B, N)
        for b in range(len(n_det)):
            k, off = int(n_det[b]), int(z_off[b])
            n_t = int((det_target[b, :k] >= 0).sum())
            for kind, lo, hi in zip(kinds, (0, n_t, k), (n_t, k, k + N)):
                kind.append(z[off + lo : off + hi].copy())
        return real(*args)

    monkeypatch.setattr(target_detection, "update_batch", spy)
    env = marl_sampling.make(
        ENV, horizon=steps, target_motion="static", n_targets=10, half_width=2.5, **cfg
    )
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    while env.agents:
        env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
    return [np.concatenate(k) for k in kinds]


def test_the_text_sensor_model_is_what_the_env_updates_with(monkeypatch):
    """``sensor_model="text"``: the env's mean (4.4) update per frame, before 1 / N, is +m^2/2
    for a true report and for a false alarm and -m^2/2 for a footprint without a report
    (tolerance 5 standard errors, 5 m / sqrt(n)), and some no-report frames raise their cells;
    the default model's false alarms and remainders are outside that band, never raising."""
    m = sensitivity(0.95, 0.10)
    half = m * m / 2
    text = env_responses(monkeypatch, sensor_model="text")
    default = env_responses(monkeypatch)
    for z, want in zip(text, (half, half, -half)):
        assert len(z) >= 300  # enough frames of each kind for the tolerance to mean something
        assert log_likelihood_ratio(z, m).mean() == pytest.approx(want, abs=5 * m / len(z) ** 0.5)
    for z, want in zip(default[1:], (half, -half)):
        assert abs(log_likelihood_ratio(z, m).mean() - want) > 5 * m / len(z) ** 0.5
    assert 0.04 < (text[2] > m / 2).mean() < 0.11  # 1 - Phi(m / 2) = 0.072
    assert not np.any(default[2] > m / 2)


def test_camera_statistics():
    rng = np.random.default_rng(0)
    centres = np.zeros((2000, 2))
    radii = np.full(2000, 0.7)
    targets = np.array([[0.1, 0.1], [3.0, 3.0]])
    frame = observe(centres, radii, targets, 0.95, 0.1, 0.05, rng)
    true = frame.det_target[frame.is_true]
    assert np.all(true == 0)  # the far target is never seen
    assert (true == 0).mean() * 0 + len(true) / 2000 == pytest.approx(0.95, abs=0.02)
    fa = frame.det_xy[~frame.is_true]
    assert len(fa) / 2000 == pytest.approx(0.1, abs=0.02)
    assert np.all(np.linalg.norm(fa, axis=1) <= 0.7)


def test_rgb_render_draws_the_state():
    env = raw_env(render_mode="rgb_array", n_vehicles=2)
    env.reset(seed=0)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.std() > 10  # not a blank frame
    env.close()


def test_the_render_explains_itself():
    """A colour bar naming T and T_0, a legend, a footprint circle of the footprint radius per
    vehicle, axes in metres, and in quadrotor mode in wind a quiver of the wind."""
    from matplotlib.patches import Circle
    from matplotlib.quiver import Quiver

    for cfg, wind in (
        ({}, False),
        ({"dynamics": "quadrotor", "wind": {"uniform": {"speed": 3.0}}}, True),
    ):
        env = marl_sampling.make(ENV, n_vehicles=3, render_mode="rgb_array", **cfg)
        env.reset(seed=0)
        frame = env.render()
        assert frame.ndim == 3 and frame.shape[2] == 3
        ax, bar = env._fig.axes
        assert "T_0 = -15" in bar.get_ylabel()
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert {"vehicle", "camera footprint", "target (hidden)"} <= set(labels)
        assert ("wind at flight altitude" in labels) == wind
        assert any(isinstance(c, Quiver) for c in ax.get_children()) == wind
        rings = [p for p in ax.patches if isinstance(p, Circle) and not p.get_fill()]
        assert len(rings) == 3
        assert rings[0].get_radius() == pytest.approx(env.cfg.footprint_radius, rel=0.05)
        assert ax.get_xlabel() == "x (m)"
        env.close()
