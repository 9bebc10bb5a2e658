"""The downwash-avoiding potential field (3.53)-(3.57) of ``baselines.potential_field``."""

import math

import numpy as np
import pytest

from baselines.potential_field import (
    PotentialFieldPolicy,
    expected_downwash,
    potential_cost,
    potential_field_velocity,
    teammate_gradient,
)
from marl_sampling.envs import proximity_flight as pf
from marl_sampling.estimation.source_locator import SourceLocator
from marl_sampling.wind.downwash import JetDownwash

GRID = np.linspace(-2.0, 2.0, 41)
Z_S, Z_V = 2.5, 1.5


def located(source=(0.0, 0.0)):
    """A locator whose posterior sits on one grid point."""
    loc = SourceLocator(GRID, GRID, Z_S, process_noise=0.0)
    prior = np.full(loc.filter.shape, -np.inf)
    prior[np.argmin(abs(GRID - source[0])), np.argmin(abs(GRID - source[1]))] = 0.0
    loc.reset(prior)
    return loc


def test_the_downwash_term_is_the_expected_jet():
    loc = located((0.4, -0.2))
    pts = np.array([[0.5, 0.0, Z_V], [0.4, -0.2, Z_V], [3.0, 3.0, Z_V]])
    jet = JetDownwash(source=(0.4, -0.2, Z_S))
    np.testing.assert_allclose(expected_downwash(pts, loc), -jet.velocity(pts)[:, 2], rtol=1e-12)
    flat = SourceLocator(GRID, GRID, Z_S)
    assert np.ptp(expected_downwash([[0.0, 0.0, Z_V], [0.1, 0.1, Z_V]], flat)) < 1e-4


def test_far_from_any_downwash_it_heads_for_the_goal_at_v_max():
    loc = located((-1.5, -1.5))
    u = potential_field_velocity((1.0, 1.0), (1.0, 2.5), loc, Z_V, v_max=0.5)
    np.testing.assert_allclose(u, (0.0, 0.5 * 1.5 / math.hypot(1.5, 0.1)), atol=1e-6)
    near = potential_field_velocity((1.0, 1.0), (1.0, 1.02), loc, Z_V, v_max=0.5)
    assert 0.0 < near[1] < 0.15 and abs(near[0]) < 1e-9  # eps smooths the goal: no chattering
    still = potential_field_velocity((1.0, 1.0), (1.0, 1.0), loc, Z_V, v_max=0.5)
    np.testing.assert_allclose(still, 0.0, atol=1e-9)


def test_the_gradient_is_the_analytic_one():
    """d/dx of k_w |w| for the Gaussian jet (3.49) plus k_J d/dx of the smoothed distance."""
    loc = located((0.0, 0.0))
    jet = loc.jet_estimate()
    x, y, goal, k_w, k_J, eps = 0.35, 0.2, np.array([2.0, 0.0]), 1.5, 1.0, 0.1
    ell2 = 4.0 * (Z_S - Z_V) * jet.nu_eff / jet.W0
    w = jet.C / (Z_S - Z_V) * jet.W0 * math.exp(-(x * x + y * y) / ell2)
    d = np.array([x, y]) - goal
    grad = -2.0 * k_w * w * np.array([x, y]) / ell2 + k_J * d / math.sqrt(d @ d + eps * eps)
    K = 0.2
    u = potential_field_velocity((x, y), goal, loc, Z_V, k_w=k_w, k_J=k_J, eps=eps, gain=K,
                                 v_max=10.0, delta=1e-4)  # fmt: skip
    np.testing.assert_allclose(u, -K * grad, rtol=1e-6)
    J = potential_cost([[x, y]], goal, loc, Z_V, k_w=k_w, k_J=k_J, eps=eps)
    np.testing.assert_allclose(J, k_w * w + k_J * math.sqrt(d @ d + eps * eps), rtol=1e-12)


def test_a_localised_source_repels_and_the_speed_saturates():
    loc = located((0.0, 0.0))
    u = potential_field_velocity((0.3, 0.05), (2.0, 0.0), loc, Z_V, v_max=0.5)
    assert u[1] > 0.0  # pushed to the side it is on
    assert np.hypot(*u) == pytest.approx(0.5)
    extra = potential_field_velocity((1.5, 1.5), (2.0, 1.5), loc, Z_V, extra_gradient=(0.0, -5.0))
    assert extra[1] > 0.4


def test_teammate_gradient():
    g = teammate_gradient([[0.5, 0.0], [0.0, 3.0], [0.0, -0.2]], 2.0, 1.0, [True, True, False])
    np.testing.assert_allclose(g, (2.0 * 2.0 * 0.5, 0.0))  # only the first counts
    assert np.all(teammate_gradient(np.zeros((0, 2)), 2.0, 1.0) == 0.0)


def test_the_policy_from_observations_matches_the_full_posterior():
    """With the posterior's mass inside the crop, the observation-only planner is the planner."""
    env = pf.parallel_env(crop=13)
    obs, _ = env.reset(seed=0)
    bank = env.locators
    upper = env.upper_positions[0]
    # quad_0 next to the upper vehicle; its posterior concentrated next to it
    pos = env.fleet.positions
    pos[1, :2] = upper + (0.45, 0.1)
    env.fleet.reset(pos)
    gx, gy = bank.axes
    lp = -((gx[:, None] - upper[0]) ** 2 + (gy[None, :] - upper[1]) ** 2) / 0.02
    bank.log_post[0] = (lp - np.log(np.exp(lp).sum())).ravel()
    bank.prob[0] = np.exp(bank.log_post[0])
    obs = env._observations(env.agents)
    policy = PotentialFieldPolicy(env, k_n=0.0)
    got = policy.velocity(obs["quad_0"])
    want = potential_field_velocity(
        env.fleet.positions[1, :2], env.goals[0], bank.locator(0), env.cfg.altitude,
        v_max=env.cfg.max_speed,
    )  # fmt: skip
    np.testing.assert_allclose(got, want, atol=2e-3)  # float32 observations, crop tails
    assert np.hypot(*got) > 0.0
    acts = policy.act(obs)
    assert set(acts) == set(obs) and all(np.abs(a).max() <= 1.0 + 1e-6 for a in acts.values())


def test_jet_mu_scale_widens_the_planners_jet_and_defaults_to_the_published_planner():
    """``jet_mu_scale`` multiplies the planner's jet viscosity: its half width grows by the
    square root ((3.49), ``JetDownwash.half_width``); 1 gives the published planner's actions
    bit for bit; a wider avoided wake pushes harder at the same place next to a localised
    source; a non-positive scale is refused."""
    env = pf.parallel_env()
    obs, _ = env.reset(seed=2)
    default = PotentialFieldPolicy(env)
    one = PotentialFieldPolicy(env, jet_mu_scale=1.0)
    wide = PotentialFieldPolicy(env, jet_mu_scale=2.0)
    np.testing.assert_allclose(
        wide._local.jet.half_width(1.0), math.sqrt(2.0) * default._local.jet.half_width(1.0)
    )
    for _ in range(60):
        acts = default.act(obs)
        same = one.act(obs)
        for a in acts:
            np.testing.assert_array_equal(acts[a], same[a])
        obs, *_ = env.step(acts)
    # a source localised 0.55 m beside the vehicle, the goal straight ahead: at 0.55 m the
    # published jet (half width 0.3 m) barely reaches, the doubled viscosity's (0.42 m) does
    base = potential_field_velocity((0.0, 0.0), (3.0, 0.0), located((0.0, 0.55)), Z_V)
    loc = SourceLocator(GRID, GRID, Z_S, jet=JetDownwash(mu=2.0 * JetDownwash().mu),
                        process_noise=0.0)  # fmt: skip
    loc.reset(located((0.0, 0.55)).filter.log_posterior)
    wider = potential_field_velocity((0.0, 0.0), (3.0, 0.0), loc, Z_V)
    assert wider[1] < base[1] <= 0.0  # pushed away from the source (in -y), harder
    with pytest.raises(ValueError, match="jet_mu_scale"):
        PotentialFieldPolicy(env, jet_mu_scale=0.0)
