"""train/: the PPO script end to end with a tiny budget, and its output in the runner's format."""

import json
import subprocess
import sys

from eval import run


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
    assert (out / "checkpoints").is_dir() and any((out / "tb").iterdir())
    res = run.run("td-smoke", f"ppo:{out}", tmp_path / "r.json", workers=1, progress=False)
    assert len(res["episodes"]) == 2


def test_bad_overrides_exit_2(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "train.ppo", "--config", "nonsense", "--out", str(tmp_path / "x")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2 and "key=value" in proc.stderr
