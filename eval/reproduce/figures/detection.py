"""Figures of chapter 4: target detection with the likelihood-ratio tracker."""

from __future__ import annotations

import pathlib

import numpy as np

import baselines
import marl_sampling
from eval.leaderboard.suites import get_scenario
from eval.rollout import rollout


def fig4_4(out_dir: pathlib.Path, seeds=range(10), snapshot_steps=(125, 425)) -> dict:
    """Fig. 4.4: snapshots of the physics-inspired search and the cumulative captures and
    coverage, with the random and lawnmower baselines for comparison (mean over ``seeds``), on
    the ``td-fig4-4`` scenario's config (the text's sensor model)."""
    import matplotlib.pyplot as plt

    config = get_scenario("td-fig4-4").config
    snaps = {}

    def grab(env, step):
        if step in snapshot_steps:
            fig = plt.figure(figsize=(4, 4))
            env.draw(fig.add_subplot(111))
            fig.canvas.draw()
            snaps[step] = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
            plt.close(fig)

    results = {}
    for name in ("physics_inspired", "lawnmower", "random"):
        episodes = []
        for seed in seeds:
            env = marl_sampling.make("target_detection_v0", **config)
            policy = baselines.make(name, env)
            cb = grab if (name == "physics_inspired" and seed == 0) else None
            episodes.append(rollout(env, policy, seed, callback=cb))
        results[name] = episodes
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    for ax, step in zip(axes[:2], snapshot_steps):
        ax.imshow(snaps[step])
        ax.set_title(f"physics-inspired, k = {step}")
        ax.axis("off")
    ax = axes[2]
    merits = {}
    dt = 0.03
    for color, (name, eps) in zip(("C0", "C1", "C2"), results.items()):
        caps = np.stack([e.curves["total_captures"] for e in eps])
        cov = np.stack([e.curves["coverage"] for e in eps])
        k = np.arange(1, caps.shape[1] + 1)
        ax.plot(k, caps.mean(0), color=color, label=f"{name}: captures")
        ax.fill_between(
            k, caps.mean(0) - caps.std(0), caps.mean(0) + caps.std(0), color=color, alpha=0.15
        )
        ax.plot(k, 10 * cov.mean(0), "--", color=color, label=f"{name}: coverage x 10")
        per_1000 = caps[:, -1] / caps.shape[1] * 1000
        merits[f"{name}_captures_per_1000_steps"] = float(per_1000.mean())
        merits[f"{name}_captures_per_1000_steps_std"] = float(per_1000.std())
        merits[f"{name}_coverage"] = float(cov[:, -1].mean())
    for step in snapshot_steps:
        ax.axvline(step, color="red", lw=0.8)
    ax.set_xlabel(f"time step k (dt = {dt} s)")
    ax.set_ylabel("targets captured / coverage x 10")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(pathlib.Path(out_dir) / "fig4_4.png", dpi=110)
    plt.close(fig)
    merits["seeds"] = len(list(seeds))
    return merits
