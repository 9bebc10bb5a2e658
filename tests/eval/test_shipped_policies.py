"""Every shipped policy (``policies/*/``) loads as ``eval.leaderboard.run`` loads it
(``policy:DIR``, NumPy only) on its env's ``dissertation`` scenario and acts there: actions of the
action space's shape, finite, inside the Box, a function of the observation (the same observations
give the same actions; different ones, different actions), for a few steps of a real episode. No
scores: those are the leaderboard's (README) and the training docs' (docs/training-*.md)."""

import pathlib

import numpy as np
import pytest

import marl_sampling
from eval.leaderboard.policies import PolicyLoadError, make_policy, read_manifest
from marl_sampling import registry

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHIPPED = sorted(p.parent.name for p in (ROOT / "policies").glob("*/manifest.json"))
STEPS = 5


def family_scenario(env_id: str):
    """The first ``dissertation`` scenario of ``env_id``'s family: the suites run an env's newest
    version, and a policy of an older one (``gp_coverage_v0``) acts on its own version with
    that scenario's config."""
    from eval.leaderboard.suites import load_suite

    family = registry.spec(env_id).family
    return next(sc for sc in load_suite("dissertation") if registry.spec(sc.env).family == family)


def test_the_policies_of_issue_16_are_shipped():
    assert {"td_ippo_bc", "pf_bc", "pf_oracle_bc", "gp_mappo"} <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_policy_loads_and_acts_on_its_scenario(name):
    path = ROOT / "policies" / name
    manifest = read_manifest(path)
    scenario = family_scenario(manifest.env_id)
    env = marl_sampling.make(manifest.env_id, **scenario.config)
    policy = make_policy(f"policy:{path}", env)
    obs, _ = env.reset(seed=int(scenario.seeds[0]))
    policy.reset(int(scenario.seeds[0]))
    space = env.action_space(env.possible_agents[0])
    for _ in range(STEPS):
        if not env.agents:
            break
        actions = policy.act(obs)
        assert set(actions) == set(obs)
        for a in actions.values():
            a = np.asarray(a)
            assert a.shape == space.shape
            assert np.all(np.isfinite(a))
            assert np.all(a >= space.low - 1e-6) and np.all(a <= space.high + 1e-6)
        again = policy.act(obs)
        for agent in actions:
            np.testing.assert_array_equal(actions[agent], again[agent])
        obs, *_ = env.step(actions)
    # the actions depend on the observation: two different agents' views give different ones
    views = list(obs.values())
    assert len(views) >= 2
    acts = list(policy.act(obs).values())
    assert not np.allclose(views[0], views[1])
    assert not np.allclose(acts[0], acts[1])


def test_a_policy_of_another_env_version_is_refused():
    """``eval.leaderboard.run`` loads through ``make_policy``: a manifest's ``env_id`` must be the
    scenario's env, so the policies of ``gp_coverage_v0`` are refused on the suites' v1
    scenarios (their observations are laid out differently), and a v1 policy on v0."""
    by_env = {}
    for name in SHIPPED:
        by_env.setdefault(read_manifest(ROOT / "policies" / name).env_id, []).append(name)
    for old, new in (("gp_coverage_v0", "gp_coverage_v1"), ("gp_coverage_v1", "gp_coverage_v0")):
        env = marl_sampling.make(new, n_vehicles=2, grid_n=6, horizon=4)
        for name in by_env[old]:
            with pytest.raises(PolicyLoadError, match=f"trained on '{old}', not '{new}'"):
                make_policy(f"policy:{ROOT / 'policies' / name}", env)
