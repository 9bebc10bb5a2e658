"""marl_sampling.integrations: the TorchRL env (TorchRL's own spec checker, replay of the single
env, partial resets, agents that leave), the BenchMARL task family (BenchMARL's own MAPPO,
IPPO, MASAC and ISAC run on it) and the SB3 VecEnv (its API by hand, replay, agents that leave,
SB3 PPO trains on it); none of it is imported by ``import marl_sampling``."""

import subprocess
import sys

import numpy as np
import pytest

import marl_sampling

TD = "target_detection_v0"
PF = "proximity_flight_v0"
# small, fast configs (the proximity one lets an agent steered to its goal reach it by step ~33)
CONFIGS = {
    TD: {"n_vehicles": 2, "horizon": 40, "grid_n": 20},
    PF: {"n_vehicles": 2, "horizon": 40, "start_x": 0.3, "start_jitter": 0.0,
         "lane_half_width": 0.6, "goal_radius": 0.3},
}  # fmt: skip


def steer(obs, layout):
    """Agent 0 flies to its goal, agent 1 away from its own (proximity_flight_v0)."""
    d = obs[..., layout["goal"]]
    a = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)
    a[..., 1, :] *= -1.0
    return a.astype(np.float32)


def single_episode(env_id, config, seed, actions):
    """Observations (T + 1, N, D), rewards (T, N) and active flags (T + 1, N) of the single env
    reset with ``seed`` (None: continue) under ``actions`` (T, N, A); zeros for agents gone."""
    env = SINGLE.setdefault((env_id, tuple(sorted(config.items()))), marl_sampling.make(
        env_id, **config))  # fmt: skip
    agents = env.possible_agents
    obs, _ = env.reset(seed=seed)
    N, D = len(agents), env.observation_space(agents[0]).shape[0]

    def row(d, shape, dtype):
        out = np.zeros(shape, dtype)
        for k, a in enumerate(agents):
            if a in d:
                out[k] = d[a]
        return out

    all_obs = [row(obs, (N, D), np.float32)]
    rewards, active = [], [np.array([a in env.agents for a in agents])]
    for act in actions:
        live = list(env.agents)
        obs, rew, term, trunc, _ = env.step({a: act[agents.index(a)] for a in live})
        all_obs.append(row(obs, (N, D), np.float32))
        rewards.append(row(rew, (N,), np.float64))
        active.append(np.array([a in env.agents for a in agents]))
    return np.array(all_obs), np.array(rewards), np.array(active)


SINGLE: dict = {}


# TorchRL ---------------------------------------------------------------------------------------


# horizon 2: the checker's 3-step rollouts cross an episode end (auto-reset path) too
TWO_STEPS = {
    TD: {**CONFIGS[TD], "horizon": 2},
    PF: {**CONFIGS[PF], "horizon": 2},
    "gp_coverage_v0": {"n_vehicles": 2, "horizon": 2, "dt": 0.25},
}


@pytest.mark.parametrize("env_id", list(TWO_STEPS))
def test_torchrl_env_passes_check_env_specs(env_id):
    from torchrl.envs.utils import check_env_specs

    from marl_sampling.integrations.torchrl import make_env

    env = make_env(env_id, 3, seed=5, **TWO_STEPS[env_id])
    assert env.cfg.horizon == 2
    check_env_specs(env, break_when_any_done="both")
    B, N = 3, 2
    spec = env.full_observation_spec
    assert spec["agents", "observation"].shape == (B, N, env.vec.single_observation_space.shape[0])
    assert spec["state"].shape == (B, env.vec.single_state_space.shape[0])
    act = env.full_action_spec["agents", "action"]
    assert act.shape == (B, N, 2)
    assert float(act.space.low.min()) == -1.0 and float(act.space.high.max()) == 1.0
    assert env.full_reward_spec["agents", "reward"].shape == (B, N, 1)
    for key in ("done", "terminated", "truncated"):
        assert env.full_done_spec[key].shape == (B, 1)
        assert env.full_done_spec["agents", key].shape == (B, N, 1)
    assert env.group_map == {
        "agents": marl_sampling.make(env_id, **TWO_STEPS[env_id]).possible_agents
    }


def rollout_and_replay(env_id, steps, policy=None):
    """A TorchRL rollout of 3 copies seeded 11 (auto-reset across episodes), and the single
    env's episodes of copies 0 and 2 (seeds 11, 13, then unseeded resets) under its actions."""
    import torch

    from marl_sampling.integrations.torchrl import make_env

    config = CONFIGS[env_id]
    env = make_env(env_id, 3, seed=11, **config)
    rng = np.random.default_rng(0)

    def random_policy(td):
        a = rng.uniform(-1.0, 1.0, (3, 2, 2)).astype(np.float32)
        if policy is not None:
            a = policy(td["agents", "observation"].numpy(), env.vec.observation_layout)
        td["agents", "action"] = torch.from_numpy(a)
        return td

    r = env.rollout(steps, policy=random_policy, break_when_any_done=False)
    return env, r, config


def check_copy_replays(r, env_id, config, copy, seed, horizon):
    """Copy ``copy`` of rollout ``r`` replays the single env episode by episode."""
    T = r.shape[1]
    for start in range(0, T, horizon):
        stop = min(start + horizon, T)
        actions = r["agents", "action"][copy, start:stop].numpy()
        obs, rew, active = single_episode(env_id, config, seed if start == 0 else None, actions)
        np.testing.assert_array_equal(r["agents", "observation"][copy, start].numpy(), obs[0])
        np.testing.assert_array_equal(r["next", "agents", "observation"][copy, start:stop].numpy(),
                                      obs[1:])  # fmt: skip
        got_rew = r["next", "agents", "reward"][copy, start:stop, :, 0].numpy()
        np.testing.assert_array_equal(got_rew, rew.astype(np.float32))
        np.testing.assert_array_equal(r["agents", "mask"][copy, start].numpy(), active[0])
        np.testing.assert_array_equal(r["next", "agents", "mask"][copy, start:stop].numpy(),
                                      active[1:])  # fmt: skip


def test_torchrl_rollout_replays_the_single_env_target_detection():
    h = CONFIGS[TD]["horizon"]
    env, r, config = rollout_and_replay(TD, h + 5)  # into a second episode
    done = r["next", "done"][:, :, 0].numpy()
    assert done[:, h - 1].all() and not done[:, : h - 1].any() and not done[:, h:].any()
    assert r["next", "truncated"][:, h - 1].all() and not r["next", "terminated"].any()
    assert r["next", "agents", "truncated"][:, h - 1].all()
    for copy, seed in ((0, 11), (2, 13)):
        check_copy_replays(r, TD, config, copy, seed, h)
    # the global state is the single env's state() (copy 0, first step)
    single = marl_sampling.make(TD, **config)
    single.reset(seed=11)
    np.testing.assert_array_equal(r["state"][0, 0].numpy(), single.state().astype(np.float32))


def test_torchrl_agents_that_leave_are_masked_and_the_rollout_replays_the_single_env():
    h = CONFIGS[PF]["horizon"]
    env, r, config = rollout_and_replay(PF, h + 3, policy=steer)
    mask = r["next", "agents", "mask"].numpy()  # (B, T, N)
    left = ~mask[:, : h - 1, 0]  # agent 0 reached its goal before the horizon in every copy
    assert left[:, -1].all() and mask[:, : h - 1, 1].all()
    term = r["next", "agents", "terminated"][..., 0].numpy()
    np.testing.assert_array_equal(term[:, : h - 1, 0], left)  # terminated, and it stays so
    assert not r["next", "done"][:, : h - 1].any()  # the copy runs on with agent 1
    first = left.argmax(axis=1)
    for i, t in enumerate(first):
        after = slice(t + 1, h)
        assert (r["next", "agents", "observation"][i, after, 0] == 0).all()
        assert (r["next", "agents", "reward"][i, after, 0] == 0).all()
        assert r["next", "agents", "reward"][i, t, 0] != 0  # the goal step pays
    assert r["next", "done"][:, h - 1].all() and r["next", "truncated"][:, h - 1].all()
    assert r["agents", "mask"][:, h].all()  # reset: everyone back
    for copy, seed in ((0, 11), (2, 13)):
        check_copy_replays(r, PF, config, copy, seed, h)


def test_torchrl_action_repeat_holds_the_action_sums_the_rewards_and_stops_at_the_episode_end():
    """The env's action_repeat=3 over a 40-step horizon: each TorchRL step is 3 steps of the
    single env under one action (rewards summed, the last observation), and the 14th stops
    after 1 step, at the truncation; the next episode starts fresh. BenchMARL's task counts
    max_steps in decisions."""
    import torch

    from marl_sampling.integrations.benchmarl import MarlSamplingTask
    from marl_sampling.integrations.torchrl import make_env

    config = CONFIGS[TD]
    h, k = config["horizon"], 3
    env = make_env(TD, 2, seed=11, action_repeat=k, **config)
    rng = np.random.default_rng(1)

    def policy(td):
        td["agents", "action"] = torch.from_numpy(rng.uniform(-1, 1, (2, 2, 2)).astype(np.float32))
        return td

    decisions = -(-h // k)  # 14: 13 full ones and one of 1 step
    r = env.rollout(decisions + 2, policy=policy, break_when_any_done=False)
    done = r["next", "done"][:, :, 0].numpy()
    assert done[:, decisions - 1].all() and not done[:, : decisions - 1].any()
    assert r["next", "agents", "truncated"][:, decisions - 1].all()
    for copy, seed in ((0, 11), (1, 12)):
        actions = r["agents", "action"][copy, :decisions].numpy()
        held = np.repeat(actions, k, axis=0)[:h]
        obs, rew, _ = single_episode(TD, config, seed, held)
        np.testing.assert_array_equal(r["agents", "observation"][copy, 0].numpy(), obs[0])
        ends = np.minimum(np.arange(1, decisions + 1) * k, h)
        np.testing.assert_array_equal(
            r["next", "agents", "observation"][copy, :decisions].numpy(), obs[ends]
        )
        summed = np.add.reduceat(rew, np.arange(0, h, k), axis=0).astype(np.float32)
        np.testing.assert_allclose(
            r["next", "agents", "reward"][copy, :decisions, :, 0].numpy(), summed, rtol=1e-6
        )
        t_slot = env.vec.observation_layout["time"].start
        assert r["agents", "observation"][copy, decisions, 0, t_slot].item() == 0.0  # reset
    with pytest.raises(ValueError, match="action_repeat"):
        make_env(TD, 2, action_repeat=0, **config)
    task = MarlSamplingTask.TARGET_DETECTION_V0.get_task({**config, "action_repeat": k})
    benv = task.get_env_fun(2, True, 0, "cpu")()
    assert benv.cfg.action_repeat == k and task.max_steps(benv) == decisions
    assert not hasattr(benv, "frame_skip")  # one mechanism: the env's


def test_torchrl_temperature_reward_adds_the_cold_of_each_agents_cell_per_decision():
    """temperature_reward=w: each agent's reward is the env's plus -w T / abs(T_0) of its cell
    (its crop's centre) after every decision; the episode is the same. Checked against the
    same env without it, at action_repeat=2."""
    import torch

    from marl_sampling.integrations.torchrl import make_env

    config, w = CONFIGS[TD], 0.5
    fine = make_env(TD, 2, seed=3, action_repeat=2, **config)
    warm = make_env(TD, 2, seed=3, action_repeat=2, temperature_reward=w, **config)
    crop = fine.vec.observation_layout["crop"]
    centre = crop.start + (crop.stop - crop.start) // 2
    rng = np.random.default_rng(2)
    f, b = fine.reset(), warm.reset()
    for _ in range(5):
        act = torch.from_numpy(rng.uniform(-1, 1, (2, 2, 2)).astype(np.float32))
        f["agents", "action"] = act
        f = fine.step(f)["next"]
        want = (
            f["agents", "reward"][..., 0].numpy()
            - w * f["agents", "observation"][..., centre].numpy()
        )
        b["agents", "action"] = act
        b = warm.step(b)["next"]
        np.testing.assert_array_equal(b["agents", "observation"], f["agents", "observation"])
        np.testing.assert_allclose(b["agents", "reward"][..., 0].numpy(), want, rtol=1e-5)
    with pytest.raises(ValueError, match="temperature_reward"):
        make_env(TD, 2, temperature_reward=float("nan"), **config)
    with pytest.raises(ValueError, match="crop"):
        make_env(PF, 2, temperature_reward=0.1, **CONFIGS[PF])


def test_torchrl_partial_reset_resets_only_the_masked_copies():
    import torch

    from marl_sampling.integrations.torchrl import make_env

    env = make_env(TD, 3, seed=2, **CONFIGS[TD])
    td = env.reset()
    for _ in range(4):
        td["agents", "action"] = env.full_action_spec["agents", "action"].rand()
        td = env.step(td)["next"]
    before = td["agents", "observation"].clone()
    t_slice = env.vec.observation_layout["time"]
    td["_reset"] = torch.tensor([[False], [True], [False]])
    out = env.reset(td)
    obs = out["agents", "observation"]
    torch.testing.assert_close(obs[[0, 2]], before[[0, 2]])
    assert (obs[1, :, t_slice] == 0).all() and (before[1, :, t_slice] > 0).all()
    assert not out["done"].any()
    out["agents", "action"] = env.full_action_spec["agents", "action"].zero()
    time = env.step(out)["next", "agents", "observation"][:, 0, t_slice.start].numpy()
    h = CONFIGS[TD]["horizon"]
    np.testing.assert_allclose(time, np.array([5, 1, 5]) / h, rtol=1e-6)  # only copy 1 restarted
    with pytest.raises(ValueError, match="finished"):  # a finished copy cannot be stepped
        env2 = make_env(TD, 2, **{**CONFIGS[TD], "horizon": 1})
        td2 = env2.reset()
        td2["agents", "action"] = env2.full_action_spec["agents", "action"].zero()
        env2.step(td2)
        env2.step(td2)


def test_torchrl_set_seed_returns_the_next_batch_seed_and_replays():
    from marl_sampling.integrations.torchrl import make_env

    env = make_env(TD, 2, **CONFIGS[TD])
    assert env.set_seed(7) == 9
    a = env.reset()["agents", "observation"].clone()
    env.set_seed(8)
    b = env.reset()["agents", "observation"]
    np.testing.assert_array_equal(a[1].numpy(), b[0].numpy())  # copy 1 of seed 7 is seed 8
    assert not np.array_equal(a[0].numpy(), a[1].numpy())


# BenchMARL -------------------------------------------------------------------------------------


ALGOS = ["mappo", "ippo", "masac", "isac"]


@pytest.mark.slow
@pytest.mark.parametrize("algo", ALGOS)
def test_benchmarl_algorithm_runs_an_iteration(tmp_path, algo):
    from benchmarl.algorithms import IppoConfig, IsacConfig, MappoConfig, MasacConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from marl_sampling.integrations.benchmarl import MarlSamplingTask

    algorithm = {"mappo": MappoConfig, "ippo": IppoConfig, "masac": MasacConfig,
                 "isac": IsacConfig}[algo].get_from_yaml()  # fmt: skip
    cfg = ExperimentConfig.get_from_yaml()
    cfg.sampling_device = cfg.train_device = cfg.buffer_device = "cpu"
    cfg.max_n_iters, cfg.max_n_frames = 1, None
    cfg.on_policy_collected_frames_per_batch = cfg.off_policy_collected_frames_per_batch = 120
    cfg.on_policy_n_envs_per_worker = cfg.off_policy_n_envs_per_worker = 3
    cfg.on_policy_n_minibatch_iters, cfg.on_policy_minibatch_size = 1, 60
    cfg.off_policy_n_optimizer_steps, cfg.off_policy_train_batch_size = 2, 32
    cfg.off_policy_memory_size = 1000
    cfg.evaluation = cfg.render = cfg.create_json = cfg.checkpoint_at_end = False
    cfg.loggers = ["csv"]
    cfg.save_folder = str(tmp_path)
    task = MarlSamplingTask.TARGET_DETECTION_V0.get_task({**CONFIGS[TD], "horizon": 30})
    exp = Experiment(task=task, algorithm_config=algorithm,
                     model_config=MlpConfig.get_from_yaml(), seed=0, config=cfg)  # fmt: skip
    assert exp.state_spec is not None and "state" in exp.state_spec.keys()
    assert exp.group_map == {"agents": ["quad_0", "quad_1"]} and exp.max_steps == 30
    assert exp.observation_spec["agents", "observation"].shape[0] == 2
    params = [p.detach().clone() for p in exp.policy.parameters()]
    exp.run()
    assert exp.n_iters_performed == 1 and exp.total_frames == 120
    moved = any(not (p == q).all() for p, q in zip(params, exp.policy.parameters()))
    assert moved  # the iteration trained the policy
    scalars = {p.stem for p in tmp_path.rglob("*.csv")}  # BenchMARL's csv logger's files
    assert "collection_agents_info_coverage" in scalars  # the info spec reached its logger


def test_benchmarl_task_family_defaults_and_actions():
    from marl_sampling.integrations.benchmarl import MarlSamplingClass, MarlSamplingTask

    task = MarlSamplingTask.PROXIMITY_FLIGHT_V0.get_task()
    assert isinstance(task, MarlSamplingClass) and task.config == {}
    assert task.env_id == PF and task.env_name() == "marl_sampling"
    assert task.supports_continuous_actions() and not task.supports_discrete_actions()
    with pytest.raises(ValueError, match="continuous"):
        task.get_env_fun(2, continuous_actions=False, seed=0, device="cpu")
    env = MarlSamplingTask.TARGET_DETECTION_V0.get_task(CONFIGS[TD]).get_env_fun(
        2, True, 0, "cpu"
    )()
    assert env.batch_size == (2,) and env.cfg.n_vehicles == 2


# SB3 -------------------------------------------------------------------------------------------


def test_sb3_vecenv_api():
    from stable_baselines3.common.vec_env import VecEnv

    from marl_sampling.integrations.sb3 import make_vec_env

    h = 6
    venv = make_vec_env(TD, 3, seed=4, **{**CONFIGS[TD], "horizon": h})
    assert isinstance(venv, VecEnv) and venv.num_envs == 6
    D = venv.observation_space.shape[0]
    assert venv.action_space.shape == (2,) and venv.observation_space.dtype == np.float32
    obs = venv.reset()
    assert obs.shape == (6, D) and obs.dtype == np.float32
    assert len(venv.reset_infos) == 6 and venv.reset_infos[1]["agent"] == "quad_1"
    assert venv.get_attr("agent") == ["quad_0", "quad_1"] * 3
    assert venv.get_attr("copy", [1, 4]) == [0, 2]
    assert venv.get_attr("cfg", 0)[0].n_vehicles == 2 and venv.render_mode is None
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")
    venv.set_attr("custom", 3)
    assert venv.get_attr("custom") == [3] * 6
    with pytest.raises(ValueError, match="share"):
        venv.set_attr("custom", 4, indices=[0])
    with pytest.raises(ValueError):
        venv.set_attr("agent", "x")
    states = venv.env_method("state", indices=[0, 5])
    assert len(states) == 2 and states[0].shape == (3, venv.vec.single_state_space.shape[0])
    assert venv.env_is_wrapped(object) == [False] * 6
    assert venv.seed(10) == [10, 10, 11, 11, 12, 12]
    with pytest.raises(ValueError, match="shape"):
        venv.step_async(np.zeros((5, 2)))
    rng = np.random.default_rng(1)
    for t in range(h):
        venv.step_async(rng.uniform(-1, 1, (6, 2)).astype(np.float32))
        obs, rew, dones, infos = venv.step_wait()
        assert obs.shape == (6, D) and obs.dtype == np.float32
        assert rew.shape == (6,) and rew.dtype == np.float32
        assert dones.shape == (6,) and dones.dtype == np.bool_
        assert len(infos) == 6 and all(isinstance(d, dict) for d in infos)
        assert dones.all() == (t == h - 1) and dones.any() == (t == h - 1)
    for j, d in enumerate(infos):  # the horizon: truncated, with the last observation kept
        assert d["TimeLimit.truncated"] is True and d["terminal_observation"].shape == (D,)
        assert d["episode"]["l"] == h
        t_slice = venv.vec.observation_layout["time"]
        assert d["terminal_observation"][t_slice][0] == pytest.approx(1.0)
        assert obs[j, t_slice][0] == 0.0  # the new episode's first observation
    # the auto-resets above continued the generators; seed(10) applies to this explicit reset
    obs = venv.reset()
    single = marl_sampling.make(TD, **{**CONFIGS[TD], "horizon": h})
    o, _ = single.reset(seed=11)
    np.testing.assert_array_equal(obs[2], o["quad_0"])  # copy 1 -> seed 10 + 1
    with pytest.raises(ValueError, match="options"):
        venv.set_options({"x": 1})
        venv.reset()
    venv.close()


def test_sb3_vecenv_replays_the_single_env():
    from marl_sampling.integrations.sb3 import make_vec_env

    config = CONFIGS[TD]
    venv = make_vec_env(TD, 2, seed=21, **config)
    first = venv.reset()
    rng = np.random.default_rng(3)
    T = 12
    actions = rng.uniform(-1, 1, (T, 4, 2)).astype(np.float32)
    got_obs, got_rew = [first], []
    for a in actions:
        obs, rew, _, _ = venv.step(a)
        got_obs.append(obs)
        got_rew.append(rew)
    got_obs, got_rew = np.array(got_obs), np.array(got_rew)
    for copy, seed in ((0, 21), (1, 22)):
        sl = slice(2 * copy, 2 * copy + 2)
        obs, rew, _ = single_episode(TD, config, seed, actions[:, sl])
        np.testing.assert_array_equal(got_obs[:, sl], obs)
        np.testing.assert_array_equal(got_rew[:, sl], rew.astype(np.float32))


def test_sb3_agents_that_leave_report_done_once_then_pad_until_the_copy_ends():
    from marl_sampling.integrations.sb3 import make_vec_env

    config = CONFIGS[PF]
    h = config["horizon"]
    venv = make_vec_env(PF, 2, seed=3, **config)
    obs = venv.reset()
    layout = venv.vec.observation_layout
    rows = []
    for _ in range(h + 2):
        a = steer(obs.reshape(2, 2, -1), layout).reshape(4, 2)
        obs, rew, dones, infos = venv.step(a)
        rows.append((obs, rew, dones, infos))
    dones = np.array([r[2] for r in rows])  # (T, 4); sub-env 2 * copy + agent
    for j in (0, 2):  # agent 0 of each copy: done when it reaches its goal, again at the end
        steps = np.flatnonzero(dones[:, j])
        assert len(steps) == 2 and steps[0] < h - 1 and steps[1] == h - 1
        t = steps[0]
        info = rows[t][3][j]
        assert info["reached"] is True and info["TimeLimit.truncated"] is False
        assert np.abs(info["terminal_observation"]).sum() > 0 and "episode" in info
        assert info["episode"]["l"] == t + 1
        paid = sum(float(rows[k][1][j]) for k in range(t + 1))
        assert info["episode"]["r"] == pytest.approx(paid, rel=1e-5)
        for k in range(t, h - 1):  # padding: zeros observation, zero reward, not done
            assert (rows[k][0][j] == 0).all()
        for k in range(t + 1, h):
            assert rows[k][1][j] == 0.0
        end = rows[h - 1][3][j]
        assert (end["terminal_observation"] == 0).all() and end["TimeLimit.truncated"] is False
        assert "episode" not in end
        assert np.abs(rows[h - 1][0][j]).sum() > 0  # the new episode's first observation
    for j in (1, 3):  # agent 1 flies on until the horizon: one done, truncated
        assert np.flatnonzero(dones[:, j]).tolist() == [h - 1]
        end = rows[h - 1][3][j]
        assert end["TimeLimit.truncated"] is True and end["episode"]["l"] == h


@pytest.mark.slow
def test_sb3_ppo_trains_on_the_vecenv():
    from stable_baselines3 import PPO

    from marl_sampling.integrations.sb3 import make_vec_env

    venv = make_vec_env(TD, 2, seed=0, **{**CONFIGS[TD], "n_vehicles": 4, "horizon": 30})
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, seed=0, device="cpu")
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=300)
    assert model.num_timesteps >= 300
    assert any(not (p == q).all() for p, q in zip(before, model.policy.parameters()))
    assert len(model.ep_info_buffer) > 0 and all(e["l"] == 30 for e in model.ep_info_buffer)


# layering --------------------------------------------------------------------------------------


def test_marl_sampling_imports_no_learning_framework():
    code = (
        "import sys, marl_sampling, marl_sampling.integrations\n"
        "from marl_sampling.envs.vector import make_vec\n"
        "make_vec('target_detection_v0', 2, n_vehicles=2, grid_n=10)\n"
        "bad = [m for m in ('torch', 'torchrl', 'tensordict', 'benchmarl', 'stable_baselines3')"
        " if m in sys.modules]\n"
        "print(bad); sys.exit(1 if bad else 0)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr[-2000:]


def test_only_the_integrations_import_frameworks():
    import pathlib
    import re

    root = pathlib.Path(marl_sampling.__file__).parent
    pattern = re.compile(r"^\s*(from|import)\s+(torch|torchrl|tensordict|benchmarl|"
                         r"stable_baselines3|supersuit)\b", re.M)  # fmt: skip
    offenders = [
        str(p.relative_to(root))
        for p in root.rglob("*.py")
        if p.parent.name != "integrations" and pattern.search(p.read_text())
    ]
    assert offenders == []
    inside = {p.name for p in (root / "integrations").glob("*.py") if pattern.search(p.read_text())}
    assert inside == {"torchrl.py", "benchmarl.py", "sb3.py"}


@pytest.mark.slow
def test_train_ppo_vectorises_team_envs_with_the_adapter_or_supersuit(tmp_path, capsys):
    from marl_sampling.integrations.sb3 import TeamSB3VecEnv
    from train import ppo

    args = ppo.parse_args(["--env", TD, "--n-envs", "2", "--seed", "6"])
    assert args.vectorise == "team"
    vec = ppo.make_vec(args, "parallel", CONFIGS[TD])
    assert isinstance(vec, TeamSB3VecEnv) and vec.num_envs == 4
    obs = vec.reset()  # the seed reaches the first reset: copy 1 is seed 7
    single = marl_sampling.make(TD, **CONFIGS[TD])
    o, _ = single.reset(seed=7)
    np.testing.assert_array_equal(obs[3], o["quad_1"])
    args = ppo.parse_args(["--env", TD, "--n-envs", "2", "--vectorise", "supersuit"])
    vec = ppo.make_vec(args, "parallel", CONFIGS[TD])
    assert not isinstance(vec, TeamSB3VecEnv) and vec.num_envs == 4
    assert vec.reset().shape == (4, single.observation_space("quad_0").shape[0])
    vec.close()
    assert ppo.main(["--vectorise", "bogus", "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    assert "vectorise must be one of" in capsys.readouterr().err


def test_adapters_refuse_single_agent_envs_and_wrong_autoreset_modes():
    from marl_sampling.envs.vector import make_vec
    from marl_sampling.integrations.sb3 import TeamSB3VecEnv, make_vec_env
    from marl_sampling.integrations.torchrl import TeamTorchRLEnv, make_env

    for make in (make_env, make_vec_env):
        with pytest.raises(ValueError, match="single-agent"):
            make("quadrotor_wind_v0", 2)
    with pytest.raises(ValueError, match="disabled"):
        TeamTorchRLEnv(make_vec(TD, 2, autoreset_mode="same_step", **CONFIGS[TD]))
    with pytest.raises(ValueError, match="same_step"):
        TeamSB3VecEnv(make_vec(TD, 2, autoreset_mode="disabled", **CONFIGS[TD]))
