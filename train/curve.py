"""Draw the periodic evaluations of training runs (their ``training_curve.json``) as one PNG.

    python -m train.curve runs/a/training_curve.json [runs/b/training_curve.json ...] \\
        [--labels A B ...] [--offsets 0 1000 ...] [--hline "lawnmower=0.085" ...] \
        --out docs/training-x.png

Each curve is its evaluations' mean with the 95% interval as a band, against training
agent-steps (``--offsets`` shifts a curve, e.g. a fine-tune by the samples of the clone it
started from); the best analytic baseline of the first curve (its mean over the same episodes,
recorded by ``train.common.Evaluator``) is the dashed line with its interval dotted;
``--hline NAME=VALUE`` draws further reference values (another baseline on the same episodes).
The y-axis is the scenario's primary metric ("best" in the printed summary follows its
direction). Nothing is recomputed: the figure shows what the runs
recorded.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

from eval.leaderboard.suites import get_scenario
from eval.metrics import higher_is_better, primary


def draw(paths, out, labels=None, offsets=None, title: str = "", hlines=()) -> dict:
    """Write the figure to ``out``; returns each curve's last and best mean and the baseline."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = [json.loads(pathlib.Path(p).read_text()) for p in paths]
    if not curves:
        raise ValueError("no curve given")
    labels = list(labels or [pathlib.Path(p).parent.name for p in paths])
    offsets = list(offsets or [0] * len(curves))
    if len(labels) != len(curves) or len(offsets) != len(curves):
        raise ValueError("--labels and --offsets need one entry per curve")

    env_id = get_scenario(curves[0]["scenario"]).env
    best = max if higher_is_better(env_id, primary(env_id)) else min
    refs = []
    for item in hlines:
        name, sep, value = str(item).rpartition("=")
        if not sep or not name:
            raise ValueError(f"--hline {item!r} must look like NAME=VALUE")
        refs.append((name, float(value)))
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    summary = {}
    for curve, label, off in zip(curves, labels, offsets):
        if not curve["timesteps"]:
            raise ValueError(f"curve {label!r} has no evaluation")
        x = [t + off for t in curve["timesteps"]]
        lo = [i[0] for i in curve["interval"]]
        hi = [i[1] for i in curve["interval"]]
        (line,) = ax.plot(x, curve["value"], "o-", ms=3, label=label)
        ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.15)
        summary[label] = {"last": curve["value"][-1], "best": best(curve["value"])}
    base = curves[0]
    b = base.get("baseline_interval") or {}
    ax.axhline(base["baseline_value"], color="k", ls="--", label=f"{base['baseline']} (mean)")
    for k in ("ci_low", "ci_high"):
        if k in b:
            ax.axhline(b[k], color="k", ls=":", lw=0.8)
    summary["baseline"] = {"name": base["baseline"], "mean": base["baseline_value"]}
    for (name, value), ls in zip(refs, ["-.", (0, (5, 1, 1, 1)), (0, (1, 1))] * len(refs)):
        ax.axhline(value, color="0.4", ls=ls, label=name)
    n = len(base.get("eval_seeds", []))
    ax.set_xlabel("training agent-steps")
    ax.set_ylabel(f"mean over {n} seeds of {base.get('scenario', '')}, 95% CI")
    ax.set_title(title or base.get("scenario", ""), fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    pathlib.Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m train.curve",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("curves", nargs="+", help="training_curve.json files")
    parser.add_argument("--labels", nargs="*", default=None)
    parser.add_argument("--offsets", nargs="*", type=int, default=None)
    parser.add_argument("--title", default="")
    parser.add_argument("--hline", nargs="*", default=[], help="NAME=VALUE reference lines")
    parser.add_argument("--out", required=True, help="PNG to write")
    args = parser.parse_args(argv)
    try:
        summary = draw(args.curves, args.out, args.labels, args.offsets, args.title, args.hline)
    except (ValueError, OSError, KeyError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
