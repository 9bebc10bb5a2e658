"""train.benchmarl: BenchMARL's MAPPO / IPPO / MASAC / ISAC on the batched TorchRL env (critics
on the global state where the algorithm has one), logs, marl-eval JSON, checkpoints that resume,
the export the runner loads without torch (checked against the TorchRL actor's actions), and
the periodic evaluation on the target scenario's episodes. Tiny budgets: N = 2, 30-step
episodes, a few hundred frames."""

import json

import numpy as np
import pytest

import marl_sampling
from eval.leaderboard import run
from eval.leaderboard.policies import PolicyLoadError, load_policy_dir, read_manifest

TD = "target_detection_v0"
CONFIG = {"n_vehicles": 2, "horizon": 30, "grid_n": 20}
FLAGS = ["--task", TD, "--config", *[f"{k}={v}" for k, v in CONFIG.items()],
         "--n-envs", "4", "--frames-per-batch", "120", "--minibatch-size", "60",
         "--minibatch-iters", "2", "--optimizer-steps", "2", "--train-batch-size", "32",
         "--memory-size", "1000", "--hidden", "32", "32", "--eval-every", "120",
         "--eval-scenario", "td-smoke", "--eval-episodes", "1", "--no-progress"]  # fmt: skip


def experiment(algo, tmp_path, task_extra=None, **over):
    """A BenchMARL experiment built as train.benchmarl builds it (not run); ``task_extra``:
    more task config (the normalisers)."""
    from benchmarl.experiment import Experiment

    from marl_sampling.integrations.benchmarl import MarlSamplingTask
    from train import benchmarl as tb

    args = tb.parse_args(["--algorithm", algo, *FLAGS, "--out", str(tmp_path)])
    args = tb.dataclasses.replace(args, **over)
    task = MarlSamplingTask.TARGET_DETECTION_V0.get_task({**CONFIG, **(task_extra or {})})
    (tmp_path / "benchmarl").mkdir(parents=True, exist_ok=True)
    exp = Experiment(
        task=task,
        algorithm_config=tb.algorithm_config(algo),
        model_config=tb.model_config(args),
        seed=0,
        config=tb.experiment_config(args, tmp_path / "benchmarl"),
    )
    return exp, args


@pytest.mark.parametrize("algo", ["mappo", "ippo", "masac", "isac"])
def test_critics_read_the_global_state_and_the_exported_actor_matches_torchrl(tmp_path, algo):
    """MAPPO's critic and MASAC's Q-function read the global ``state``, IPPO's and ISAC's each
    agent's observation; the NumPy actor of the export gives the TorchRL actor's deterministic
    actions to 1e-6 on observations recorded from a rollout."""
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from train import benchmarl as tb

    torch.manual_seed(1)
    exp, args = experiment(algo, tmp_path)
    loss = exp.losses["agents"]
    critic = loss.critic_network if algo in tb.ON_POLICY else loss.qvalue_network
    keys = set(critic.in_keys)
    if algo in ("mappo", "masac"):
        assert "state" in keys and ("agents", "observation") not in keys
    else:
        assert "state" not in keys and ("agents", "observation") in keys
    if algo in ("masac", "isac"):
        assert ("agents", "action") in keys
    policy = exp.group_policies["agents"]
    with torch.no_grad():  # larger weights than the initialisation: saturating, varied actions
        for p in policy.parameters():
            p.mul_(3.0)
    env = exp.test_env
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        rollout = env.rollout(12, policy=policy, break_when_any_done=False)
        obs = rollout["agents", "observation"].reshape(
            -1, rollout["agents", "observation"].shape[-1]
        )
        td = rollout.reshape(-1).select(("agents", "observation")).clone()
        expect = policy(td)["agents", "action"].reshape(-1, 2).numpy()
    tb.export(exp, tmp_path / "pol", args, CONFIG)
    manifest = json.loads((tmp_path / "pol" / "manifest.json").read_text())
    assert manifest["algo"] == algo and manifest["config"] == CONFIG
    assert manifest["architecture"] == {"type": "mlp", "hidden": [32, 32], "activation": "tanh",
                                        "output": "tanh_scale"}  # fmt: skip
    assert manifest["training"]["trainer"] == "train.benchmarl"
    assert manifest["training"]["args"]["algorithm"] == algo
    assert read_manifest(tmp_path / "pol").algo == algo  # the loader's schema knows it
    single = marl_sampling.make(TD, **CONFIG)
    np_policy = load_policy_dir(tmp_path / "pol", single)
    got = np_policy.forward(obs.numpy())
    assert expect.std() > 0.2 and np.abs(expect).max() > 0.9  # not a trivial comparison
    np.testing.assert_allclose(got, expect, rtol=0, atol=1e-6)
    acts = np_policy.act({a: obs[i].numpy() for i, a in enumerate(single.possible_agents)})
    np.testing.assert_allclose(np.stack(list(acts.values())), expect[:2], atol=1e-6)


def test_the_normalisers_transform_the_envs_and_the_export_carries_the_observation_stats(
    tmp_path,
):
    """ObservationNorm gives (obs - loc) / scale to BenchMARL's envs, RewardScaling multiplies
    the agents' rewards, and the NumPy export applied to the raw observations gives the TorchRL
    actor's actions on the normalised ones; the manifest records the normalisers."""
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from marl_sampling.integrations.torchrl import make_env
    from train import benchmarl as tb

    torch.manual_seed(2)
    dim = marl_sampling.make(TD, **CONFIG).observation_space("quad_0").shape[0]
    g = np.random.default_rng(0)
    loc, scale = g.normal(size=dim), g.uniform(0.05, 2.0, size=dim)
    extra = {"observation_norm": {"loc": loc.tolist(), "scale": scale.tolist()},
             "reward_scale": 3.0}  # fmt: skip
    exp, args = experiment("mappo", tmp_path, task_extra=extra)
    env = exp.test_env
    raw = make_env(TD, 1, seed=5, **CONFIG)  # the test env's copy 0, unnormalised
    policy = exp.group_policies["agents"]
    env.set_seed(5)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        td = env.rollout(6, policy=policy, break_when_any_done=False)
        raw_td = raw.reset()
        raw_obs, raw_rew = [], []
        for t in range(6):
            raw_obs.append(raw_td["agents", "observation"][0].numpy().astype(np.float64))
            raw_td["agents", "action"] = td[0, t]["agents", "action"].unsqueeze(0)
            raw_td = raw.step(raw_td)
            raw_rew.append(raw_td["next", "agents", "reward"][0].numpy())
            raw_td = raw_td["next"]
    obs0 = td[0]["agents", "observation"].numpy()
    np.testing.assert_allclose(obs0, (np.stack(raw_obs) - loc) / scale, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(td[0]["next", "agents", "reward"].numpy(), 3.0 * np.stack(raw_rew),
                               rtol=1e-6)  # fmt: skip
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        expect = td[0]["agents", "action"].numpy().reshape(-1, 2)
    tb.export(exp, tmp_path / "pol", args, CONFIG)
    record = json.loads((tmp_path / "pol" / "manifest.json").read_text())["training"]
    assert record["normalisation"]["observation"] == "torchrl.envs.ObservationNorm"
    np_policy = load_policy_dir(tmp_path / "pol", marl_sampling.make(TD, **CONFIG))
    np.testing.assert_allclose(np_policy.obs_mean, loc, rtol=1e-6)
    got = np_policy.forward(np.stack(raw_obs).reshape(-1, dim))
    assert np.abs(expect).max() > 0.05  # a real comparison
    np.testing.assert_allclose(got, expect, rtol=0, atol=1e-5)


def test_normalisers_are_measured_once_and_advantage_normalisation_is_the_losss_flag(tmp_path):
    """The statistics come from random rollouts of the training env (scales floored at
    NORM_MIN_STD, the return scale 1 / std of the discounted returns), are written to
    normalisation.json and read back, not remeasured, by a resumed run; ``--advantage-norm``
    sets TorchRL's ``normalize_advantage`` of the PPO loss."""
    from train import benchmarl as tb

    args = tb.parse_args(["--algorithm", "mappo", *FLAGS, "--out", str(tmp_path),
                          "--norm-steps", "10"])  # fmt: skip
    entries = tb.normalisers(args, tmp_path, CONFIG, {})
    stats = json.loads((tmp_path / "normalisation.json").read_text())
    assert stats["random_steps"] == 10 and stats["copies"] == tb.NORM_COPIES
    scale = np.array(entries["observation_norm"]["scale"])
    assert scale.min() >= tb.NORM_MIN_STD and (scale == tb.NORM_MIN_STD).any()  # constants
    assert (scale > 2 * tb.NORM_MIN_STD).sum() > 10  # the crop, positions, time vary
    assert entries["reward_scale"] == pytest.approx(1.0 / stats["return_std"])
    stats["reward_scale"] = 123.0  # a resumed run reads the file back
    (tmp_path / "normalisation.json").write_text(json.dumps(stats))
    assert tb.normalisers(args, tmp_path, CONFIG, {})["reward_scale"] == 123.0
    off = tb.dataclasses.replace(args, obs_norm=False, return_norm=False)
    assert tb.normalisers(off, tmp_path / "none", CONFIG, {}) == {}
    exp, _ = experiment("mappo", tmp_path / "exp")
    assert exp.losses["agents"].normalize_advantage is False  # BenchMARL's own setting
    tb.set_advantage_normalisation(exp, True)
    assert exp.losses["agents"].normalize_advantage is True


@pytest.mark.slow
def test_mappo_trains_logs_checkpoints_resumes_and_the_runner_loads_it(tmp_path, capsys):
    from train import benchmarl as tb

    out = tmp_path / "run"
    assert tb.main(["--algorithm", "mappo", *FLAGS, "--frames", "240", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "to 240 frames (480 agent-steps)" in printed and "eval on td-smoke" in printed
    folder = next((out / "benchmarl").iterdir())
    scalars = {p.stem for p in folder.rglob("*.csv")}  # BenchMARL's CSV logger
    assert {"collection_reward_reward_mean", "timers_collection_time",
            "eval_primary_metric", "eval_ci_low"} <= scalars  # fmt: skip
    assert any(folder.rglob("events.out.tfevents.*"))  # TensorBoard
    marl_eval = json.loads((folder / f"{folder.name}.json").read_text())  # marl-eval's layout
    runs = marl_eval["marl_sampling"][TD]["mappo"]
    steps = runs["seed_0"]
    assert "absolute_metrics" in steps and [steps[f"step_{i}"]["step_count"] for i in (1, 2)] == [
        120, 240]  # fmt: skip
    assert len(steps["step_2"]["return"]) == 2  # --benchmarl-eval-episodes 2
    ckpts = sorted(p.name for p in (folder / "checkpoints").glob("*.pt"))
    assert ckpts == ["checkpoint_120.pt", "checkpoint_240.pt"]
    curve = json.loads((out / "training_curve.json").read_text())
    assert curve["timesteps"] == [240, 480]  # agent-steps: frames * N
    assert curve["scenario"] == "td-smoke" and curve["eval_seeds"] == [0]
    assert curve["eval_config"] == {"horizon": 300, "n_vehicles": 4}  # the scenario's, not ours
    assert curve["baseline"] and len(curve["baseline_values"]) == 1
    assert len(curve["values"]) == 2 and all(len(v) == 1 for v in curve["values"])
    assert all(lo <= v <= hi for v, (lo, hi) in zip(curve["value"], curve["interval"]))
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["trained_frames"] == 240 and manifest["trained_timesteps"] == 480
    before = (out / "weights.safetensors").read_bytes()

    # --resume: the flags come from args.json, --frames is the new total
    assert tb.main(["--resume", "--frames", "480", "--out", str(out), "--no-progress"]) == 0
    assert "resuming from" not in capsys.readouterr().out  # --no-progress: quiet
    assert (folder / "checkpoints" / "checkpoint_480.pt").exists()
    assert len(list((out / "benchmarl").iterdir())) == 1  # the same experiment folder
    curve = json.loads((out / "training_curve.json").read_text())
    assert curve["timesteps"] == [240, 480, 720, 960]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["trained_frames"] == 480 and manifest["algo"] == "mappo"
    assert (out / "weights.safetensors").read_bytes() != before  # it trained on
    rows = next(folder.rglob("counters_total_frames.csv")).read_text().split()
    assert [int(float(r.split(",")[1])) for r in rows] == [120, 240, 360, 480]  # counters go on

    # the runner loads it as policy:DIR, no torch, and names the config change
    res = run.main(["--scenario", "td-smoke", "--policy", f"policy:{out}", "--out",
                    str(tmp_path / "r.json"), "--workers", "1"])  # fmt: skip
    err = capsys.readouterr().err
    assert res == 0 and "warning:" in err
    for name in ("n_vehicles", "horizon", "grid_n"):
        assert name in err
    assert "n_vehicles=2" in err and "n_vehicles=4" in err
    env = marl_sampling.make(TD, **CONFIG)
    assert load_policy_dir(out, env).name == f"policy:{out}"


def test_resume_without_a_run_and_bad_flags_exit_2(tmp_path, capsys):
    from train import benchmarl as tb

    assert tb.main(["--resume", "--out", str(tmp_path / "none"), "--no-progress"]) == 2
    assert "no run" in capsys.readouterr().err
    assert tb.main(["--algorithm", "qmix", "--out", str(tmp_path / "x")]) == 2
    assert "mappo" in capsys.readouterr().err
    assert tb.main(["--task", "quadrotor_wind_v0", "--out", str(tmp_path / "x")]) == 2
    assert "team env" in capsys.readouterr().err
    bad = ["--n-envs", "7", "--frames-per-batch", "120", "--out", str(tmp_path / "x")]
    assert tb.main(bad) == 2 and "multiple" in capsys.readouterr().err
    assert tb.parse_args([]).out.startswith("runs/")


def test_manifest_schema_knows_the_algorithms_and_refuses_others(tmp_path):
    from train.common import write_policy_dir

    env = marl_sampling.make(TD, **CONFIG)
    D = env.observation_space(env.possible_agents[0]).shape[0]
    arrays = {"pi.0.weight": np.zeros((4, D)), "pi.0.bias": np.zeros(4),
              "pi.1.weight": np.zeros((2, 4)), "pi.1.bias": np.zeros(2)}  # fmt: skip
    for algo in ("ppo", "sac", "mappo", "ippo", "masac", "isac", "rllib_ppo", "bc"):
        write_policy_dir(tmp_path / algo, arrays, TD, [4], {"algo": algo, "config": CONFIG})
        assert read_manifest(tmp_path / algo).algo == algo
    bad = {
        "algo": ({"algo": "qmix"}, "algo"),
        "config": ({"config": ["n_vehicles", 2]}, "config"),
        "training": ({"training": "mappo"}, "training"),
        "frames": ({"trained_frames": -1}, "trained_frames"),
    }
    for name, (extra, field) in bad.items():
        write_policy_dir(tmp_path / name, arrays, TD, [4], extra)
        with pytest.raises(PolicyLoadError, match=field):
            load_policy_dir(tmp_path / name, env)


def test_imitation_then_init_policy_starts_the_actor_from_the_clone(tmp_path, capsys):
    """train.imitate writes a runner policy (``algo: bc``) that imitates its teacher, and
    ``load_actor`` (``--init-policy``) puts it into BenchMARL's actor: the deterministic TorchRL
    actions equal the clone's NumPy ones, the loss's actor is the same, and the action std is
    the one asked for."""
    import torch
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from train import benchmarl as tb
    from train import imitate

    out = tmp_path / "bc"
    code = imitate.main(["--config", *[f"{k}={v}" for k, v in CONFIG.items()], "--copies", "2",
                         "--rounds", "2", "--epochs", "20", "--batch", "64", "--hidden", "32",
                         "32", "--out", str(out)])  # fmt: skip
    assert code == 0
    log = json.loads((out / "imitate_log.json").read_text())
    assert [r["rollout"] for r in log] == ["physics_inspired", "student"]
    assert log[-1]["mse"] < 0.5  # it fits the teacher (actions of norm ~1)
    assert read_manifest(out).algo == "bc"
    single = marl_sampling.make(TD, **CONFIG)
    clone = load_policy_dir(out, single)
    exp, args = experiment("ippo", tmp_path / "run")
    tb.load_actor(exp, out, 0.25)
    obs = np.random.default_rng(0).normal(
        0.0, 0.3, (16, single.observation_space("quad_0").shape[0])
    )
    td = TensorDict({("agents", "observation"): torch.as_tensor(obs, dtype=torch.float32)
                     .reshape(8, 2, -1)}, batch_size=[8])  # fmt: skip
    policy = exp.group_policies["agents"]
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        got = policy(td.clone())["agents", "action"].reshape(-1, 2).numpy()
        scale = policy(td.clone())["agents", "scale"].numpy()
    np.testing.assert_allclose(got, clone.forward(obs), atol=1e-5)
    np.testing.assert_allclose(scale, 0.25, rtol=1e-4)
    arrays, *_ = tb.actor_arrays(exp)
    loss_params = dict(exp.losses["agents"].actor_network_params.flatten_keys(".").items())
    assert any(torch.equal(v, torch.as_tensor(arrays["pi.0.weight"])) for v in loss_params.values())
    with pytest.raises(ValueError, match="init-policy"):
        tb.load_actor(experiment("ippo", tmp_path / "wide", hidden=[16, 16])[0], out, 0.3)


def test_the_summary_names_the_resumed_runs_algorithm(monkeypatch, capsys):
    """``--resume`` takes the algorithm from args.json: the closing line must name that one,
    not the command line's default (it said "with mappo" after resuming an IPPO run)."""
    from train import benchmarl as tb

    def fake_train(args):
        return {"out": "runs/x", "algorithm": "ippo", "frames": 10, "agent_steps": 20,
                "wall_time_s": 1.0, "collection_time": 0.5, "training_time": 0.5,
                **tb.EMPTY_CURVE}  # fmt: skip

    monkeypatch.setattr(tb, "train", fake_train)
    assert tb.main(["--resume", "--out", "runs/x", "--frames", "10"]) == 0
    assert "with ippo to 10 frames" in capsys.readouterr().out


def test_algorithm_config_overrides_the_yaml_and_refuses_unknown_keys():
    from train import benchmarl as tb

    cfg = tb.algorithm_config("mappo", ["share_param_critic=false", "entropy_coef=0.01"])
    assert cfg.share_param_critic is False and cfg.entropy_coef == 0.01
    assert tb.algorithm_config("mappo").share_param_critic is True  # the yaml's
    with pytest.raises(ValueError, match="no setting 'lambda'"):
        tb.algorithm_config("ippo", ["lambda=0.95"])
    args = tb.parse_args(["--algorithm-config", "bogus=1"])
    with pytest.raises(ValueError, match="bogus"):
        tb.check_args(args)


@pytest.mark.parametrize("warmup", [0, 120])
def test_critic_warmup_holds_the_actor_for_its_frames(tmp_path, warmup):
    """``--critic-warmup F``: the actor exported after the first batch (120 frames) is still
    the ``--init-policy`` clone when F = 120 (only the critic learned) and has moved when F = 0;
    after the warm-up the actor learns (the second batch moves it)."""
    from safetensors.numpy import load_file

    from train import benchmarl as tb
    from train import imitate

    bc = tmp_path / "bc"
    assert imitate.main(["--config", *[f"{k}={v}" for k, v in CONFIG.items()], "--copies", "1",
                         "--rounds", "1", "--epochs", "1", "--batch", "64", "--hidden", "32",
                         "32", "--out", str(bc)]) == 0  # fmt: skip
    out = tmp_path / "run"
    assert tb.main(["--algorithm", "ippo", *FLAGS, "--frames", "240", "--init-policy", str(bc),
                    "--critic-warmup", str(warmup), "--out", str(out)]) == 0  # fmt: skip
    clone = load_file(str(bc / "weights.safetensors"))
    first = load_file(str(out / "checkpoints" / "frames_120" / "weights.safetensors"))
    last = load_file(str(out / "checkpoints" / "frames_240" / "weights.safetensors"))
    same = all(np.allclose(first[k], clone[k], atol=1e-6) for k in clone)
    assert same == (warmup == 120)
    assert not all(np.allclose(last[k], first[k], atol=1e-6) for k in clone)


def test_critic_warmup_is_refused_off_policy_and_negative():
    from train import benchmarl as tb

    for flags, match in ((["--algorithm", "masac", "--critic-warmup", "10"], "on-policy|for"),
                         (["--critic-warmup", "-1"], "critic-warmup")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            tb.check_args(tb.parse_args(flags))


def test_linear_step_size_falls_from_lr_to_its_final_fraction():
    """``--lr-schedule linear``: --lr at frame 0, --lr * --lr-final at --frames and beyond, a
    straight line between; ``constant`` keeps --lr; bad values are refused."""
    from train import benchmarl as tb

    args = tb.parse_args(["--lr", "0.002", "--frames", "1000", "--lr-schedule", "linear",
                          "--lr-final", "0.25"])  # fmt: skip
    got = [tb.step_size(args, f) for f in (0, 250, 500, 1000, 5000)]
    np.testing.assert_allclose(got, [0.002, 0.002 * 0.8125, 0.002 * 0.625, 0.0005, 0.0005])
    assert tb.step_size(tb.parse_args(["--lr", "0.002"]), 700) == 0.002
    late = tb.parse_args(["--lr", "0.002", "--frames", "1000", "--lr-schedule", "linear",
                          "--lr-final", "0.25", "--lr-decay-from", "600"])  # fmt: skip
    got = [tb.step_size(late, f) for f in (0, 600, 800, 1000)]
    np.testing.assert_allclose(got, [0.002, 0.002, 0.002 * 0.625, 0.0005])
    bad = ((["--lr-schedule", "cosine"], "lr-schedule"), (["--lr-final", "1.5"], "lr-final"),
           (["--frames", "10", "--lr-decay-from", "10"], "lr-decay-from"))  # fmt: skip
    for flags, match in bad:
        with pytest.raises(ValueError, match=match):
            tb.check_args(tb.parse_args(flags))


def test_a_finished_run_carried_on_with_a_fall_to_zero_stops_learning(tmp_path):
    """A constant-rate run of one batch (120 frames), then ``--resume`` to 240 frames with
    ``--lr-schedule linear --lr-final 0 --lr-decay-from 120``: the resume takes the schedule
    from its command line, so the second batch's updates run at step size 0 (its frames are the
    budget) and the actor exported after it equals the one the first run exported."""
    from safetensors.numpy import load_file

    from train import benchmarl as tb

    out = tmp_path / "run"
    assert tb.main(["--algorithm", "ippo", *FLAGS, "--frames", "120", "--out", str(out)]) == 0
    assert tb.main(["--algorithm", "ippo", *FLAGS, "--frames", "240", "--resume",
                    "--lr-schedule", "linear", "--lr-final", "0", "--lr-decay-from", "120",
                    "--out", str(out)]) == 0  # fmt: skip
    first = load_file(str(out / "checkpoints" / "frames_120" / "weights.safetensors"))
    last = load_file(str(out / "checkpoints" / "frames_240" / "weights.safetensors"))
    assert all(np.array_equal(first[k], last[k]) for k in first)
    args = json.loads((out / "manifest.json").read_text())["training"]["args"]
    assert (args["lr_schedule"], args["lr_final"], args["lr_decay_from"]) == ("linear", 0, 120)


def test_imitation_rollouts_skip_agents_that_left_and_label_the_applied_action():
    """``train.imitate.rollout`` on ``proximity_flight_v0`` (agents leave at their goal): every
    recorded sample is an acting agent's (no zero observation of one that left), there are
    fewer samples than slots, their count is the active agent-steps, and the teachers' labels
    are actions the env applies (norm at most 1)."""
    from train import imitate

    config = {"start_x": 0.3, "start_jitter": 0.0, "horizon": 60}  # goals reached in ~25 steps
    vec = marl_sampling.make_vec("proximity_flight_v0", 2, **config)
    teachers = imitate.Teachers("potential_field", "proximity_flight_v0", config, 2)
    X, Y, ret, caps = imitate.rollout(vec, teachers, None, seed=3)
    # the same episodes again (a deterministic teacher), counting the acting agents
    obs, _ = vec.reset(seed=3)
    teachers.reset(np.ones(2, bool))
    active = 0
    for _ in range(config["horizon"]):
        active += int(vec.active.sum())
        obs, _, _, _, info = vec.step(teachers(obs, vec.active))
        teachers.reset(info.get("_final_obs", np.zeros(2, bool)))
    assert len(X) == len(Y) == active < 2 * 3 * config["horizon"]
    assert np.all(np.abs(X).sum(axis=1) > 0)
    assert np.all(np.hypot(Y[:, 0], Y[:, 1]) <= 1.0 + 1e-9)
    assert caps is None and ret.shape == (2,) and np.all(np.isfinite(ret))


def test_imitation_action_noise_perturbs_the_rollout_not_the_labels():
    """``rollout(noise=...)`` (DART): the executed actions carry the noise, so the visited
    observations leave the noiseless episode's, while every label is still the teacher's
    action on the observation it was recorded with; the same seed gives the same samples."""
    from train import imitate

    config = {"horizon": 40}
    vec = marl_sampling.make_vec("proximity_flight_v0", 2, **config)
    teachers = imitate.Teachers("potential_field", "proximity_flight_v0", config, 2)
    X0, Y0, _, _ = imitate.rollout(vec, teachers, None, seed=5)
    X1, Y1, _, _ = imitate.rollout(vec, teachers, None, seed=5, noise=0.3)
    X2, Y2, _, _ = imitate.rollout(vec, teachers, None, seed=5, noise=0.3)
    np.testing.assert_array_equal(X1, X2)
    np.testing.assert_array_equal(Y1, Y2)
    n = min(len(X0), len(X1))
    assert not np.allclose(X0[:n], X1[:n])
    import baselines

    single = marl_sampling.make("proximity_flight_v0", **config)
    teacher = baselines.make("potential_field", single)
    want = np.stack([teacher.act({"quad_0": x})["quad_0"] for x in X1])
    np.testing.assert_allclose(Y1, want, atol=1e-6)


def test_imitation_teacher_kwargs_reach_the_teacher_and_bad_ones_are_refused(tmp_path):
    from train import imitate

    teachers = imitate.Teachers("potential_field", "proximity_flight_v0", {}, 2, {"k_w": 3.0})
    assert all(p.k_w == 3.0 for p in teachers.policies)
    for flags, match in ((["--teacher-kwargs", "[1]"], "JSON object"),
                         (["--teacher-kwargs", "{"], "JSON object"),
                         (["--action-noise", "-0.1"], "action-noise")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            argv = ["--task", "proximity_flight_v0", "--teacher", "potential_field",
                    "--out", str(tmp_path), *flags]  # fmt: skip
            imitate.train(imitate.common.parse_args(imitate.Args, "x", "", argv))


def test_an_ensemble_merges_into_one_mlp_that_computes_the_mean_pre_tanh_output():
    """``merged_arrays`` of K nets is one MLP (the runner's ``pi.i`` arrays: first layers
    stacked, hidden block-diagonal, last side by side over K) whose NumPy forward pass on raw
    inputs is tanh(mean_k z_k((x - mean) / std)); K = 1 is the net itself."""
    import torch

    from train import imitate

    torch.manual_seed(0)
    g = np.random.default_rng(1)
    D, A = 7, 2
    nets = [torch.nn.Sequential(torch.nn.Linear(D, 5), torch.nn.Tanh(), torch.nn.Linear(5, 4),
                                torch.nn.Tanh(), torch.nn.Linear(4, A)).double()
            for _ in range(3)]  # fmt: skip
    mean, std = g.normal(size=D), g.uniform(0.5, 2.0, D)
    x = g.normal(size=(11, D))
    with torch.no_grad():
        z = [net(torch.as_tensor((x - mean) / std)).numpy() for net in nets]
    for k in (1, 3):
        arrays = imitate.merged_arrays(nets[:k], mean, std)
        assert arrays["pi.1.weight"].shape == (4 * k, 5 * k)
        h = x
        for i in range(3):
            h = h @ arrays[f"pi.{i}.weight"].T + arrays[f"pi.{i}.bias"]
            if i < 2:
                h = np.tanh(h)
        np.testing.assert_allclose(np.tanh(h), np.tanh(np.mean(z[:k], axis=0)), atol=1e-12)


def test_near_weights_weigh_the_samples_with_a_real_teammate_close_by():
    """``near_weights``: weight w where a real (mask 1) observed teammate is within the
    distance, 1 elsewhere (a padded slot at zero offset does not count); w = 1 is unweighted
    for any env, and w != 1 is refused off ``proximity_flight_v0``."""
    from train import imitate

    vec = marl_sampling.make_vec("proximity_flight_v0", 1)
    lay, hw = vec.observation_layout, vec.cfg.half_width
    X = np.zeros((3, vec.single_observation_space.shape[0]))
    nb = lay["neighbours"].start  # (dx, dy) x 2, then 2 masks
    X[0, nb : nb + 2] = (0.6 / hw, 0.0)  # 0.6 m away, real
    X[0, nb + 4] = 1.0
    X[1, nb : nb + 2] = (1.5 / hw, 0.0)  # 1.5 m away, real
    X[1, nb + 4] = 1.0
    X[2, nb + 2 : nb + 4] = 0.0  # the second slot at zero offset, but padded (mask 0)
    np.testing.assert_array_equal(imitate.near_weights(X, vec, 5.0, 1.0), [5.0, 1.0, 1.0])
    np.testing.assert_array_equal(imitate.near_weights(X, vec, 5.0, 2.0), [5.0, 5.0, 1.0])
    np.testing.assert_array_equal(imitate.near_weights(X, vec, 1.0, 1.0), [1.0, 1.0, 1.0])
    td = marl_sampling.make_vec("target_detection_v0", 1)
    with pytest.raises(ValueError, match="near-weight"):
        imitate.near_weights(np.zeros((1, td.single_observation_space.shape[0])), td, 5.0, 1.0)


def test_the_oracle_observations_put_the_mass_on_the_true_sources_cell():
    """``oracle_observations``: each agent's crop holds mass 1 at the cell of the upper
    vehicle's true position (the planner's candidate there is within half a cell of it) or
    nothing when that cell is outside the crop; every other entry is the observation's; a
    rollout with ``oracle`` is refused off ``proximity_flight_v0``."""
    from train import imitate

    vec = marl_sampling.make_vec("proximity_flight_v0", 4)
    obs, _ = vec.reset(seed=11)
    for _ in range(120):  # fly towards the goals so that some crops hold the source
        obs, *_ = vec.step(np.tile([1.0, 0.0], (4, 3, 1)))
    cfg, lay = vec.cfg, vec.observation_layout
    got = imitate.oracle_observations(obs, vec.state(), cfg, lay)
    keep = np.ones(obs.shape[-1], bool)
    keep[lay["posterior"]] = False
    np.testing.assert_array_equal(got[..., keep], obs[..., keep].astype(np.float64))
    src = vec.state()[:, :2].astype(np.float64) * cfg.half_width
    half, seen = cfg.crop // 2, 0
    for b in range(4):
        for n in range(3):
            crop = got[b, n, lay["posterior"]].reshape(cfg.crop, cfg.crop)
            pos = obs[b, n, lay["position"]].astype(np.float64) * cfg.half_width
            cell = np.clip(np.rint((pos - cfg.grid_start) / cfg.grid_spacing), 0, cfg.grid_n - 1)
            centre = cfg.grid_start + cell * cfg.grid_spacing
            if crop.sum() == 0:
                assert np.abs(src[b] - centre).max() > (half - 0.5) * cfg.grid_spacing
                continue
            seen += 1
            assert crop.sum() == 1.0 and crop.max() == 1.0
            i, j = np.unravel_index(np.argmax(crop), crop.shape)
            cand = centre + (np.array([i, j]) - half) * cfg.grid_spacing
            assert np.abs(cand - src[b]).max() <= 0.5 * cfg.grid_spacing + 1e-6
    assert seen > 0
    td = marl_sampling.make_vec("target_detection_v0", 1, horizon=5)
    teachers = imitate.Teachers("physics_inspired", "target_detection_v0", {"horizon": 5}, 1)
    with pytest.raises(ValueError, match="oracle"):
        imitate.rollout(td, teachers, None, seed=0, oracle=True)
