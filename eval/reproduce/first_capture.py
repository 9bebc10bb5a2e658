"""When does the team first capture a target? ``td-fig4-4`` against the text's k = 125.

    python -m eval.reproduce.first_capture [--scenario td-fig4-4] [--policy physics_inspired]
        [--motions random_walk,static] [--workers W] [--out FILE.json] [--plot FILE.png]

Fig. 4.4(a) of the dissertation is a snapshot at time step k = 125 in which "one target has
been detected". For each target motion (the scenario's config with ``target_motion``
overridden; ``random_walk`` is the scenario's own) this plays the scenario's public seeds under
the policy, whole episodes, and reports the distribution of the first capture's step: the
fraction of episodes with a capture by k = 125 (with its Clopper-Pearson 95 % interval), the
median and the quartiles (an episode without a capture counts as later than every step; a
quantile that falls on such episodes is reported as none), the mean captures per episode, and
the fraction of vehicle-steps flown at the speed limit (|v| >= 0.999 v_max; the physics-inspired
search's speed factor of (4.6) is meant to slow it in cold regions). The histograms go to
``--plot`` (default ``docs/first_capture.png``), the numbers to ``--out`` (JSON) and stdout.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from scipy.stats import binomtest

import marl_sampling
from eval.leaderboard.policies import make_policy
from eval.leaderboard.suites import get_scenario
from eval.provenance import write_atomic
from eval.rollout import rollout

TEXT_STEP = 125  # Fig. 4.4(a): one target detected at k = 125
MARKS = (125, 425, 1000, 2000, 3000)  # Fig. 4.4's snapshots, then every 1000 steps
AT_LIMIT = 0.999  # a vehicle-step at |v| >= this fraction of v_max counts as at the limit
MOTIONS = ("random_walk", "static")


def episode(env_id: str, config: dict, policy_name: str, seed: int) -> dict:
    """One whole episode: the first capture's step (1-based; None without one), the captures,
    the steps, the vehicle-steps at the speed limit (kinematic fleet), and the captures so far
    and the fraction of the domain seen at each of ``MARKS`` within the episode."""

    env = marl_sampling.make(env_id, **config)
    policy = make_policy(policy_name, env)
    v_max = env.cfg.max_speed
    fast = [0, 0]

    def speeds(e, _step):
        v = np.hypot(e.task.vehicles[0, :, 3], e.task.vehicles[0, :, 4])
        fast[0] += int(np.count_nonzero(v >= AT_LIMIT * v_max))
        fast[1] += v.size

    ep = rollout(env, policy, seed, callback=speeds)
    env.close()
    total = np.asarray(ep.curves["total_captures"])
    hit = np.flatnonzero(total > 0)
    marks = [k for k in MARKS if k <= ep.steps]
    return {
        "seed": int(seed),
        "first_capture": int(hit[0]) + 1 if hit.size else None,
        "captures": int(total[-1]),
        "steps": ep.steps,
        "vehicle_steps_at_limit": fast[0],
        "vehicle_steps": fast[1],
        "captures_at": {str(k): int(total[k - 1]) for k in marks},
        "coverage_at": {str(k): float(ep.curves["coverage"][k - 1]) for k in marks},
    }


def summary(episodes: list, horizon: int, text_step: int = TEXT_STEP) -> dict:
    """The distribution of the first capture's step over ``episodes`` (see the module
    docstring); quantiles are sample values (no interpolation), None where they fall on
    episodes without a capture."""

    first = np.array(
        [math.inf if e["first_capture"] is None else e["first_capture"] for e in episodes]
    )
    n = len(first)
    early = int(np.count_nonzero(first <= text_step))
    ci = binomtest(early, n).proportion_ci(0.95, method="exact")
    q = np.quantile(first, [0.25, 0.5, 0.75], method="inverted_cdf")
    at = sum(e["vehicle_steps_at_limit"] for e in episodes)
    steps = sum(e["vehicle_steps"] for e in episodes)

    def finite(v):
        return int(v) if math.isfinite(v) else None

    return {
        "episodes": n,
        "horizon": horizon,
        "text_step": text_step,
        "captured_by_text_step": early,
        "fraction_by_text_step": early / n,
        "fraction_by_text_step_ci95": [float(ci.low), float(ci.high)],
        "episodes_without_capture": int(np.count_nonzero(~np.isfinite(first))),
        "quartiles": [finite(v) for v in q],
        "median": finite(q[1]),
        "mean_captures": float(np.mean([e["captures"] for e in episodes])),
        "fraction_vehicle_steps_at_limit": at / steps,
        "mean_captures_at": mean_at(episodes, "captures_at"),
        "mean_coverage_at": mean_at(episodes, "coverage_at"),
        "first_capture": [e["first_capture"] for e in episodes],
    }


def mean_at(episodes: list, key: str) -> dict:
    """The mean over ``episodes`` of each step's entry of ``key`` (steps every episode has)."""
    steps = set.intersection(*(set(e.get(key, {})) for e in episodes))
    return {k: float(np.mean([e[key][k] for e in episodes])) for k in sorted(steps, key=int)}


def measure(scenario_id: str, policy: str, motions=MOTIONS, workers: int = 1) -> dict:
    """{motion: summary} over the scenario's public seeds."""

    sc = get_scenario(scenario_id)
    out = {}
    for motion in motions:
        config = {**sc.config, "target_motion": motion}
        args = [(sc.env, config, policy, s) for s in sc.seeds]
        if workers == 1:
            eps = [episode(*a) for a in args]
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                eps = list(pool.map(episode, *zip(*args)))
        out[motion] = summary(eps, eps[0]["steps"])
        out[motion]["config"] = config
    return out


def describe(name: str, s: dict) -> str:
    def step(v):
        return "none" if v is None else str(v)

    lo, hi = s["fraction_by_text_step_ci95"]
    return (
        f"{name}: captured by k = {s['text_step']} in {s['captured_by_text_step']} of "
        f"{s['episodes']} episodes ({s['fraction_by_text_step']:.1%}, 95% CI {lo:.1%}-{hi:.1%}); "
        f"first capture median {step(s['median'])}, quartiles "
        f"{step(s['quartiles'][0])} / {step(s['quartiles'][2])}; "
        f"{s['episodes_without_capture']} without a capture in {s['horizon']} steps; "
        f"{s['mean_captures']:.2f} captures per episode; "
        f"{s['fraction_vehicle_steps_at_limit']:.2%} of vehicle-steps at v_max; "
        f"mean captures by step {fmt(s['mean_captures_at'], '.2f')}; "
        f"coverage by step {fmt(s['mean_coverage_at'], '.3f')}"
    )


def fmt(values: dict, spec: str) -> str:
    return ", ".join(f"{k}: {v:{spec}}" for k, v in values.items())


def plot(results: dict, path: pathlib.Path, scenario_id: str, policy: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(5.5 * len(results), 4), squeeze=False)
    for ax, (motion, s) in zip(axes[0], results.items()):
        horizon = s["horizon"]
        first = [v for v in s["first_capture"] if v is not None]
        bins = np.arange(0, horizon + TEXT_STEP, TEXT_STEP)
        ax.hist(first, bins=bins, color="tab:blue", label="first capture")
        none = s["episodes_without_capture"]
        ax.bar(horizon + TEXT_STEP, none, width=TEXT_STEP, color="0.6", label="none")
        ax.axvline(s["text_step"], color="tab:red", ls="--", label=f"text: k = {s['text_step']}")
        if s["median"] is not None:
            ax.axvline(s["median"], color="k", ls=":", label=f"median {s['median']}")
        ax.set_xlabel("step of the first capture (dt = 0.03 s)")
        ax.set_ylabel(f"episodes (of {s['episodes']})")
        ax.set_title(
            f"{motion}: {s['fraction_by_text_step']:.0%} captured by k = {s['text_step']}",
            fontsize=10,
        )
        ax.legend(fontsize=8)
    fig.suptitle(f"{scenario_id}, {policy}: first capture over the public seeds", fontsize=11)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m eval.reproduce.first_capture",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--scenario", default="td-fig4-4")
    parser.add_argument("--policy", default="physics_inspired")
    parser.add_argument("--motions", default=",".join(MOTIONS))
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", default=None, help="write the numbers here (JSON)")
    parser.add_argument("--plot", default="docs/first_capture.png")
    args = parser.parse_args(argv)
    try:
        motions = tuple(m for m in args.motions.split(",") if m)
        results = measure(args.scenario, args.policy, motions, args.workers)
    except (KeyError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for motion, s in results.items():
        print(describe(motion, s))
    if args.out:
        write_atomic(
            pathlib.Path(args.out),
            {"scenario": args.scenario, "policy": args.policy, "results": results},
        )
    if args.plot:
        plot(results, pathlib.Path(args.plot), args.scenario, args.policy)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
