"""Ray: ``train.rllib`` end to end on a local Ray, its actor export against RLlib's own module,
and ``eval.leaderboard.run``'s Ray backend against the local process pool (same seeds, same
episodes)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from eval.leaderboard import run
from eval.leaderboard.policies import load_policy_dir
from train import common, rllib


def test_actor_export_matches_the_rllib_module(tmp_path):
    """The NumPy network the runner rebuilds gives RLlib's deterministic action (the mean of
    its diagonal Gaussian, clipped to the Box) for the module ``train.rllib`` configures."""
    import torch
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import (
        DefaultPPOTorchRLModule,
    )
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    import marl_sampling

    env = marl_sampling.make("target_detection_v0", n_vehicles=3)
    agent = env.possible_agents[0]
    args = rllib.Args(hidden=[16, 8])
    module = RLModuleSpec(
        module_class=DefaultPPOTorchRLModule,
        observation_space=env.observation_space(agent),
        action_space=env.action_space(agent),
        model_config=rllib.make_config(args, "unused").model_config,
    ).build()
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():  # weights large enough that tanh and the clip both matter
        for p in module.parameters():
            p.copy_(torch.randn(p.shape, generator=gen) * 0.8)
    state = {k: v.detach().numpy() for k, v in module.state_dict().items()}
    act_dim = env.action_space(agent).shape[0]
    common.write_policy_dir(
        tmp_path, rllib.actor_arrays(state, act_dim), env.metadata["name"], [16, 8]
    )
    policy = load_policy_dir(tmp_path, env)

    obs, _ = env.reset(seed=4)
    batch = np.stack([obs[a] for a in env.agents])
    with torch.no_grad():
        dist_inputs = module.forward_inference({"obs": torch.as_tensor(batch)})[
            "action_dist_inputs"
        ]
    expected = np.clip(dist_inputs.numpy()[:, :act_dim], -1.0, 1.0)
    got = policy.act(obs)
    np.testing.assert_allclose(np.stack([got[a] for a in env.agents]), expected, atol=1e-5)
    assert 0.0 < np.mean(np.abs(expected) == 1.0) < 1.0  # some clipped, some not


@pytest.mark.slow
def test_rllib_trains_on_a_local_ray_and_the_runner_loads_it(tmp_path):
    out = tmp_path / "rl"
    cmd = [sys.executable, "-m", "train.rllib", "--env", "target_detection_v0"]
    cmd += ["--config", "n_vehicles=2", "horizon=100", "--iterations", "2"]
    cmd += ["--train-batch", "400", "--minibatch", "100", "--epochs", "1", "--hidden", "32", "32"]
    cmd += ["--eval-every", "1", "--eval-episodes", "1", "--eval-scenario", "td-smoke"]
    cmd += ["--out", str(out), "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["algo"] == "rllib_ppo" and manifest["trained_timesteps"] == 800
    assert manifest["architecture"]["hidden"] == [32, 32]
    curve = json.loads((out / "training_curve.json").read_text())
    assert curve["timesteps"] == [400, 800] and len(curve["value"]) == 2
    rows = (out / "progress.csv").read_text().strip().splitlines()
    assert rows[0].startswith("iteration,env_steps") and len(rows) == 3
    assert (out / "checkpoints" / "iter_2" / "weights.safetensors").is_file()
    assert (out / "rllib_checkpoint").is_dir() and any((out / "tb").iterdir())
    res = run.run("td-smoke", f"policy:{out}", tmp_path / "r.json", workers=1, progress=False)
    assert len(res["episodes"]) == 2


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--env", "quadrotor_wind_v0"], "train.ppo"),
        (["--env", "nope_v0"], "nope_v0"),
        (["--config", "n_vehicles=0"], "n_vehicles"),
        (["--iterations", "0"], "--iterations"),
    ],
)
def test_bad_input_exits_2(tmp_path, extra, message):
    cmd = [sys.executable, "-m", "train.rllib", "--out", str(tmp_path / "x"), *extra]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert message in proc.stderr
    assert not (tmp_path / "x" / "manifest.json").exists()


@pytest.mark.slow
def test_ray_backend_gives_the_local_episodes(tmp_path):
    """``eval.leaderboard.run --backend ray`` on a local Ray started here: per-episode results
    identical to the local process pool for the same seeds (a flight scenario and a detection
    one)."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        for scenario, policy in [
            ("td-smoke", "physics_inspired"),
            ("quadrotor-smoke", "fl_nominal"),
        ]:
            a = run.run(
                scenario, policy, tmp_path / f"{scenario}-ray.json", backend="ray", progress=False
            )
            b = run.run(
                scenario, policy, tmp_path / f"{scenario}-local.json", workers=2, progress=False
            )
            assert [e["seed"] for e in a["episodes"]] == [e["seed"] for e in b["episodes"]]
            assert a["episodes"] == b["episodes"], scenario
            assert a["summary"] == b["summary"]
    finally:
        ray.shutdown()
