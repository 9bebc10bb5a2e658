"""train/: the training script end to end with a tiny budget (PPO on a PettingZoo env, PPO and
SAC on a Gymnasium env), and its export checked against SB3's own deterministic actions."""

import json
import subprocess
import sys

import numpy as np
import pytest

import marl_sampling
from eval.leaderboard import run
from eval.leaderboard.policies import load_policy_dir
from eval.leaderboard.suites import get_scenario


@pytest.mark.slow
def test_ppo_trains_exports_and_the_runner_loads_it(tmp_path):
    out = tmp_path / "ppo"
    cmd = [
        sys.executable,
        "-m",
        "train.ppo",
        "--env",
        "target_detection_v0",
        "--config",
        "n_vehicles=4",
        "horizon=300",
        "--timesteps",
        "2048",
        "--n-steps",
        "128",
        "--batch-size",
        "128",
        "--eval-every",
        "1024",
        "--n-envs",
        "1",
        "--eval-episodes",
        "2",
        "--eval-scenario",
        "td-smoke",
        "--out",
        str(out),
        "--no-progress",
        "--verbose",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["format"] == "marl_sampling-policy" and manifest["trained_timesteps"] >= 2048
    assert manifest["algo"] == "ppo" and manifest["config"] == {"n_vehicles": 4, "horizon": 300}
    assert manifest["training"]["vectorise"] == "team" and manifest["training"]["n_steps"] == 128
    curve = json.loads((out / "training_curve.json").read_text())
    assert curve["timesteps"] == sorted(set(curve["timesteps"])) and len(curve["timesteps"]) >= 2
    assert curve["baseline"] in ("physics_inspired", "lawnmower")
    # the target scenario's first seeds and its config; the baseline on the same episodes
    assert curve["scenario"] == "td-smoke" and curve["eval_seeds"] == [0, 1]
    assert curve["eval_config"] == {"horizon": 300, "n_vehicles": 4}
    assert len(curve["baseline_values"]) == 2
    assert curve["baseline_value"] == pytest.approx(np.mean(curve["baseline_values"]))
    b = curve["baseline_interval"]
    assert b["ci_low"] <= curve["baseline_value"] <= b["ci_high"]
    assert all(len(v) == 2 for v in curve["values"]) and len(curve["interval"]) == len(
        curve["value"]
    )
    # multi-agent runs log the agents' episode returns (one copy of 4 agents: each agent's
    # first 300-step episode ends before the last evaluation, at 2048 steps)
    assert curve["ep_rew_mean"][-1] is not None and np.isfinite(curve["ep_rew_mean"][-1])
    assert "ep_rew_mean" in proc.stdout and "eval on td-smoke (2 seeds)" in proc.stdout
    assert (out / "checkpoints").is_dir() and any((out / "tb").iterdir())
    tags = tensorboard_tags(out / "tb")
    assert {"rollout/ep_rew_mean", "eval/primary_metric", "eval/ci_low"} <= tags
    res = run.run("td-smoke", f"policy:{out}", tmp_path / "r.json", workers=1, progress=False)
    assert len(res["episodes"]) == 2
    # trained in td-smoke's config: the runner has nothing to warn about
    assert run.config_mismatch(get_scenario("td-smoke"), f"policy:{out}") == ""


def tensorboard_tags(folder) -> set:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags = set()
    for events in folder.rglob("events.out.tfevents.*"):
        acc = EventAccumulator(str(events))
        acc.Reload()
        tags |= set(acc.Tags()["scalars"])
    return tags


# proximity_flight_v0 with agents that reach their goal within the first steps
PF_LEAVE = ["n_vehicles=2", "horizon=40", "start_x=0.3", "start_jitter=0.0",
            "lane_half_width=0.6", "goal_radius=0.5"]  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("vectorise", ["team", "supersuit"])
def test_ppo_trains_on_proximity_flight_where_agents_leave(tmp_path, vectorise):
    """SuperSuit's vector env failed as soon as an agent left ("MarkovVectorEnv does not support
    environments with varying numbers of active agents"); both vectorisations train, and their
    episode returns count each agent's own episodes, never the padding after it left."""
    from train import common, ppo

    config = common.parse_overrides(PF_LEAVE)
    args = ppo.Args(env="proximity_flight_v0", config=PF_LEAVE, timesteps=256, n_envs=2,
                    n_steps=64, batch_size=64, n_epochs=1, vectorise=vectorise,
                    evaluate=False, out=str(tmp_path / vectorise), progress=False)  # fmt: skip
    vec = ppo.make_vec(args, "parallel", config)
    vec.seed(3)
    obs = vec.reset()
    import marl_sampling

    goal = marl_sampling.make_vec("proximity_flight_v0", 1, **config).observation_layout["goal"]
    episodes = []
    for _ in range(41):  # the 40-step horizon and one step more
        d = obs[:, goal]
        action = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
        action[1::2] *= -1.0  # agent 0 of each copy flies to its goal, agent 1 away from it
        obs, rew, dones, infos = vec.step(action.astype(np.float32))
        episodes += [(j % 2, i["episode"]) for j, i in enumerate(infos) if "episode" in i]
    # agent 0 left mid-episode while agent 1 flew on: the case SuperSuit failed on
    first = [e["l"] for a, e in episodes if a == 0]
    assert len(first) == 2 and max(first) < 40, episodes
    # one episode per agent, never one for the padding after agent 0 left (return exactly 0)
    assert len(episodes) == vec.num_envs and all(e["r"] != 0.0 for _, e in episodes), episodes
    vec.close()
    result = ppo.train(args)
    assert result["timesteps"] >= 256 and np.isfinite(result["ep_rew_mean"])
    assert result["collect_s"] > 0 and result["update_s"] > 0


@pytest.mark.slow
def test_training_figure_draws_the_current_best_baseline(tmp_path):
    """The figure recomputes the baseline on the curve's seeds; the recorded one is kept apart."""
    from eval.reproduce.figures.training import training
    from train.common import baseline_score

    policy = tmp_path / "policies" / "tiny"
    policy.mkdir(parents=True)
    config = {"n_vehicles": 2, "horizon": 60}
    manifest = {"env_id": "target_detection_v0", "config": config}
    (policy / "manifest.json").write_text(json.dumps(manifest))
    curve = {
        "baseline": "lawnmower",
        "baseline_value": 123.0,  # not what the current baselines give
        "eval_seeds": [3, 4],
        "timesteps": [10, 20],
        "value": [0.5, 1.0],
    }
    (policy / "training_curve.json").write_text(json.dumps(curve))
    merits = training(tmp_path, root=str(tmp_path / "policies"))
    assert (tmp_path / "training.png").stat().st_size > 0
    _, now = baseline_score("target_detection_v0", config, [3, 4])
    assert merits["tiny_baseline"] == pytest.approx(now)
    assert merits["tiny_baseline_at_training"] == 123.0 and merits["tiny_final"] == 1.0


def test_bad_overrides_exit_2(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "train.ppo", "--config", "nonsense", "--out", str(tmp_path / "x")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2 and "key=value" in proc.stderr


def train_cli(*args, timeout=300):
    cmd = [sys.executable, "-m", "train.ppo", *map(str, args), "--no-progress"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("algo", "output", "extra"),
    [
        ("ppo", "clip", ["--n-steps", "256", "--batch-size", "128"]),
        ("sac", "tanh_scale", ["--batch-size", "64", "--learning-starts", "200"]),
    ],
)
def test_gymnasium_env_trains_exports_and_the_runner_loads_it(tmp_path, algo, output, extra):
    out = tmp_path / algo
    proc = train_cli(
        "--env", "quadrotor_wind_v0", "--algo", algo, "--config", "horizon=100",
        "--timesteps", 1024, "--eval-every", 512, "--eval-episodes", 1,
        "--hidden", 32, 32, "--out", out, *extra,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["algo"] == algo and manifest["env_id"] == "quadrotor_wind_v0"
    arch = manifest["architecture"]
    assert arch["output"] == output and arch["hidden"] == [32, 32]
    assert arch["activation"] == ("tanh" if algo == "ppo" else "relu")
    assert manifest["trained_timesteps"] >= 1024 and manifest["config"] == {"horizon": 100}
    curve = json.loads((out / "training_curve.json").read_text())
    assert curve["timesteps"] == sorted(set(curve["timesteps"])) and len(curve["timesteps"]) >= 2
    assert np.all(np.isfinite(curve["value"])) and curve["baseline"].startswith("fl_")
    assert (out / "checkpoints").is_dir() and any((out / "tb").iterdir())
    res = run.run(
        "quadrotor-smoke", f"policy:{out}", tmp_path / "r.json", workers=1, progress=False
    )
    assert len(res["episodes"]) == 2


@pytest.mark.parametrize("algo", ["ppo", "sac"])
@pytest.mark.parametrize("rescaled", [False, True])
def test_numpy_policy_matches_sb3_predict(tmp_path, algo, rescaled):
    """The reference check of the export: MLPPolicy's action is SB3's deterministic action."""
    import gymnasium
    from stable_baselines3 import PPO, SAC

    from train.ppo import export_policy

    env = marl_sampling.make("quadrotor_wind_v0", horizon=50)
    if rescaled:  # an asymmetric Box: exercises the clip / rescale to [low, high]
        low = np.array([0.0, -2.0, 0.5, -1.0], np.float32)
        high = low + np.array([1.0, 5.0, 1.0, 1.5], np.float32)
        env = gymnasium.wrappers.RescaleAction(env, low, high)
    cls = {"ppo": PPO, "sac": SAC}[algo]
    model = cls("MlpPolicy", env, seed=0, policy_kwargs={"net_arch": [32, 16]}, device="cpu")
    export_policy(model, tmp_path / "pol", "quadrotor_wind_v0")
    policy = load_policy_dir(tmp_path / "pol", env)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    batch = [obs] + [rng.normal(0.0, 2.0, obs.shape).astype(np.float32) for _ in range(20)]
    for o in batch:
        expect, _ = model.predict(o, deterministic=True)
        got = policy.act(o)
        assert got.shape == env.action_space.shape and got.dtype == np.float32
        np.testing.assert_allclose(got, expect, rtol=1e-5, atol=1e-5)


def test_sac_on_a_parallel_env_exits_2(tmp_path):
    proc = train_cli("--env", "target_detection_v0", "--algo", "sac", "--out", tmp_path / "x")
    assert proc.returncode == 2
    assert "sac" in proc.stderr and "single-agent" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_unknown_algo_exits_2(tmp_path):
    proc = train_cli("--env", "quadrotor_wind_v0", "--algo", "td3", "--out", tmp_path / "x")
    assert proc.returncode == 2 and "algo" in proc.stderr and "td3" in proc.stderr


def test_default_out_is_outside_policies_and_the_sb3_adapter_sets_one_torch_thread():
    import torch

    from marl_sampling.integrations.sb3 import make_vec_env
    from train import ppo, rllib

    assert ppo.parse_args([]).out.startswith("runs/")
    assert rllib.parse_args([]).out.startswith("runs/")
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        make_vec_env("target_detection_v0", 1, n_vehicles=2, horizon=5).close()
        assert torch.get_num_threads() == 1
        torch.set_num_threads(2)
        make_vec_env("target_detection_v0", 1, torch_threads=None, n_vehicles=2).close()
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_eval_run_warns_when_the_training_config_differs(tmp_path, capsys):
    """A policy trained with 2 vehicles and 50-step episodes, run on td-smoke (4 vehicles, 300
    steps): the runner names the fields."""
    from train.common import write_policy_dir

    env = marl_sampling.make("target_detection_v0", n_vehicles=2, horizon=50)
    D = env.observation_space(env.possible_agents[0]).shape[0]
    arrays = {"pi.0.weight": np.zeros((2, D)), "pi.0.bias": np.zeros(2)}
    write_policy_dir(tmp_path / "pol", arrays, "target_detection_v0", [],
                     {"algo": "ppo", "config": {"n_vehicles": 2, "horizon": 50}})  # fmt: skip
    argv = ["--scenario", "td-smoke", "--policy", f"policy:{tmp_path / 'pol'}", "--out",
            str(tmp_path / "r.json"), "--episodes", "1", "--workers", "1"]  # fmt: skip
    assert run.main(argv) == 0
    err = capsys.readouterr().err
    assert "warning:" in err and "n_vehicles=2, horizon=50" in err
    assert "n_vehicles=4, horizon=300" in err and "fields n_vehicles, horizon differ" in err
