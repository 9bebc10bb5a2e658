"""The reference policies of ``baselines/simple.py``: ``random`` and ``lawnmower``."""

import numpy as np
import pytest

import baselines
import marl_sampling


def _track(env, policy, steps, seed=0):
    """Positions (steps, n, 2) in the env's units and the policy's waypoint index per step."""
    obs, _ = env.reset(seed=seed)
    policy.reset(seed)
    sl = env.observation_layout["position"]
    h = env.cfg.half_width
    xy, nxt = [], []
    for _ in range(steps):
        obs, *_ = env.step(policy.act(obs))
        xy.append([obs[a][sl] * h for a in env.possible_agents])
        nxt.append([policy._next[a] for a in env.possible_agents])
    return np.array(xy), np.array(nxt)


def test_lawnmower_sweeps_its_lane_when_a_step_is_longer_than_the_tolerance():
    """gp_coverage_v0: one step at full speed is 0.75 km, the tolerance 0.05 km; every vehicle
    lands on its lane ends in turn and sweeps the whole lane, back and forth."""
    env = marl_sampling.make("gp_coverage_v0", n_vehicles=3, horizon=48)
    policy = baselines.make("lawnmower", env)
    assert env.cfg.max_speed * env.cfg.dt > 10 * policy.tolerance
    xy, nxt = _track(env, policy, env.cfg.horizon)
    for i, agent in enumerate(env.possible_agents):
        route = policy._routes[agent]
        switches = np.count_nonzero(np.diff(nxt[:, i]))
        assert switches >= 3, (agent, switches)  # it does not hover about its first lane end
        ends = route[nxt[:, i]]
        reached = np.linalg.norm(xy[:, i] - ends, axis=1) < policy.tolerance
        assert reached.any()
        lo, hi = route[:, 1].min(), route[:, 1].max()
        assert xy[:, i, 1].min() <= lo + policy.tolerance
        assert xy[:, i, 1].max() >= hi - policy.tolerance


def test_lawnmower_strips_split_the_domain():
    env = marl_sampling.make("target_detection_v0", n_vehicles=4)
    policy = baselines.make("lawnmower", env)
    h = env.cfg.half_width
    xs = [policy._routes[a][:, 0] for a in env.possible_agents]
    for i, x in enumerate(xs):  # vehicle i's lanes lie in the i-th vertical strip
        assert (x > -h + i * h / 2).all() and (x < -h + (i + 1) * h / 2).all()
    assert all(np.all(np.abs(policy._routes[a]) <= h) for a in env.possible_agents)


def test_lawnmower_rejects_a_non_positive_tolerance():
    env = marl_sampling.make("gp_coverage_v0", n_vehicles=2)
    with pytest.raises(ValueError, match="tolerance"):
        baselines.make("lawnmower", env, tolerance=0.0)


def test_random_is_seeded_and_inside_the_action_box():
    env = marl_sampling.make("target_detection_v0", n_vehicles=3)
    obs, _ = env.reset(seed=0)
    a, b = baselines.make("random", env), baselines.make("random", env)
    a.reset(5)
    b.reset(5)
    for _ in range(3):
        act_a, act_b = a.act(obs), b.act(obs)
        for agent in env.agents:
            np.testing.assert_array_equal(act_a[agent], act_b[agent])
            assert env.action_space(agent).contains(act_a[agent])
