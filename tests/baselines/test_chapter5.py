"""Chapter 5 reproduced: Figs. 5.6, 5.7, 5.11–5.12, Theorems 5.2.1 and 5.4.2, the baselines."""

from __future__ import annotations

import math

import numpy as np
import pytest

import marl_sampling
from baselines.explore_exploit import ExploreExploitPolicy
from baselines.stc_splay import (
    PLAN_CACHE_SIZE,
    PathFollower,
    StcSplayPolicy,
    StcSplayUniformPolicy,
    _build_plan,
    coverage_plan,
)
from eval.reproduce.figures.coverage import (
    PROPOSED_FIG5_7,
    fig5_6_experiment,
    fig5_7_experiment,
    fig5_11_experiment,
)
from marl_sampling.coverage.formation import (
    covered,
    measurement_step,
    order_parameter,
    phase_order,
    splay_control,
    vehicles_to_cover,
)
from marl_sampling.fields.scales import ConstantScales, DecoupledScales, Dip1D

TWO_PI = 2 * math.pi
ENV = "gp_coverage_v0"


@pytest.mark.slow
def test_fig5_7_nonstationary_coverage_lowers_the_space_time_error():
    """Fig. 5.7 on the proposed scenario (eval.reproduce.figures.coverage.PROPOSED_FIG5_7; the env's
    default cannot show it, see there): the text reports mean 0.271 -> 0.178 (-34 %) and max
    0.983 -> 0.768. Five seeds; the reduction of the mean must be at least 25 %, seed by seed
    the nonstationary run must be better, and the max must fall too. With ``stc_splay``'s
    default speed rule (s_0 from the base tau and sigma_0; the plan asks for more than v_max in
    the temporal dip and the env clips it): under the text's literal rule the vehicles fly at a
    fraction of v_max outside the dip and the nonstationary path is the worse one (the next
    test)."""
    res = fig5_7_experiment(PROPOSED_FIG5_7, seeds=range(5))
    uni, non = res["stc_splay_uniform"], res["stc_splay"]
    assert non[:, 0].mean() <= 0.75 * uni[:, 0].mean()
    assert np.all(non[:, 0] < uni[:, 0])
    spread = uni[:, 0].std() + non[:, 0].std()
    assert uni[:, 0].mean() - non[:, 0].mean() > 3 * spread  # well outside the seed spread
    assert non[:, 1].mean() < uni[:, 1].mean()


@pytest.mark.slow
def test_fig5_7_in_the_texts_regime_the_nonstationary_path_maps_a_third_better():
    """The dissertation suite's gp-fig5-7 (docs/fig5_7_regime.md: the regime the theory and the
    text's four numbers choose, covariance read with section 2.2's 1/e): uniform lanes map with
    a mean error within 0.20-0.35 (the text 0.271), and stc_splay's is at most 0.75 of it on
    every one of five seeds, with a lower max (the text: -34%, 0.983 -> 0.768)."""
    from eval.leaderboard.suites import load_suite

    (sc,) = [s for s in load_suite("dissertation") if s.id == "gp-fig5-7"]
    res = fig5_7_experiment(sc.config, seeds=range(5))
    uni, non = res["stc_splay_uniform"], res["stc_splay"]
    assert 0.20 <= uni[:, 0].mean() <= 0.35
    assert np.all(non[:, 0] <= 0.75 * uni[:, 0])
    assert non[:, 1].mean() < uni[:, 1].mean() - 0.1


@pytest.mark.slow
def test_fig5_7_under_the_texts_speed_rule_the_nonstationary_path_is_worse():
    """The text's literal rule keeps the required speed under v_max at the temporal dip's peak
    and the path's largest along-path scale, so it flies slowly the rest of the episode: on the
    proposed scenario its space-time error is above the uniform path's on every one of five
    seeds (README, "Chapter 5 reproduced")."""
    text = {"stc_splay": {"speed_reference": "peak", "scale_reference": "max"}}
    res = fig5_7_experiment(PROPOSED_FIG5_7, seeds=range(5), options=text)
    uni, non = res["stc_splay_uniform"], res["stc_splay"]
    assert np.all(non[:, 0] > uni[:, 0])


@pytest.mark.slow
def test_fig5_6_twelve_vehicles_reach_splay_on_the_stc_path():
    rec = fig5_6_experiment(n=12, seed=1, T_end=30.0)
    assert np.abs(rec["l"][-1]).max() < 0.02
    th = rec["theta"][-1]
    assert max(abs(phase_order(th, m)) for m in range(1, 7)) < 1e-3
    # the continuity rule: no vehicle's theta jumps (they pass the points equidistant from two
    # lanes unaffected, as the text found), after the first few steps of approach
    step = np.abs((np.diff(rec["theta"][20:], axis=0) + math.pi) % TWO_PI - math.pi)
    nominal = 0.01 * (1.0 * TWO_PI / rec["plan"].path.length + 1.0)
    assert step.max() < 5 * nominal


def test_theorem_5_4_2_decoupled_scales_keep_the_sampling_speed():
    """Decoupled scales, the analytic transform (5.19)-(5.21): in steady state (on the path, in
    splay) the sampling speed (5.29) with sigma_c of (5.30) is s_0 all along the path, while
    the r-domain speed varies."""
    scales = DecoupledScales(
        sigma_x_of_x=Dip1D(2.0, 0.0, 1.0, 2.0),
        sigma_y_of_y=Dip1D(2.0, 1.0, 0.8, 1.5),
        tau_of_t=Dip1D(4.0, 12.0, 2.0, 2.0),
    )
    plan = coverage_plan(
        scales, (-5, 5, -5, 5), 24.0, 3.0, transform="decoupled", lattice=(161, 161)
    )
    follower = PathFollower(plan)
    n = 40
    theta = np.arange(n) * TWO_PI / n  # splay: the splay term vanishes
    assert np.abs(splay_control(theta)).max() < 1e-12
    xy = plan.transform.inverse(plan.path.point(theta))
    for t in (3.0, 12.0):
        follower.theta = theta.copy()
        v = follower.velocity(xy, t, dt=1e-4)
        sx, sy, tau = scales(np.column_stack([xy, np.full(n, t)]))
        tangent = plan.path.tangent(theta)  # alpha_k of the proof: the direction in R
        sigma_c = np.sqrt(sx**2 * tangent[:, 0] ** 2 + sy**2 * tangent[:, 1] ** 2)  # (5.30)
        speed = np.linalg.norm(v, axis=1)
        s = speed * tau / sigma_c  # (5.29)
        np.testing.assert_allclose(s, plan.speed, rtol=0.02)
        assert speed.max() > 1.2 * speed.min()


class _UnhashableScales:
    """A scale function that cannot key a cache (as a user's plain class with ``__eq__`` is)."""

    __hash__ = None

    def __init__(self, scales):
        self.scales = scales

    def __call__(self, points):
        return self.scales(points)


def test_coverage_plans_are_cached_on_their_arguments_and_the_cache_is_bounded():
    scales = ConstantScales(sigma_x=2.0, sigma_y=3.0, tau=4.0)
    bounds, kw = (-5, 5, -5, 5), {"lattice": (21, 21)}
    _build_plan.cache_clear()
    a = coverage_plan(scales, bounds, 24.0, 3.0, **kw)
    assert coverage_plan(ConstantScales(2.0, 3.0, 4.0), list(bounds), 24.0, 3.0, **kw) is a
    b = coverage_plan(scales, bounds, 24.0, 2.0, **kw)  # another speed limit: another s_0
    assert b is not a and b.speed == pytest.approx(a.speed * 2.0 / 3.0)
    info = _build_plan.cache_info()
    assert (info.maxsize, info.currsize, info.hits) == (PLAN_CACHE_SIZE, 2, 1)
    # an unhashable scale function is planned anew each call, the same plan, nothing cached
    u1 = coverage_plan(_UnhashableScales(scales), bounds, 24.0, 3.0, **kw)
    u2 = coverage_plan(_UnhashableScales(scales), bounds, 24.0, 3.0, **kw)
    assert u1 is not u2 and u1 is not a
    np.testing.assert_allclose(u1.path_r, a.path_r, rtol=0, atol=1e-12)
    assert _build_plan.cache_info().currsize == 2
    with pytest.raises(ValueError, match="transform"):
        coverage_plan(scales, bounds, 24.0, 3.0, transform="conformal")


def simulate_splay_coverage(n, length, sigma, tau, speed, seed=0, periods=6, gain=5.0):
    """n vehicles from random phases under (5.3) plus the drift of the speed, measuring
    continuously; the coverage of the last period's space-time band by the simulated
    measurements (coverage ellipses of Theorem 5.2.1's swath)."""
    rng = np.random.default_rng(seed)
    dt = measurement_step(sigma, tau, speed, rate=4.0)
    period = length / speed
    steps = int(round(periods * period / dt))
    theta = rng.uniform(0, TWO_PI, n)
    s_hist, t_hist = [], []
    for k in range(steps):
        t = k * dt
        if t >= (periods - 2) * period - tau:
            s_hist.append(theta * length / TWO_PI)
            t_hist.append(np.full(n, t))
        theta = theta + dt * (speed * TWO_PI / length + gain * splay_control(theta) / period)
    s_q = (np.arange(200) + 0.5) * (length / 200)
    t_q = (periods - 1.5) * period + (np.arange(60) + 0.5) * (period / 60)
    return float(
        covered(np.concatenate(s_hist), np.concatenate(t_hist), length, sigma, tau, s_q, t_q).mean()
    )


@pytest.mark.parametrize(
    "length, sigma, tau, speed",
    [(60.0, 2.0, 4.0, 3.0), (24.0, 2.0, 0.1, 3.0)],  # s = 6 (the env's defaults), s = 0.15
)
def test_theorem_5_2_1_against_simulated_coverage_of_a_closed_path(length, sigma, tau, speed):
    n = vehicles_to_cover(length, sigma, tau, speed)
    assert simulate_splay_coverage(n, length, sigma, tau, speed) == 1.0
    assert simulate_splay_coverage(n - 1, length, sigma, tau, speed) < 1.0


@pytest.mark.slow
def test_fig5_11_explore_then_exploit_switches_and_the_error_falls():
    """Figs. 5.11-5.12: stationary field, sigma = 1.5 km unknown. The run switches after the
    KL metric falls below the threshold, with the right scale, and the mapping error falls
    sharply (the text: almost 50 %)."""
    drops = []
    for seed in (0, 1):
        rec = fig5_11_experiment(seed=seed)
        assert rec["switch_time"] is not None and rec["switch_time"] < 12.0
        assert rec["history"]["k"][-1] < 0.1 or rec["switch_time"] >= 12.0
        assert abs(rec["estimate"][0] - 1.5) <= 0.25
        explore = ~np.isnan(rec["p_lag"])
        assert rec["p_lag"][explore][-1] < 0.15  # lag splay reached before the switch
        assert rec["p_theta"][-1] < 0.05  # vehicle splay on the STC path at the end
        drops.append(1.0 - rec["error_after"] / rec["error_before"])
    assert np.mean(drops) >= 0.4


def test_baselines_follow_the_path_in_splay_and_share_their_plan():
    env = marl_sampling.make(ENV)
    policy = StcSplayPolicy(env)
    assert policy.privileged and StcSplayUniformPolicy.privileged
    assert not ExploreExploitPolicy.privileged
    plan = policy.follower.plan
    obs, _ = env.reset(seed=3)
    policy.reset(3)
    assert policy.follower.plan is plan  # cached per config: nothing is rebuilt at reset
    ls = []
    while env.agents:
        actions = policy.act(obs)
        for a in env.agents:
            assert actions[a].shape == (2,) and actions[a].dtype == np.float32
            assert np.all(np.isfinite(actions[a]))
        obs, *_ = env.step(actions)
        ls.append(np.abs(policy.follower.l).max())
    # on the path after 6 h (R units; lanes ~0.9 apart), through the temporal dip too, where
    # the plan asks for more than v_max and the env clips it (the vehicles fall behind along
    # the path, not across it)
    assert np.mean(ls[24:]) < 0.06 and np.max(ls[24:]) < 0.3 and ls[-1] < 0.05
    assert abs(order_parameter(policy.follower.theta)) < 0.05
    uniform = StcSplayUniformPolicy(env)
    assert uniform.scales() == ConstantScales(*env.cfg.base_scales)
    assert uniform.follower.plan is not plan


def required_speed(plan) -> float:
    """km/h: the largest r-domain speed the plan asks for on its path, s_0 sigma_c dT/dt over
    the path's samples and the time lattice's segments (dT/dt is constant on each)."""
    tr = plan.transform
    return float(plan.speed * plan.sigma_c.max() * tr.time_rate(tr.t_nodes[:-1]).max())


@pytest.mark.parametrize("config", [{}, {"max_speed": 6.0}])
def test_the_texts_literal_plan_never_asks_for_more_than_the_speed_limit(config):
    """(5.27) read literally: s_0 is "chosen so that the maximum required vehicle speed does not
    exceed the vehicle speed limit" (``speed_reference="peak"``, ``scale_reference="max"``): its
    fastest point is at v_max exactly (at the temporal dip). The default plan sizes s_0 at the
    base scales, s_0 = v_max tau_0 / sigma_0, and asks for more in the dips (the env clips it);
    ``"median"`` divides by the median along-path scale."""
    env = marl_sampling.make(ENV, **config)
    v_max = env.cfg.max_speed
    literal = StcSplayPolicy(env, speed_reference="peak", scale_reference="max").follower.plan
    assert required_speed(literal) <= v_max * (1 + 1e-12)
    assert required_speed(literal) == pytest.approx(v_max, rel=1e-9)
    sigma_0, _, tau_0 = env.cfg.base_scales
    default = StcSplayPolicy(env).follower.plan
    assert default.speed == pytest.approx(v_max * tau_0 / sigma_0, rel=1e-12)
    assert required_speed(default) > 1.2 * v_max  # the default scenario has a temporal dip
    median = StcSplayPolicy(env, scale_reference="median").follower.plan
    assert median.speed == pytest.approx(v_max * tau_0 / np.median(median.sigma_c), rel=1e-12)
    assert np.median(median.sigma_c) < sigma_0 < median.sigma_c.max()
    with pytest.raises(ValueError, match="speed_reference.*'fastest'"):
        StcSplayPolicy(env, speed_reference="fastest")
    with pytest.raises(ValueError, match="scale_reference.*'mean'"):
        StcSplayPolicy(env, scale_reference="mean")


def test_explore_exploit_needs_unknown_scales():
    with pytest.raises(ValueError, match="scales_known=False"):
        ExploreExploitPolicy(marl_sampling.make(ENV))
    with pytest.raises(ValueError, match="covariance='one_over_e'"):
        ExploreExploitPolicy(
            marl_sampling.make(ENV, scales_known=False, covariance="one_over_e", horizon=4)
        )
