"""train/: the training script end to end with a tiny budget (PPO on a PettingZoo env, PPO and
SAC on a Gymnasium env), and its export checked against SB3's own deterministic actions."""

import json
import subprocess
import sys

import numpy as np
import pytest

import marl_sampling
from eval import run
from eval.policies import load_policy_dir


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
        "--eval-episodes",
        "1",
        "--out",
        str(out),
        "--no-progress",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["format"] == "marl_sampling-policy" and manifest["trained_timesteps"] >= 2048
    curve = json.loads((out / "training_curve.json").read_text())
    assert curve["timesteps"] == sorted(set(curve["timesteps"])) and len(curve["timesteps"]) >= 2
    assert curve["baseline"] in ("physics_inspired", "lawnmower")
    assert curve["eval_seeds"] == [10_000]  # the default start, --eval-episodes 1
    assert (out / "checkpoints").is_dir() and any((out / "tb").iterdir())
    res = run.run("td-smoke", f"ppo:{out}", tmp_path / "r.json", workers=1, progress=False)
    assert len(res["episodes"]) == 2


def test_training_figure_draws_the_current_best_baseline(tmp_path):
    """The figure recomputes the baseline on the curve's seeds; the recorded one is kept apart."""
    from eval.figures.training import training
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
    res = run.run("quadrotor-smoke", f"ppo:{out}", tmp_path / "r.json", workers=1, progress=False)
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
