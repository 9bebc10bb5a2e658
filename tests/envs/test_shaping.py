"""Potential-based shaping of ``target_detection_v0`` (``shaping_weight``, ``shaping_gamma``):
its potential against a NumPy twin, the telescoping sum over an episode at k = 1 and k > 1,
the episodes and infos (the leaderboard's metrics) unchanged by it, and off by default."""

from __future__ import annotations

import numpy as np
import pytest

import marl_sampling
from eval.metrics import episode_metrics
from eval.rollout import rollout
from marl_sampling.envs.target_detection import footprint_evidence
from marl_sampling.envs.vector import make_vec
from tests.twins.target_detection import footprint_evidence as twin

TD = "target_detection_v0"
CONFIG = {"n_vehicles": 3, "grid_n": 20, "half_width": 2.0, "threshold": -1.0, "p_false": 0.5,
          "p_detect": 0.9, "target_motion": "static", "horizon": 40}  # fmt: skip


def test_footprint_evidence_matches_its_numpy_twin():
    rng = np.random.default_rng(0)
    B, N, n = 3, 5, 17
    P = rng.normal(0.0, 8.0, (B, n, n))
    lo, dx = -2.0, 4.0 / n
    centres = rng.uniform(-2.3, 2.3, (B, N, 2))  # some off the domain
    radii = rng.uniform(0.0, 0.8, (B, N))
    radii[0, 0] = 0.01  # no cell centre inside: the cell under it
    out = np.empty((B, N))
    footprint_evidence(P, lo, dx, centres, radii, 1.0 / 15.0, out)
    np.testing.assert_allclose(out, twin(P, lo, dx, centres, radii, 1.0 / 15.0), rtol=1e-12)
    assert (out >= 0).all() and (out <= 1).all() and len(np.unique(out)) > B * N // 2


def play(config, seed=3, k=1):
    """Rewards per decision (D, N), the potentials (D + 1, N) and the infos of one episode."""
    env = marl_sampling.make(TD, action_repeat=k, **config)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    phis, rewards, infos = [env.task.potential()[0]], [], []
    while env.agents:
        acts = {a: rng.uniform(-1, 1, 2) for a in env.agents}
        _, r, _, _, info = env.step(acts)
        rewards.append([r[a] for a in env.possible_agents])
        infos.append(info)
        phis.append(env.task.potential()[0])
    return np.array(rewards), np.array(phis), infos


@pytest.mark.parametrize("k", [1, 3])
def test_the_shaping_telescopes_over_an_episode(k):
    """sum_d gamma^d F_d = w (gamma^D Phi(s_D) - Phi(s_0)) per agent, to rounding, with the
    discount per decision; the unshaped episode is unchanged (same infos, same states)."""
    w, gamma = 0.7, 0.9
    plain, phi, infos = play(CONFIG, k=k)
    rew, phi_s, infos_s = play({**CONFIG, "shaping_weight": w, "shaping_gamma": gamma}, k=k)
    np.testing.assert_array_equal(phi, phi_s)
    assert infos == infos_s  # the metrics read the infos: the shaping cannot reach them
    F = rew - plain
    D = len(F)
    assert D == -(-CONFIG["horizon"] // k)
    discounted = (gamma ** np.arange(D))[:, None] * F
    np.testing.assert_allclose(
        discounted.sum(axis=0), w * (gamma**D * phi[-1] - phi[0]), rtol=1e-12, atol=1e-12
    )
    assert np.abs(F).max() > 0.01 and not np.allclose(F[:, 0], F[:, 1])  # per agent
    assert sum(i["quad_0"]["captures"] for i in infos) > 0  # declarations reset evidence too


def test_shaping_off_is_the_default_and_leaves_the_episode_bit_for_bit():
    env = marl_sampling.make(TD)
    assert env.cfg.shaping_weight == 0.0 and env.cfg.shaping_gamma == 0.99
    plain, _, infos = play(CONFIG)
    again, _, infos0 = play({**CONFIG, "shaping_weight": 0.0, "shaping_gamma": 0.5})
    assert plain.tobytes() == again.tobytes() and infos == infos0
    for bad in ({"shaping_weight": -1.0}, {"shaping_gamma": 1.5}, {"shaping_gamma": float("nan")}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            marl_sampling.make(TD, **bad)


def test_the_leaderboard_metrics_are_unshaped_and_the_vector_env_shapes_as_the_single():
    from baselines import make as make_baseline

    scores = []
    for w in (0.0, 2.0):
        env = marl_sampling.make(TD, shaping_weight=w, **CONFIG)
        ep = rollout(env, make_baseline("random", env), 5)
        scores.append(episode_metrics(TD, ep, CONFIG))
    assert scores[0] == scores[1]
    config = {**CONFIG, "shaping_weight": 0.5, "action_repeat": 2}
    vec = make_vec(TD, 2, **config)
    single = marl_sampling.make(TD, **config)
    vec.reset(seed=[4, 4])
    single.reset(seed=4)
    for _ in range(6):
        _, r, _, _, _ = vec.step(np.full((2, 3, 2), 0.3))
        _, rs, _, _, _ = single.step({a: np.full(2, 0.3) for a in single.agents})
        assert r[0].tolist() == r[1].tolist() == [rs[a] for a in single.possible_agents]
