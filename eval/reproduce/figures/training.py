"""Training curves of the shipped learned policies (``policies/*/training_curve.json``)."""

from __future__ import annotations

import json
import pathlib

from eval.metrics import primary
from train import common


def training(out_dir: pathlib.Path, root: str = "policies") -> dict:
    """Periodic evaluations of each shipped PPO policy against its best analytic baseline.

    The baseline line is recomputed with the current baselines (``train.common.baseline_score``
    on the curve's evaluation seeds and config; an older curve that does not record them was
    evaluated on ``train.common.LEGACY_EVAL_SEEDS`` in the training config); where the baseline
    recorded at training time differs, it is drawn too, dotted.
    """
    import matplotlib.pyplot as plt

    curves = sorted(pathlib.Path(root).glob("*/training_curve.json"))
    if not curves:
        raise ValueError(f"no training curves under {root}/ (train with python -m train.ppo)")
    fig, axes = plt.subplots(1, len(curves), figsize=(5 * len(curves), 3.6), squeeze=False)
    merits = {}
    for ax, path in zip(axes[0], curves):
        data = json.loads(path.read_text())
        manifest = json.loads((path.parent / "manifest.json").read_text())
        env_id = manifest["env_id"]
        ax.plot(data["timesteps"], data["value"], "o-", label=f"PPO ({path.parent.name})")
        seeds = data.get("eval_seeds") or common.LEGACY_EVAL_SEEDS
        config = data.get("eval_config", manifest.get("config", {}))  # older curves: training's
        name, value = common.baseline_score(env_id, config, seeds)
        ax.axhline(value, color="k", ls="--", label=f"{name} (best baseline)")
        if (name, round(value, 9)) != (data["baseline"], round(data["baseline_value"], 9)):
            ax.axhline(
                data["baseline_value"],
                color="0.6",
                ls=":",
                label=f"{data['baseline']} (best baseline at training time)",
            )
        ax.set_xlabel("training timesteps (agent steps)")
        ax.set_ylabel(primary(env_id))
        ax.set_title(f"{env_id} {manifest.get('config', {})}", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        merits[f"{path.parent.name}_final"] = float(data["value"][-1])
        merits[f"{path.parent.name}_baseline"] = float(value)
        merits[f"{path.parent.name}_baseline_at_training"] = float(data["baseline_value"])
    fig.tight_layout()
    fig.savefig(pathlib.Path(out_dir) / "training.png", dpi=110)
    plt.close(fig)
    return merits
