"""``proximity_flight_v0``: PettingZoo conformance, determinism, physics, bad input, kernels."""

import importlib

import numpy as np
import pytest

import marl_sampling
from baselines.potential_field import PotentialFieldPolicy
from marl_sampling.dynamics.quadrotor import sample_points
from marl_sampling.envs import proximity_flight as pf
from marl_sampling.estimation.source_locator import SourceLocator, SourceLocatorBank
from marl_sampling.fleet import CopyFleet
from tests.envs.test_conformance import check_parallel_module
from tests.twins import proximity_flight as obs_twin
from tests.twins import source_locator as bank_twin


def test_passes_the_pettingzoo_checkers():
    check_parallel_module(importlib.import_module("marl_sampling.envs.proximity_flight"))


def play(seed, steps=None, **config):
    """One episode under seeded random actions; every observation, reward and info."""
    env = pf.parallel_env(**config)
    obs, infos = env.reset(seed=seed)
    space = env.action_space("quad_0")
    space.seed(seed)
    log = [(obs, infos)]
    while env.agents and (steps is None or len(log) <= steps):
        out = env.step({a: space.sample() for a in env.agents})
        log.append(out)
    return log, env


def same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b)
    return a == b


def test_same_seed_same_episode_bit_for_bit():
    a, env = play(3, horizon=150)
    b, _ = play(3, horizon=150)
    assert len(a) == 151 and not env.agents  # the whole episode, to its truncation
    assert same(a, b)
    c, _ = play(4, horizon=150)
    assert not same(a, c)


def test_a_vehicle_under_an_upper_one_is_pushed_down_and_localises_it():
    env = pf.parallel_env(gust_sigma_range=(0.0, 0.0))
    env.reset(seed=0)
    upper = env.upper_positions[0]
    # put quad_0 under the upper vehicle (hubs in its rotor wakes), the others far away
    pos = env.fleet.positions
    pos[1, :2] = upper
    env.fleet.reset(pos)
    z0 = env.fleet.positions[1, 2]
    exposure, errors = [], []
    for _ in range(20):
        _, rewards, _, _, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
        exposure.append(infos["quad_0"]["exposure"])
        errors.append(infos["quad_0"]["locator_error"])
    assert min(exposure) > 5.0  # m/s of mean downwash at its hubs and centre
    assert env.fleet.positions[1, 2] < z0 - 0.3  # the uncompensated vehicle sinks
    assert errors[-1] < 0.35  # its locator has found the source (within the ring of wakes)
    assert infos["quad_1"]["exposure"] == 0.0
    assert rewards["quad_0"] < rewards["quad_1"]


def test_reaching_the_goal_terminates_and_removes_the_agent():
    _, infos = pf.parallel_env().reset(seed=1)
    dist = sorted(i["distance_to_goal"] for i in infos.values())
    env = pf.parallel_env(goal_radius=0.5 * (dist[0] + dist[1]), goal_bonus=1.0)
    env.reset(seed=1)  # the same layout: one agent starts within the radius, two do not
    _, rewards, terms, truncs, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
    done = [a for a in env.possible_agents if terms[a]]
    assert len(done) == 1 and infos[done[0]]["reached"] and rewards[done[0]] > 0.9  # the bonus
    assert not any(truncs.values())
    assert env.agents == [a for a in env.possible_agents if a not in done]
    # a finished agent's action is ignored, an unknown name is not
    _, rewards, *_ = env.step({a: np.zeros(2, np.float32) for a in env.possible_agents})
    assert set(rewards) == set(env.agents)
    with pytest.raises(ValueError, match="unknown agent"):
        env.step({"quad_9": np.zeros(2, np.float32)})


def test_a_crash_terminates_with_its_cost():
    log, env = play(0, gust_sigma_range=(25.0, 25.0), horizon=200)  # beyond the vehicles' authority
    crashed = {}
    for _obs, rewards, terms, _truncs, infos in log[1:]:
        for a, done in terms.items():
            if done and infos[a]["crashed"]:
                crashed[a] = rewards[a]
    assert crashed and all(r < -5.0 for r in crashed.values())
    assert env.fleet.crashed.any()


def test_truncation_at_the_horizon():
    log, env = play(0, horizon=5)
    assert len(log) == 6 and env.agents == []
    _, _, terms, truncs, _ = log[-1]
    assert all(truncs[a] != terms[a] for a in truncs)


@pytest.mark.parametrize(
    "action, match",
    [
        (np.zeros(3, np.float32), "shape"),
        (np.array([np.nan, 0.0], np.float32), "not finite"),
        (np.array([np.inf, 0.0], np.float32), "not finite"),
        ("fast", "shape"),
    ],
)
def test_bad_actions_raise(action, match):
    env = pf.parallel_env()
    env.reset(seed=0)
    actions = {a: np.zeros(2, np.float32) for a in env.agents}
    actions["quad_1"] = action
    with pytest.raises(ValueError, match=match):
        env.step(actions)
    with pytest.raises(ValueError, match="no action"):
        env.step({"quad_0": np.zeros(2, np.float32)})


def test_step_after_the_end_raises():
    _, env = play(0, horizon=2)
    with pytest.raises(ValueError, match="reset"):
        env.step({})


def test_an_action_norm_above_one_is_clipped():
    env = pf.parallel_env(gust_sigma_range=(0.0, 0.0))
    env.reset(seed=0)
    big = {a: np.array([30.0, 40.0], np.float32) for a in env.agents}
    for _ in range(60):
        env.step(big)
    speed = np.hypot(*env.fleet.velocities[1:, :2].T)
    assert np.all(speed < 0.5 * 1.1)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_vehicles": 0}, "n_vehicles"),
        ({"n_upper": -1}, "n_upper"),
        ({"upper_altitude": 1.0}, "upper_altitude"),
        ({"max_speed": 0.0}, "max_speed"),
        ({"dt": float("nan")}, "dt"),
        ({"crop": 12}, "crop"),
        ({"grid_n": 1}, "grid_n"),
        ({"probe_offsets": ()}, "probe_offsets"),
        ({"locator_sigma": -1.0}, "locator_sigma"),
        ({"jet_W0": -1.0}, "W0"),
        ({"compensation": "psychic"}, "compensation"),
        ({"start_x": 2.9}, "start_x"),
        ({"n_neighbours": -1}, "n_neighbours"),
        ({"exposure_cost": -1.0}, "exposure_cost"),
        ({"colour": "red"}, "unknown"),
        ({"fleet_overrides": {"physics_dt": 0.0}}, "physics_dt"),
    ],
)
def test_bad_config_raises_naming_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        pf.parallel_env(**kwargs)


def test_too_many_upper_vehicles_for_their_region_raise():
    env = pf.parallel_env(n_upper=30, upper_region=0.5)
    with pytest.raises(ValueError, match="n_upper"):
        env.reset(seed=0)


def test_observation_kernel_matches_its_twin():
    log, env = play(2, steps=80, crop=7)
    c = env.cfg
    K = c.n_upper
    obs = log[-1][0]
    want = obs_twin.observations(
        env.fleet.state[K:],
        env.goals,
        env._readings,
        env.locators.prob,
        env.locators.map(),
        *env.locators.axes,
        env.observation_layout,
        c,
        env.fleet.crashed[K:],
        env._t / c.horizon,
    )
    for a, o in obs.items():
        np.testing.assert_allclose(o, want[int(a[-1])].astype(np.float32), rtol=1e-6, atol=1e-7)
    assert obs["quad_0"].shape == env.observation_space("quad_0").shape
    assert env.state().shape == env.state_space.shape


def test_observation_neighbours_in_stable_distance_order():
    """The neighbour slots: the M nearest agents that have not crashed, ties to the lower
    index (a stable sort's order, as the twin has it), padding once the others run out."""
    cfg = pf.ProximityFlightConfig(n_vehicles=5, n_neighbours=4, grid_n=5, crop=3)
    task = pf.Task(cfg, 1)
    low = np.zeros((5, 12))
    low[:, :2] = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.5, 0.0), (-2.0, 0.0)]
    low[:, 2] = cfg.altitude
    crashed = np.array([False, False, False, True, False])
    prob = np.full((5, 25), 1.0 / 25)
    gx, gy = task.bank.axes
    maps = np.zeros((5, 2))
    out = np.empty((5, task.obs_dim), np.float32)
    pf.build_observations(
        low, np.zeros((5, 2)), np.zeros((5, 4)), prob, maps, gx, gy, cfg.crop, crashed, 4,
        1.0 / cfg.half_width, 1.0 / cfg.max_speed, cfg.altitude, 1.0 / cfg.jet_W0, 0.5,
        task._starts, out,
    )  # fmt: skip
    want = obs_twin.observations(
        low, np.zeros((5, 2)), np.zeros((5, 4)), prob, maps, gx, gy, task.observation_layout, cfg,
        crashed, 0.5,
    )  # fmt: skip
    nb = task.observation_layout["neighbours"]
    np.testing.assert_array_equal(out[:, nb], want[:, nb].astype(np.float32))
    h = cfg.half_width  # agent 0: 1 and 2 tie at 1 m (1 first), then 4; 3 crashed: padding
    np.testing.assert_array_equal(out[0, nb], np.float32([1 / h, 0, 0, 1 / h, -2 / h, 0, 0, 0,
                                                          1, 1, 1, 0]))  # fmt: skip


def test_render_rgb_array():
    env = pf.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    env.step({a: np.ones(2, np.float32) for a in env.agents})
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    env.close()


def test_the_potential_field_policy_flies_the_team_home():
    env = pf.parallel_env()
    obs, _ = env.reset(seed=2)
    policy = PotentialFieldPolicy(env)
    policy.reset(0)
    reached = {}
    while env.agents:
        obs, _, terms, _, infos = env.step(policy.act({a: obs[a] for a in env.agents}))
        reached.update({a: infos[a]["reached"] for a in terms if terms[a]})
    assert reached == {a: True for a in env.possible_agents}
    assert not env.fleet.crashed.any()


# ----------------------------------------------------------------------------- the locator bank

GRID = np.linspace(-1.0, 1.0, 11)
PROBES = ((0.25, 0.0, 0.1), (-0.25, 0.0, 0.1), (0.0, 0.25, 0.1))


def bank_steps(bank, rng, steps=15):
    pos = np.column_stack((rng.uniform(-1, 1, (bank.n, 2)), np.full(bank.n, 1.5)))
    att = rng.normal(0.0, 0.05, (bank.n, 3))
    for _ in range(steps):
        pos[:, :2] += rng.normal(0.0, 0.05, (bank.n, 2))
        probes = bank.probe_positions(pos, att)
        z = rng.normal(-0.5, 0.7, (bank.n, bank.n_probes))
        yield probes, z


def test_bank_matches_separate_source_locators():
    rng = np.random.default_rng(0)
    kw = dict(sigma=0.4, process_noise=0.05)
    bank = SourceLocatorBank(3, GRID, GRID[:9], 2.5, PROBES, **kw)
    locs = [SourceLocator(GRID, GRID[:9], 2.5, PROBES, **kw) for _ in range(3)]
    active = np.array([True, False, True])
    for probes, z in bank_steps(bank, rng):
        bank.predict(active)
        bank.update(probes, z, active)
        for b in np.flatnonzero(active):
            locs[b].predict()
            locs[b].update(probes[b], z[b])
    for b in range(3):
        want = locs[b].filter.log_posterior
        np.testing.assert_allclose(bank.log_post[b], np.ravel(want), rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(bank.posterior()[b], locs[b].posterior(), atol=1e-14)
        np.testing.assert_array_equal(bank.map()[b], locs[b].estimate("map"))
        np.testing.assert_allclose(bank.mean_std()[0][b], locs[b].estimate("mean"), atol=1e-12)
        copy = bank.locator(b)
        np.testing.assert_allclose(copy.posterior(), locs[b].posterior(), atol=1e-12)


def test_bank_kernels_match_their_numpy_twin():
    rng = np.random.default_rng(1)
    bank = SourceLocatorBank(2, GRID, GRID, 2.5, PROBES, sigma=0.3, process_noise=0.08)
    jet = bank.template.jet
    tx, ty = bank._tx, bank._ty
    want = [bank.log_post[b].reshape(11, 11).copy() for b in range(2)]
    for probes, z in bank_steps(bank, rng, steps=8):
        bank.predict()
        bank.update(probes, z)
        for b in range(2):
            want[b] = bank_twin.predict(want[b], tx, ty)
            want[b] = bank_twin.update(want[b], GRID, GRID, 2.5, jet.W0, jet.C, jet.rho, jet.mu,
                                       probes[b], z[b], 0.3)  # fmt: skip
    for b in range(2):
        np.testing.assert_allclose(bank.log_post[b], want[b].ravel(), rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(bank.prob[b].sum(), 1.0, rtol=1e-12)


@pytest.mark.parametrize("noise", [0.05, 0.45])  # a blur 3 cells wide, and one wider than the grid
def test_bank_step_is_predict_then_update_bit_for_bit(noise):
    """``SourceLocatorBank.step`` (one kernel, serial or threaded) leaves the posteriors that
    ``predict`` then ``update`` leave, bit for bit, and matches the NumPy twin; a probe at the
    source's height sees no jet (its readings change nothing but the likelihood's constant)."""
    rng = np.random.default_rng(3)
    kw = dict(sigma=0.4, process_noise=noise)
    two = SourceLocatorBank(4, GRID, GRID[:9], 2.5, PROBES, **kw)
    ones = [
        SourceLocatorBank(4, GRID, GRID[:9], 2.5, PROBES, threaded=t, **kw) for t in (False, True)
    ]
    jet = two.template.jet
    want = [two.log_post[b].reshape(11, 9).copy() for b in range(4)]
    mask = np.array([True, False, True, True])
    for k, (probes, z) in enumerate(bank_steps(two, rng, steps=8)):
        probes[3, 0, 2] = 2.5 if k % 2 else 2.7  # at and above the source
        two.predict(mask)
        two.update(probes, z, mask)
        for bank in ones:
            bank.step(probes, z, mask)
            assert bank.log_post.tobytes() == two.log_post.tobytes(), k
            assert bank.prob.tobytes() == two.prob.tobytes(), k
        for b in np.flatnonzero(mask):
            want[b] = bank_twin.predict(want[b], two._tx, two._ty)
            want[b] = bank_twin.update(want[b], GRID, GRID[:9], 2.5, jet.W0, jet.C, jet.rho,
                                       jet.mu, probes[b], z[b], 0.4)  # fmt: skip
    assert np.all(np.isfinite(two.log_post))
    for b in range(4):
        np.testing.assert_allclose(two.log_post[b], want[b].ravel(), rtol=1e-10, atol=1e-9)


def test_bank_rejects_bad_input():
    bank = SourceLocatorBank(2, GRID, GRID, 2.5, PROBES)
    with pytest.raises(ValueError, match="n"):
        SourceLocatorBank(0, GRID, GRID, 2.5)
    with pytest.raises(ValueError, match="readings"):
        bank.update(np.zeros((2, 3, 3)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="probe_positions"):
        bank.update(np.zeros((2, 3, 3)) * np.nan, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="active"):
        bank.predict(np.ones(3, bool))
    with pytest.raises(ValueError, match="b must"):
        bank.locator(2)


def test_the_render_has_a_colour_bar_axes_and_a_legend():
    env = marl_sampling.make("proximity_flight_v0", render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render().shape[2] == 3
    ax, bar = env._fig.axes
    assert "posterior" in bar.get_ylabel() and ax.get_xlabel() == "x (m)"
    labels = {t.get_text() for t in ax.get_legend().get_texts()}
    assert "agent's goal" in labels and any("upper vehicle" in t for t in labels)
    env.close()


def test_bank_rows_work_on_their_posteriors_alone():
    """``rows``: a slice of the bank (a batched env's copy) reset, predicted, updated and read
    alone gives what the whole bank gives with the other rows masked, and leaves them as they
    are."""
    rng = np.random.default_rng(2)
    whole = SourceLocatorBank(4, GRID, GRID, 2.5, PROBES, sigma=0.4, process_noise=0.05)
    part = SourceLocatorBank(4, GRID, GRID, 2.5, PROBES, sigma=0.4, process_noise=0.05)
    mask = np.array([False, False, True, True])
    for k, (probes, z) in enumerate(bank_steps(whole, rng, steps=6)):
        for bank in (whole, part):  # both banks leave the prior the same way
            bank.predict()
            bank.update(probes, z)
        whole.predict(mask)
        whole.update(probes, z, mask)
        before = part.log_post[:2].copy()
        part.predict(None, slice(2, 4))
        part.update(probes[2:], z[2:], None, slice(2, 4))
        assert part.log_post[:2].tobytes() == before.tobytes()
        assert part.log_post.tobytes() == whole.log_post.tobytes(), k
        assert part.prob.tobytes() == whole.prob.tobytes(), k
    assert part.map(slice(1, 3)).tobytes() == whole.map()[1:3].tobytes()
    pos = rng.normal(0.0, 1.0, (4, 3))
    att = rng.normal(0.0, 0.1, (4, 3))
    assert part.probe_positions(pos[1:3], att[1:3], slice(1, 3)).tobytes() == (
        whole.probe_positions(pos, att)[1:3].tobytes()
    )
    part.reset(slice(0, 1))
    assert np.allclose(part.prob[0], 1.0 / part.prob.shape[1]) and not np.allclose(
        part.prob[1], 1.0 / part.prob.shape[1]
    )
    with pytest.raises(ValueError, match="rows"):
        part.reset(slice(0, 4, 2))
    with pytest.raises(ValueError, match="rows"):
        part.map([0, 1])
    with pytest.raises(ValueError, match=r"probe_positions must have shape \(3, 3, 3\)"):
        part.update(probes[2:], z[2:], None, slice(1, 4))


def test_the_batched_kernels_match_the_fleets_own_methods():
    """``winds_batch`` and ``collision_counts`` (one call for every copy) against each copy's
    ``Fleet.wind_at`` and ``Fleet.collisions``, bit for bit; the fleets are views of the task's
    arrays, also after a caller resets one."""
    task = pf.Task(pf.ProximityFlightConfig(n_vehicles=4, n_upper=2, safety_distance=2.0), 3)
    for i in range(3):
        task.reset_copy(i, seed=i)
    rng = np.random.default_rng(0)
    for _ in range(5):
        task.step(rng.uniform(-1, 1, (3, 4, 2)))
    V = 6
    pts = rng.uniform(-2.0, 2.0, (3, 7, 3))
    owners = np.array([-1, -1, 1, 2, 3, 4, 5])
    hubs = np.empty((3 * V * 5, 3))
    sample_points(task.vehicles.reshape(-1, 12), task._qp, hubs)
    pts[:, :2] = hubs.reshape(3, V * 5, 3)[:, :2] - (0.0, 0.0, 0.4)  # in vehicle 0's wakes
    times = np.array([f.time for f in task.fleets])
    for start, kw in ((0, {}), (task._dw_start, {"downwash_only": True})):
        out = np.empty_like(pts)
        pf.winds_batch(task._codes, task._offsets, task._wparams, start, pts, owners, times, out)
        for i, fleet in enumerate(task.fleets):
            want = fleet.wind_at(pts[i], owners, **kw)
            assert out[i].tobytes() == want.tobytes(), (i, kw)
            assert np.abs(want).max() > 0.0
    counts = np.empty((3, V), np.int64)
    pf.collision_counts(task.vehicles, 2.0, counts)
    for i, fleet in enumerate(task.fleets):
        want = np.zeros(V, np.int64)
        for a, b in fleet.collisions():
            want[a] += 1
            want[b] += 1
        assert counts[i].tolist() == want.tolist()
    assert counts.any()
    fleet = task.fleets[1]
    fleet.reset(fleet.positions)  # a caller's reset: the fleet stays the task's copy 1
    views = task.stack.views(1)
    assert set(views) == {"state", *CopyFleet._BOUND}
    assert np.shares_memory(fleet.state, task.vehicles[1])
    for name, view in views.items():
        assert np.shares_memory(getattr(fleet, name), view), name


def test_make_vec_steps_the_batched_task_and_threads_give_the_same_episodes():
    from marl_sampling.envs.vector import make_vec
    from tests.recorded import trace_digest

    actions = np.random.default_rng(1).uniform(-1, 1, (12, 3, 2, 2))
    runs = []
    for threaded in (False, True):
        vec = make_vec("proximity_flight_v0", 3, threaded=threaded, n_vehicles=2, horizon=8)
        assert isinstance(vec.task, pf.Task) and vec.task.bank.n == 6
        assert vec.task.bank.threaded == threaded
        rec = [vec.reset(seed=2)[0]]
        for a in actions:
            rec.append(vec.step(a)[:4])
            rec.append(vec.state())
        runs.append(trace_digest(rec))
    assert runs[0] == runs[1]
    with pytest.raises(ValueError, match="threaded"):
        make_vec("proximity_flight_v0", 2, threaded=1)


VEC_DIGEST = """
import numpy as np
from marl_sampling.envs.vector import make_vec
from tests.recorded import trace_digest
vec = make_vec("proximity_flight_v0", 3, n_vehicles=2, horizon=12, goal_radius=5.15)
rng = np.random.default_rng(0)
rec = [vec.reset(seed=[4, 5, 6])[0]]
for _ in range(20):
    out = vec.step(rng.uniform(-1, 1, (3, 2, 2)))
    rec += [out[:4], out[4]["active"], vec.state()]
print(trace_digest(rec))
"""


def test_the_batched_episodes_are_the_same_in_another_process():
    """Three copies through an auto-reset, agents leaving at their goals: the same digest in a
    fresh process (its generators, kernels and cache)."""
    import subprocess
    import sys

    ns: dict = {}
    exec(VEC_DIGEST.replace("print(trace_digest(rec))", "out = trace_digest(rec)"), ns)
    proc = subprocess.run(
        [sys.executable, "-c", VEC_DIGEST], capture_output=True, text=True, check=True
    )
    assert proc.stdout.strip() == ns["out"]
