"""The decision interval ``action_repeat`` = k of the team envs (``marl_sampling.envs.task``).

The reference is the k = 1 env stepped k times under the same action, its rewards added in
order, each agent's last observation, flags and infos kept (an agent that leaves is dropped
from the rest of the hold, a copy that ends ends the hold): a held decision must equal it bit
for bit, in the PettingZoo env and in every copy of ``make_vec`` (copies whose episodes end at
different steps of a hold included), and the batched tasks must honour ``step``'s ``live``.
"""

from __future__ import annotations

import numpy as np
import pytest

import marl_sampling
from marl_sampling.envs.task import BatchedTask, held_step
from marl_sampling.envs.vector import make_vec
from tests.envs.test_vector import assert_copy_matches, play_vec, single_episode

K = 3
TD = {"n_vehicles": 3, "grid_n": 20, "half_width": 2.0, "threshold": -1.0, "p_false": 0.5,
      "p_detect": 0.9, "horizon": 23}  # fmt: skip
CASES = {  # horizons that k does not divide: the last decision is shorter
    "td": ("target_detection_v0", TD),
    "td-rolling": ("target_detection_v0", {**TD, "target_motion": "rolling", "horizon": 11}),
    "td-quadrotor": (
        "target_detection_v0",
        {
            **TD,
            "dynamics": "quadrotor",
            "n_vehicles": 2,
            "horizon": 8,
            "wind": {"dryden": {"sigma": 0.5}},
        },
    ),  # fmt: skip
    # one agent whose goal is in reach: the copy ends when it arrives, at different steps
    "proximity-one": ("proximity_flight_v0", {"n_vehicles": 1, "horizon": 23, "goal_radius": 4.7}),
    # agents that reach their goals at different steps and leave
    "proximity": ("proximity_flight_v0", {"n_vehicles": 3, "horizon": 23, "goal_radius": 4.8}),
    "gp-v1": ("gp_coverage_v1", {"n_vehicles": 3, "horizon": 8, "grid_n": 8}),
    "gp-v0": ("gp_coverage_v0", {"n_vehicles": 2, "horizon": 7, "grid_n": 8}),
}


def pushing_actions(rng, shape):
    """Random actions with a push along +x (towards the proximity goals)."""
    a = rng.uniform(-1, 1, shape)
    a[..., 0] = 0.5 + 0.5 * np.abs(a[..., 0])
    return a


def reference_decision(env, actions: dict, k: int):
    """One decision of the k = 1 ``env``: ``actions`` held for up to k steps."""
    obs, rewards, term, trunc, infos = {}, {}, {}, {}, {}
    for _ in range(k):
        agents = list(env.agents)
        o, r, te, tr, inf = env.step({a: actions[a] for a in agents})
        for a in agents:
            rewards[a] = r[a] if a not in rewards else rewards[a] + r[a]
            obs[a], term[a], trunc[a], infos[a] = o[a], te[a], tr[a], inf[a]
        if not env.agents:
            break
    return obs, rewards, term, trunc, infos


def assert_same(held, ref, where):
    for part, (h, r) in zip(("obs", "rewards", "terminated", "truncated", "infos"), zip(held, ref)):
        assert list(h) == list(r), f"{where}: {part} agents"
        for a in r:
            if part == "obs":
                assert h[a].tobytes() == r[a].tobytes(), f"{where}: obs of {a}"
            else:
                assert h[a] == r[a], f"{where}: {part} of {a}: {h[a]} != {r[a]}"


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_held_decision_is_the_unheld_env_stepped_k_times(case):
    env_id, config = CASES[case]
    held = marl_sampling.make(env_id, action_repeat=K, **config)
    plain = marl_sampling.make(env_id, **config)
    rng = np.random.default_rng(2)
    for seed in (4, None):  # a second episode: the generators continue in both
        a, b = held.reset(seed=seed), plain.reset(seed=seed)
        assert_same((a[0], {}, {}, {}, a[1]), (b[0], {}, {}, {}, b[1]), f"{case} reset")
        decisions = 0
        while held.agents:
            acts = pushing_actions(rng, (len(held.possible_agents), 2))
            acts = {a: acts[i] for i, a in enumerate(held.possible_agents) if a in held.agents}
            ref = reference_decision(plain, acts, K)
            out = held.step(acts)
            decisions += 1
            where = f"{case} seed {seed} decision {decisions}"
            assert_same(out, ref, where)
            assert held.agents == plain.agents, where
            assert held.state().tobytes() == plain.state().tobytes(), where
        if "horizon" in config and not case.startswith("proximity"):
            assert decisions == -(-config["horizon"] // K), f"{case}: decisions per episode"
    held.close()
    plain.close()


def test_the_horizon_is_in_steps_and_an_episode_has_ceil_horizon_over_k_decisions():
    for env_id, config, k, decisions in (
        ("target_detection_v0", {"n_vehicles": 2, "grid_n": 10, "horizon": 10}, 3, 4),
        ("target_detection_v0", {"n_vehicles": 2, "grid_n": 10, "horizon": 9}, 3, 3),
        ("gp_coverage_v1", {"n_vehicles": 2, "grid_n": 6, "horizon": 7}, 7, 1),
    ):
        env = marl_sampling.make(env_id, action_repeat=k, **config)
        env.reset(seed=0)
        n = 0
        while env.agents:
            env.step({a: np.zeros(2, np.float32) for a in env.agents})
            n += 1
        assert n == decisions, (env_id, config, k)
        t = env.task.t[0] if hasattr(env.task, "t") else env._t
        assert t == config["horizon"]  # physics steps: the horizon, whatever k


@pytest.mark.parametrize("case", ["td", "proximity-one", "proximity", "gp-v1"])
def test_batched_held_copies_replay_the_single_held_env_through_auto_resets(case):
    """SameStep auto-reset: copies whose episodes end at different steps of a hold (the ended
    ones frozen while the others finish it) each replay the single held env, their next
    episodes included (their generators were left as they were)."""
    env_id, config = CASES[case]
    config = {**config, "action_repeat": K}
    seeds = [11, 3, 7]
    vec = make_vec(env_id, len(seeds), **config)
    single = marl_sampling.make(env_id, **config)
    B, N, A = vec.action_space.shape
    steps = 24 if case != "gp-v1" else 7
    actions = pushing_actions(np.random.default_rng(5), (steps, B, N, A))
    episodes, starts = play_vec(vec, seeds, actions)
    for i, seed in enumerate(seeds):
        assert len(episodes[i]) >= 2, f"{case}: copy {i} did not reach its auto-reset"
        for e, (recs, start) in enumerate(zip(episodes[i], starts[i])):
            ref = single_episode(single, seed if e == 0 else None, actions[start:, i])
            if e < len(episodes[i]) - 1:
                assert len(recs) == len(ref), f"{case} copy {i} episode {e}: length"
            assert_copy_matches(recs, ref[: len(recs)], i, vec.possible_agents, f"{case} {i} {e}")
    if case == "proximity-one":  # the copies' episodes did end at different decisions
        assert len({tuple(s[:2]) for s in starts}) > 1, starts
    vec.close()


@pytest.mark.parametrize("case", ["td", "td-quadrotor", "proximity-one", "gp-v1"])
def test_a_copy_that_ends_mid_hold_is_frozen_while_the_others_finish(case):
    """Disabled auto-reset and a partial reset put the copies one decision apart, so one ends
    at a step inside a hold that the other runs to its end: each copy equals its own single
    held env at every decision, and after its reset (no seed) the single env's next episode."""
    env_id, config = CASES[case]
    config = {**config, "action_repeat": K}
    vec = make_vec(env_id, 2, autoreset_mode="disabled", **config)
    singles = [marl_sampling.make(env_id, **config) for _ in range(2)]
    agents = vec.possible_agents
    obs, info = vec.reset(seed=[5, 6])
    for i, env in enumerate(singles):
        env.reset(seed=5 + i)
    rng = np.random.default_rng(0)
    B, N, A = vec.action_space.shape
    mid_hold = resets = 0
    for d in range(3 * (config["horizon"] // K + 2)):
        if d == 1:  # copy 0 starts again: from now on a decision behind copy 1
            vec.reset(options={"reset_mask": np.array([True, False])})
            singles[0].reset()
        a = pushing_actions(rng, (B, N, A))
        obs, rew, term, trunc, info = vec.step(a)
        state = vec.state()
        for i, env in enumerate(singles):
            acts = {x: a[i, agents.index(x)] for x in env.agents}
            o, r, te, tr, inf = env.step(acts)
            assert_copy_matches(
                [("step", obs, rew, term, trunc, info, state)],
                [("step", o, r, te, tr, inf, env.state())],
                i, agents, f"{case} decision {d} copy {i}",
            )  # fmt: skip
        ended = ~info["active"].any(axis=1)
        if ended.any() and not ended.all():
            mid_hold += 1
        if ended.any():
            resets += 1
            vec.reset(options={"reset_mask": ended})
            for i in np.flatnonzero(ended):
                o, _ = singles[i].reset()
                after = vec.state()[i]
                assert after.tobytes() == singles[i].state().tobytes(), f"{case} reset {i}"
    assert mid_hold > 0 and resets >= 2, (case, mid_hold, resets)


def test_tasks_are_batched_tasks_and_leave_copies_outside_live_as_they_were():
    """``BatchedTask`` conformance of every team env's task, and its ``live``: a copy outside
    it keeps its observations, infos, state and generators (the next draws are the same)."""
    for env_id, config in (CASES["td"], CASES["td-quadrotor"], CASES["proximity"], CASES["gp-v1"]):
        vec = make_vec(env_id, 3, **config)
        task = vec.task
        assert isinstance(task, BatchedTask), env_id
        vec.reset(seed=[1, 2, 3])
        B, N, A = vec.action_space.shape
        a = np.random.default_rng(1).uniform(-1, 1, (B, N, A))
        task.step(a)
        before = (task.observations()[1], task.infos(), task.state()[1])
        rngs = getattr(task, "rngs", None)
        states = [g.bit_generator.state for g in rngs[1].values()] if rngs else None
        live = np.array([True, False, True])
        task.step(a, live)
        assert task.observations()[1].tobytes() == before[0].tobytes(), env_id
        assert task.state()[1].tobytes() == before[2].tobytes(), env_id
        for key, v in task.infos().items():
            assert v[1].tobytes() == before[1][key][1].tobytes(), (env_id, key)
        if rngs:
            assert [g.bit_generator.state for g in rngs[1].values()] == states, env_id
        assert task.state()[0].tobytes() != before[2].tobytes() or env_id.startswith("gp")
        vec.close()


@pytest.mark.parametrize("env_id", ["target_detection_v0", "proximity_flight_v0", "gp_coverage_v0",
                                    "gp_coverage_v1"])  # fmt: skip
def test_action_repeat_must_be_a_positive_int(env_id):
    for bad in (0, -2, 1.5, 2.0, True, "2", None):
        with pytest.raises(ValueError, match="action_repeat"):
            marl_sampling.make(env_id, action_repeat=bad)
    assert marl_sampling.make(env_id, action_repeat=np.int64(2)).cfg.action_repeat == 2


def test_k_1_is_the_unheld_step():
    """At k = 1 a decision is ``task.step`` and the outputs after it, nothing else."""
    vec = make_vec("target_detection_v0", 2, **TD)
    vec.reset(seed=0)
    a = np.zeros((2, 3, 2))
    calls = []
    step = vec.task.step
    vec.task.step = lambda *args: calls.append(len(args)) or step(*args)
    held_step(vec.task, a)
    assert calls == [1]


def test_a_policy_directory_plays_at_the_interval_it_was_trained_at(tmp_path):
    """The manifest records k (``train.common.write_policy_dir``, from the training config);
    ``eval.leaderboard.run`` plays the policy at it and a baseline every step; the scenario's
    config and the metric per env step are unchanged; a manifest without it means 1."""
    import json

    from eval.leaderboard.policies import PolicyLoadError, evaluation_config, read_manifest
    from eval.leaderboard.run import run_episode
    from eval.metrics import episode_metrics
    from train.common import write_policy_dir

    config = {"n_vehicles": 2, "grid_n": 10, "horizon": 10}
    env = marl_sampling.make("target_detection_v0", **config)
    D = env.observation_space("quad_0").shape[0]
    rng = np.random.default_rng(0)
    arrays = {"pi.0.weight": rng.normal(size=(8, D)), "pi.0.bias": np.zeros(8),
              "pi.1.weight": rng.normal(size=(2, 8)), "pi.1.bias": np.zeros(2)}  # fmt: skip
    trained = tmp_path / "k3"
    write_policy_dir(trained, arrays, "target_detection_v0", [8],
                     extra={"config": {**config, "action_repeat": 3}})  # fmt: skip
    assert json.loads((trained / "manifest.json").read_text())["action_repeat"] == 3
    assert read_manifest(trained).decision_interval == 3
    spec = f"policy:{trained}"
    assert evaluation_config(spec, config) == {**config, "action_repeat": 3}
    assert evaluation_config("random", config) == config
    scenario = {"env": "target_detection_v0", "config": config}
    ep = run_episode(scenario, spec, 4)
    assert ep["steps"] == 4  # ceil(10 / 3) decisions
    assert run_episode(scenario, "random", 4)["steps"] == 10
    # a rate per env step: the horizon's 10 steps, not 4 decisions
    from eval.rollout import Episode

    curves = {"total_captures": np.array([0, 0, 0, 2.0]), "coverage": np.ones(4),
              "total_false_declarations": np.zeros(4)}  # fmt: skip
    fake = Episode(0, 4, curves)
    got = episode_metrics("target_detection_v0", fake, {**config, "action_repeat": 3})
    assert got["captures_per_1000_steps"] == 200.0
    old = tmp_path / "old"
    write_policy_dir(old, arrays, "target_detection_v0", [8], extra={"config": config})
    manifest = json.loads((old / "manifest.json").read_text())
    del manifest["action_repeat"]
    (old / "manifest.json").write_text(json.dumps(manifest))
    assert read_manifest(old).decision_interval == 1
    assert evaluation_config(f"policy:{old}", config) == config
    manifest["action_repeat"], manifest["config"] = 2, {"action_repeat": 3}
    (old / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(PolicyLoadError, match="action_repeat"):
        read_manifest(old)


def test_the_shipped_policies_load_and_act_at_their_decision_interval():
    import pathlib

    from eval.leaderboard.policies import evaluation_config, make_policy, read_manifest

    dirs = sorted(p for p in pathlib.Path("policies").iterdir() if (p / "manifest.json").exists())
    assert dirs
    intervals = set()
    for path in dirs:
        manifest = read_manifest(path)
        k = manifest.decision_interval
        intervals.add(k)
        # trained without action_repeat in the config, a policy acts every step (the field's
        # default, left out); trained at k, it is evaluated at k whatever the scenario says
        assert k == int(manifest.config.get("action_repeat", 1)), path
        config = evaluation_config(f"policy:{path}", {})
        assert config.get("action_repeat", 1) == k, path
        env = marl_sampling.make(manifest.env_id, **{**dict(manifest.config), **config})
        assert env.unwrapped.cfg.action_repeat == k, path
        obs, _ = env.reset(seed=0)
        policy = make_policy(f"policy:{path}", env)
        assert set(policy.act(obs)) == set(env.agents), path
        env.close()
    assert 1 in intervals and len(intervals) > 1  # some act every step, some hold their actions
