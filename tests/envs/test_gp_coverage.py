"""gp_coverage_v0 and gp_coverage_v1: the coverage env of chapter 5 (one implementation; v1's
agent names and default teammates are tested at the end)."""

import numpy as np
import pytest

import marl_sampling
from marl_sampling import registry
from marl_sampling.envs.gp_coverage import GPCoverageConfig, GPCoverageConfigV1, raw_env
from marl_sampling.estimation.gp import mapping_error
from marl_sampling.fields.covariance import covariance_scales
from marl_sampling.fields.scales import ConstantScales, DipScales

ENV = "gp_coverage_v0"


def test_defaults_follow_fig_5_7():
    c = GPCoverageConfig()
    assert c.n_vehicles == 5 and c.duration == 24.0 and c.horizon == 96
    assert isinstance(c.scales, DipScales)
    sx, sy, tau = c.scales(np.array([[0.0, 0.0, 12.0], [5.0, 5.0, 0.0]]))
    assert sx[0] < sx[1] and tau[0] < tau[1]  # the dip at (0, 0) km and t = 12 h


def test_observation_layout_and_reward_is_minus_the_mean_error():
    env = marl_sampling.make(ENV, n_vehicles=3)
    obs, _ = env.reset(seed=0)
    lay = env.observation_layout
    for a in env.agents:
        assert env.observation_space(a).contains(obs[a])
        crop = obs[a][lay["crop"]]
        assert set(np.unique(crop)) <= {0.0, 1.0}  # nothing measured yet; 0 outside the domain
        assert crop[len(crop) // 2] == 1.0
    acts = {a: np.array([1.0, 0.0]) for a in env.agents}
    obs, r, _, _, info = env.step(acts)
    err = env.error_map
    assert r["veh_0"] == pytest.approx(-err.mean())
    assert info["veh_0"]["mean_error"] == pytest.approx(err.mean())
    xy = env.positions_km
    i, j = np.clip(np.floor((xy + 5.0) / env.dx).astype(int), 0, 19).T
    k = env.cfg.crop // 2
    for m, a in enumerate(env.agents):
        crop = obs[a][lay["crop"]].reshape(7, 7)
        assert crop[k, k] == pytest.approx(err[i[m], j[m]], rel=1e-6)
        assert crop[k, k] < 0.5  # measured just now, close by
        np.testing.assert_allclose(obs[a][lay["position"]], xy[m] / 5.0, rtol=1e-6)
    assert env.state().shape == env.state_space.shape


def _nearest_teammates_plain(xy, i, K, half_width):
    """The K-nearest layout built the plain way: sort the others by distance (then index)."""
    others = sorted((float(np.hypot(*(xy[j] - xy[i]))), j) for j in range(len(xy)) if j != i)
    pairs, masks = [], []
    for q in range(K):
        if q < len(others):
            j = others[q][1]
            pairs += list((xy[j] - xy[i]) / half_width)
            masks.append(1.0)
        else:
            pairs += [0.0, 0.0]
            masks.append(0.0)
    return np.array(pairs + masks)


@pytest.mark.parametrize("n, K", [(6, 3), (3, 4), (8, 7), (2, 0)])
def test_n_teammates_gives_the_k_nearest_with_a_mask(n, K):
    env = marl_sampling.make(ENV, n_vehicles=n, n_teammates=K, horizon=8, grid_n=8, crop=3)
    plain = marl_sampling.make(ENV, n_vehicles=n, horizon=8, grid_n=8, crop=3)
    lay, lay0 = env.observation_layout, plain.observation_layout
    assert lay["teammates"].stop - lay["teammates"].start == 3 * K
    assert env.observation_space("veh_0").shape == (9 + 2 + 3 * K + 5,)
    obs, _ = env.reset(seed=3)
    obs0, _ = plain.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(4):
        xy = env.positions_km
        for i, a in enumerate(env.agents):
            want = _nearest_teammates_plain(xy, i, K, env.cfg.half_width)
            np.testing.assert_allclose(obs[a][lay["teammates"]], want, rtol=1e-6, atol=1e-7)
            for part in ("crop", "position", "local", "time"):  # the rest is the default's
                np.testing.assert_array_equal(obs[a][lay[part]], obs0[a][lay0[part]])
        acts = {a: rng.uniform(-1, 1, 2) for a in env.agents}
        obs, *_ = env.step(acts)
        obs0, *_ = plain.step(acts)


def test_n_teammates_keeps_the_observation_size_over_team_sizes():
    sizes = {marl_sampling.make(ENV, n_vehicles=n, n_teammates=3).observation_space("veh_0").shape
             for n in (2, 4, 9, 17)}  # fmt: skip
    assert sizes == {(49 + 2 + 9 + 5,)}
    assert marl_sampling.make(ENV, n_vehicles=4).observation_layout["teammates"] == slice(51, 57)
    with pytest.raises(ValueError, match="n_teammates"):
        marl_sampling.make(ENV, n_vehicles=4, n_teammates=17)
    with pytest.raises(ValueError, match="n_teammates"):
        marl_sampling.make(ENV, n_teammates=-1)


def test_duration_is_derived_from_horizon_and_not_a_keyword():
    env = marl_sampling.make(ENV, horizon=12, dt=0.5)
    assert env.cfg.duration == 6.0
    with pytest.raises(ValueError, match="duration"):
        marl_sampling.make(ENV, duration=6.0, dt=0.5)
    assert "n_teammates = None" in GPCoverageConfig.__doc__  # every field's own text in help()
    assert "duration ->" not in GPCoverageConfig.__doc__


def test_the_map_agrees_with_the_direct_formula_through_an_episode():
    env = marl_sampling.make(ENV, n_vehicles=2, horizon=24)
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    measured, steps = [], 0
    grid = env.grid_xy_km
    while env.agents:
        _, _, _, _, info = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        steps += 1
        measured.append(np.column_stack([env.positions_km, np.full(2, steps * env.cfg.dt)]))
        if steps % 6 == 0:
            q = np.column_stack([grid, np.full(len(grid), steps * env.cfg.dt)])
            pts = env._map.points
            direct = mapping_error(q, pts, env.cfg.scales, env.cfg.noise_variance)
            np.testing.assert_allclose(env.error_map.ravel(), direct, atol=1e-8)
    assert "space_time_mean_error" in info["veh_0"]
    assert 0.0 < info["veh_0"]["space_time_mean_error"] < info["veh_0"]["space_time_max_error"]
    assert info["veh_0"]["space_time_max_error"] <= 1.0


def test_the_one_over_e_reading_maps_with_its_covariance_and_keeps_the_observation():
    """``covariance="one_over_e"``: the map is (2.7) with section 2.2's 1/e covariance
    (``covariance_scales``), higher than the printed reading's for the same flight; the
    observation's scales are the field's own."""
    errors = {}
    for form in ("printed", "one_over_e"):
        env = marl_sampling.make(ENV, n_vehicles=2, horizon=12, covariance=form)
        obs, _ = env.reset(seed=2)
        rng = np.random.default_rng(2)
        while env.agents:
            obs, _, _, _, info = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        t = env.cfg.horizon * env.cfg.dt
        q = np.column_stack([env.grid_xy_km, np.full(len(env.grid_xy_km), t)])
        scales = covariance_scales(env.cfg.scales, form)
        direct = mapping_error(q, env._map.points, scales, env.cfg.noise_variance)
        np.testing.assert_allclose(env.error_map.ravel(), direct, atol=1e-8)
        errors[form] = (env.error_map.mean(), info["veh_0"]["space_time_mean_error"], obs)
    assert errors["one_over_e"][0] > errors["printed"][0] + 0.05
    assert errors["one_over_e"][1] > errors["printed"][1] + 0.05
    lay = env.observation_layout
    for agent, o in errors["printed"][2].items():
        other = errors["one_over_e"][2][agent]
        for part in ("position", "teammates", "local", "time"):
            np.testing.assert_array_equal(o[lay[part]], other[lay[part]])


def test_more_vehicles_map_better():
    def final(n):
        env = marl_sampling.make(ENV, n_vehicles=n, horizon=32)
        env.reset(seed=3)
        rng = np.random.default_rng(3)
        while env.agents:
            _, _, _, _, info = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        return info["veh_0"]["space_time_mean_error"]

    assert final(8) < final(2)


def test_unknown_scales_observe_measured_values():
    env = marl_sampling.make(
        ENV, n_vehicles=2, scales_known=False, scales=ConstantScales(1.5, 1.5, 4.0)
    )
    obs, _ = env.reset(seed=0)
    lay = env.observation_layout
    values = []
    for _ in range(30):
        obs, *_ = env.step({a: np.array([0.3, 0.2]) for a in env.agents})
        values.append(obs["veh_0"][lay["local"]][0])
    assert np.std(values) > 0.05  # a field, not scales
    assert np.all(np.abs(values) < 6)


def test_scales_spec_from_a_suite():
    env = marl_sampling.make(ENV, scales={"constant": {"sigma_x": 1.0, "sigma_y": 1.0, "tau": 3.0}})
    assert env.cfg.scales == ConstantScales(1.0, 1.0, 3.0)
    with pytest.raises(ValueError, match="unknown scales kind"):
        marl_sampling.make(ENV, scales={"wobbly": {}})


def run(seed, **cfg):
    env = marl_sampling.make(ENV, horizon=12, **cfg)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    while env.agents:
        obs, r, _, _, _ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        out.append((np.stack(list(obs.values())), r["veh_0"], env.state()))
    return out


@pytest.mark.parametrize("cfg", [{}, {"scales_known": False}, {"dynamics": "quadrotor"}])
def test_same_seed_same_episode(cfg):
    a, b, c = run(4, **cfg), run(4, **cfg), run(5, **cfg)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1] == y[1]
        np.testing.assert_array_equal(x[2], y[2])
    assert any(not np.array_equal(x[0], z[0]) for x, z in zip(a, c))


def test_quadrotor_mode_follows_the_commands_in_the_scaled_arena():
    env = marl_sampling.make(ENV, n_vehicles=2, dynamics="quadrotor", horizon=8)
    env.reset(seed=0)
    start = env.positions_km
    for _ in range(4):
        env.step({a: np.array([1.0, 0.0]) for a in env.agents})
    moved = env.positions_km - start
    # 1 h at 3 km/h, less the controller's start-up lag and the wall
    assert np.all(moved[:, 0] > 1.5) or np.any(env.positions_km[:, 0] >= 4.99)
    assert not env.fleet.crashed.any()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"noise_variance": 0.0}, "noise_variance"),
        ({"crop": 4}, "odd"),
        ({"grid_n": 2}, "grid_n"),
        ({"horizon": 0}, "horizon"),
        ({"correlation_threshold": 1.5}, "correlation_threshold"),
        ({"max_speed": -1.0}, "max_speed"),
        ({"nonsense": 1}, "unknown"),
        ({"scales": ConstantScales(1, 1, 1), "dynamics": "boat"}, "dynamics"),
        ({"covariance": "half"}, "covariance must be one of"),
    ],
)
def test_bad_config_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        marl_sampling.make(ENV, **kwargs)


def test_bad_actions_raise_naming_the_agent():
    env = marl_sampling.make(ENV, n_vehicles=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="veh_1"):
        env.step({"veh_0": np.zeros(2), "veh_1": np.array([np.inf, 0])})
    with pytest.raises(ValueError, match="shape"):
        env.step({"veh_0": np.zeros(2), "veh_1": np.zeros(5)})


def test_rgb_render():
    env = raw_env(render_mode="rgb_array", n_vehicles=2)
    env.reset(seed=0)
    env.step({a: np.ones(2) for a in env.agents})
    img = env.render()
    assert img.dtype == np.uint8 and img.shape[2] == 3 and img.std() > 5


def test_the_render_has_a_colour_bar_axes_and_a_legend():
    env = marl_sampling.make("gp_coverage_v0", render_mode="rgb_array", grid_n=12)
    env.reset(seed=0)
    assert env.render().shape[2] == 3
    ax, bar = env._fig.axes
    assert "mapping error" in bar.get_ylabel() and ax.get_xlabel() == "x (km)"
    assert {"vehicle", "recent track"} <= {t.get_text() for t in ax.get_legend().get_texts()}
    env.close()


# ---------------------------------------------------------------------------------------------
# gp_coverage_v1 (issue 20): agents quad_i, the K = 3 nearest teammates by default

V1 = "gp_coverage_v1"


@pytest.mark.parametrize("n", [2, 7])
def test_v1_names_its_agents_quad_and_keeps_its_size_over_n(n):
    env = marl_sampling.make(V1, n_vehicles=n, horizon=6, grid_n=8)
    assert env.possible_agents == [f"quad_{i}" for i in range(n)]
    assert env.metadata["name"] == V1 and env.cfg.n_teammates == 3
    lay = env.observation_layout
    assert lay["teammates"] == slice(49 + 2, 49 + 2 + 9)  # 3 K, K = 3, whatever N
    assert env.observation_space("quad_0").shape == (49 + 2 + 9 + 3 + 2,)
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(4)
    for _ in range(3):
        xy = env.positions_km
        for i, a in enumerate(env.agents):  # the NumPy construction, the masks 0 past N - 1
            want = _nearest_teammates_plain(xy, i, 3, env.cfg.half_width)
            np.testing.assert_allclose(obs[a][lay["teammates"]], want, rtol=1e-6, atol=1e-7)
            assert obs[a][lay["teammates"]][6:].sum() == min(n - 1, 3)
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})


def test_v1_is_v0_with_k_nearest_and_other_names():
    """One implementation: v1's episode is v0's with ``n_teammates=3`` under other agent names,
    bit for bit (observations, rewards, infos, state)."""
    cfg = {"n_vehicles": 4, "horizon": 10, "grid_n": 10}
    v1 = marl_sampling.make(V1, **cfg)
    v0 = marl_sampling.make(ENV, **cfg, n_teammates=3)
    o1, i1 = v1.reset(seed=2)
    o0, i0 = v0.reset(seed=2)
    rename = dict(zip(v0.possible_agents, v1.possible_agents))
    rng = np.random.default_rng(2)
    while v1.agents:
        assert {rename[a]: o for a, o in o0.items()}.keys() == o1.keys()
        for a0, a1 in rename.items():
            np.testing.assert_array_equal(o0[a0], o1[a1])
            assert i0[a0] == i1[a1]
        np.testing.assert_array_equal(v0.state(), v1.state())
        acts = rng.uniform(-1, 1, (4, 2))
        o1, r1, _, t1, i1 = v1.step({a: acts[k] for k, a in enumerate(v1.agents)})
        o0, r0, _, t0, i0 = v0.step({a: acts[k] for k, a in enumerate(v0.agents)})
        assert [r0[a] for a in rename] == [r1[a] for a in rename.values()]
    assert not v0.agents


def test_v1_and_v0_are_registered_with_one_record_family():
    s0, s1 = registry.spec(ENV), registry.spec(V1)
    assert s1.previous == ENV and s0.previous is None
    assert s0.family == s1.family == "gp_coverage" and (s0.version, s1.version) == (0, 1)
    assert (s1.metrics, s1.primary, s1.curves, s1.short) == (
        s0.metrics,
        s0.primary,
        s0.curves,
        s0.short,
    )
    assert registry.versions("gp_coverage") == [ENV, V1]
    assert V1 in registry.current_envs() and ENV not in registry.current_envs()
    assert registry.lineage(V1) == [V1, ENV]
    assert s1.config_class() is GPCoverageConfigV1 and s0.config_class() is GPCoverageConfig
    assert GPCoverageConfig().n_teammates is None  # v0's default is unchanged
    assert "n_teammates = 3" in GPCoverageConfigV1.__doc__
    # the state space is what state() builds: the error map, then the positions
    env = marl_sampling.make(V1, n_vehicles=3, grid_n=6, horizon=4)
    env.reset(seed=0)
    env.step({a: np.array([0.5, -0.5]) for a in env.agents})
    state = env.state()
    assert state.shape == env.state_space.shape == (36 + 6,)
    np.testing.assert_array_equal(state[:36], env.error_map.ravel().astype(np.float32))
    np.testing.assert_array_equal(state[36:], (env.positions_km / 5.0).ravel().astype(np.float32))
    cells = env.grid_xy_km
    assert cells[1, 1] > cells[0, 1] and cells[6, 0] > cells[0, 0]  # (i, j) at i n + j, i along x


def test_a_later_version_inherits_what_is_keyed_by_its_previous_one():
    import baselines
    from eval.metrics import FUNCTIONS

    assert registry.inherited(FUNCTIONS, V1) == ENV
    assert registry.inherited({"pitch_stand_v0": 1}, V1) is None
    assert (
        set(baselines.supporting(V1))
        == set(baselines.supporting(ENV))
        >= {
            "lawnmower",
            "stc_splay",
            "stc_splay_uniform",
            "explore_exploit",
            "random",
        }
    )
    assert registry.per_version({ENV: 1, "nope_v0": 2}) == {ENV: 1, V1: 1}
    with pytest.raises(ValueError, match="lower version"):
        registry.register("gp_coverage_v1", "x", previous="gp_coverage_v1")
    with pytest.raises(ValueError, match="lower version"):
        registry.register("other_v1", "x", previous=ENV)


@pytest.mark.parametrize(
    "name, cfg",
    [
        ("lawnmower", {}),
        ("stc_splay", {}),
        ("stc_splay_uniform", {}),
        ("explore_exploit", {"scales_known": False}),
    ],
)
def test_the_analytic_baselines_fly_v1_as_they_fly_v0(name, cfg):
    """The analytic baselines read the position, local and time parts (not the teammates), by
    the layout's names: on v1 they give v0's actions, and so its episode, step for step."""
    import baselines

    cfg = {"n_vehicles": 4, "horizon": 12, "grid_n": 10, **cfg}
    envs = [marl_sampling.make(e, **cfg) for e in (ENV, V1)]
    pols = [baselines.make(name, e) for e in envs]
    obs = []
    for env, pol in zip(envs, pols):
        obs.append(env.reset(seed=5)[0])
        pol.reset(5)
    while envs[0].agents:
        acts = [pol.act(o) for pol, o in zip(pols, obs)]
        np.testing.assert_array_equal(np.array(list(acts[0].values())),
                                      np.array(list(acts[1].values())))  # fmt: skip
        steps = [env.step(a) for env, a in zip(envs, acts)]
        obs = [s[0] for s in steps]
        assert list(steps[0][1].values()) == list(steps[1][1].values())  # the rewards
    assert not envs[1].agents
