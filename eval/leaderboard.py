"""The leaderboard of a suite: ``python -m eval.leaderboard --suite NAME --policies A,B --out DIR``.

For every scenario of the suite and every policy it runs (or reuses, from ``DIR/runs/``) the
result file of ``eval.run`` and writes

* ``leaderboard.json``: rows ``{scenario, policy, metric, iqm, mean, ci_low, ci_high, episodes,
  privileged, normalised}`` plus a header with wall time, hardware, package versions and the git
  commit;
* ``leaderboard.csv`` and ``LEADERBOARD.md`` (the primary metric of each scenario, with its
  interquartile mean and stratified-bootstrap 95% interval: rliable's estimates, computed as
  ``interval_estimates`` explains);
* ``marl_eval.json``: the same episodes in the nested layout the marl-eval tooling reads
  (``{env: {scenario: {policy: {seed: {"absolute_metrics": {...}}}}}}``);
* PNG plots: per-scenario bars with intervals, and the curves (captures, coverage, mapping error)
  averaged over episodes.

Normalised score on the primary metric: 0 = ``random``, 1 = the best analytic baseline in the
table (oriented so that higher is better). The same inputs give the same leaderboard, timing
fields aside: the bootstrap draws from its own generator with a fixed seed.
"""

from __future__ import annotations

import argparse
import csv
import pathlib
import sys
import time

import numpy as np

BOOTSTRAP_REPS = 2000
BOOTSTRAP_SEED = 0


def interval_estimates(values) -> dict:
    """IQM, mean and 95% stratified-bootstrap (percentile) intervals of per-episode values.

    The estimates of rliable's ``get_interval_estimates`` for one task (the IQM is rliable's
    ``aggregate_iqm``, the 25 % trimmed mean; one task makes the stratified bootstrap a plain
    bootstrap over episodes; the interval is arch's percentile interval), computed with every
    resample drawn at once, for two reasons (``tests/test_eval.py`` checks the result equals
    rliable's own bootstrap with the same draws):

    * reproducibility: rliable 1.2's ``StratifiedBootstrap.update_indices`` resamples with
      ``np.random.choice``, NumPy's global generator, whatever ``random_state`` it is given, so
      the same results gave other intervals from run to run; here the draws come from
      ``numpy.random.default_rng(BOOTSTRAP_SEED)``;
    * speed: its Python loop over the resamples took about 1 s per row (2,000 calls of scipy's
      ``trim_mean``), most of a leaderboard's time; vectorised it takes about 3 ms.
    """
    import warnings

    from scipy.stats import trim_mean

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # rliable's dependencies warn at import
        from rliable import metrics as rm

    x = np.asarray(values, dtype=np.float64).ravel()
    if x.size == 0:
        raise ValueError("interval_estimates needs at least one value")
    g = np.random.default_rng(BOOTSTRAP_SEED)
    samples = x[g.integers(0, x.size, size=(BOOTSTRAP_REPS, x.size))]  # resampled episodes
    boot = np.column_stack([trim_mean(samples, 0.25, axis=1), samples.mean(axis=1)])
    (lo_iqm, _), (hi_iqm, _) = np.percentile(boot, [2.5, 97.5], axis=0)
    return {
        "iqm": float(rm.aggregate_iqm(x)),
        "mean": float(x.mean()),
        "ci_low": float(lo_iqm),
        "ci_high": float(hi_iqm),
    }


def safe_name(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)


def rows_for(result: dict) -> list[dict]:
    from eval.metrics import PRIMARY

    rows = []
    episodes = result["episodes"]
    metrics = sorted({k for e in episodes for k in e["metrics"]})
    for metric in metrics:
        values = [e["metrics"][metric] for e in episodes if metric in e["metrics"]]
        rows.append(
            {
                "scenario": result["scenario"],
                "env": result["env"],
                "policy": result["policy"],
                "metric": metric,
                "primary": metric == PRIMARY.get(result["env"]),
                **interval_estimates(values),
                "episodes": len(values),
                "privileged": bool(result["privileged"]),
            }
        )
    return rows


def normalise(rows: list[dict]) -> None:
    """Add ``normalised`` to primary-metric rows: 0 = random, 1 = best analytic baseline."""
    import baselines
    from eval.metrics import HIGHER_IS_BETTER

    analytic = set(baselines.available()) - {"random"}
    for scenario in {r["scenario"] for r in rows}:
        prim = [r for r in rows if r["scenario"] == scenario and r["primary"]]
        if not prim:
            continue
        sign = 1.0 if HIGHER_IS_BETTER.get(prim[0]["metric"], True) else -1.0
        rand = [r["iqm"] for r in prim if r["policy"] == "random"]
        best = [sign * r["iqm"] for r in prim if r["policy"] in analytic]
        for r in prim:
            if rand and best and max(best) != sign * rand[0]:
                score = (sign * r["iqm"] - sign * rand[0]) / (max(best) - sign * rand[0])
                r["normalised"] = score + 0.0  # no negative zero
            else:
                r["normalised"] = None


def marl_eval_export(results: list[dict]) -> dict:
    out: dict = {}
    for res in results:
        per_seed = {
            f"seed_{e['seed']}": {"absolute_metrics": dict(e["metrics"])} for e in res["episodes"]
        }
        out.setdefault(res["env"], {}).setdefault(res["scenario"], {})[res["policy"]] = per_seed
    return out


def markdown(rows: list[dict], header: dict) -> str:
    lines = [
        f"# Leaderboard: suite `{header['suite']}`",
        "",
        f"Commit {header['git_commit']}, {header['hardware']}; IQM over episodes with "
        f"stratified-bootstrap 95% intervals ({BOOTSTRAP_REPS} resamples, rliable); "
        "normalised: 0 = random, 1 = best analytic baseline.",
        "",
        "| scenario | policy | metric | IQM | 95% CI | mean | normalised | episodes | privileged |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if not r["primary"]:
            continue
        norm = "" if r.get("normalised") is None else f"{r['normalised']:.2f}"
        lines.append(
            f"| {r['scenario']} | {r['policy']} | {r['metric']} | {r['iqm']:.3f} | "
            f"[{r['ci_low']:.3f}, {r['ci_high']:.3f}] | {r['mean']:.3f} | {norm} | "
            f"{r['episodes']} | {'yes' if r['privileged'] else 'no'} |"
        )
    return "\n".join(lines) + "\n"


def plots(rows: list[dict], results: list[dict], out: pathlib.Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for scenario in sorted({r["scenario"] for r in rows}):
        prim = [r for r in rows if r["scenario"] == scenario and r["primary"]]
        if prim:
            fig, ax = plt.subplots(figsize=(6, 3.5))
            names = [r["policy"] for r in prim]
            iqm = np.array([r["iqm"] for r in prim])
            err = np.array(
                [[r["iqm"] - r["ci_low"] for r in prim], [r["ci_high"] - r["iqm"] for r in prim]]
            )
            ax.barh(names, iqm, xerr=err, color="C0", alpha=0.8, capsize=4)
            ax.set_xlabel(f"{prim[0]['metric']} (IQM, 95% CI)")
            ax.set_title(scenario)
            fig.tight_layout()
            path = out / f"bars_{safe_name(scenario)}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path.name)
        res = [r for r in results if r["scenario"] == scenario]
        keys = sorted({k for r in res for e in r["episodes"] for k in e["curves"] if k != "step"})
        if keys:
            fig, axes = plt.subplots(1, len(keys), figsize=(4.5 * len(keys), 3.5), squeeze=False)
            for ax, key in zip(axes[0], keys):
                for r in res:
                    eps = [e for e in r["episodes"] if key in e["curves"]]
                    if not eps:
                        continue
                    n = min(len(e["curves"][key]) for e in eps)
                    mean = np.mean([e["curves"][key][:n] for e in eps], axis=0)
                    ax.plot(eps[0]["curves"]["step"][:n], mean, label=r["policy"])
                ax.set_xlabel("step")
                ax.set_ylabel(key)
                ax.grid(alpha=0.3)
            axes[0][0].legend(fontsize=7)
            fig.suptitle(scenario)
            fig.tight_layout()
            path = out / f"curves_{safe_name(scenario)}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path.name)
    return written


def build(
    suite: str,
    policies: list[str],
    out,
    workers=None,
    episodes=None,
    seeds_file=None,
    progress: bool = True,
) -> dict:
    from eval.run import git_commit, hardware, run, versions, write_atomic
    from eval.suites import load_suite

    out = pathlib.Path(out)
    runs = out / "runs"
    start = time.perf_counter()
    import baselines

    results = []
    skipped = []
    for scenario in load_suite(suite):
        for policy in policies:
            if policy in baselines.available() and not baselines.supports(policy, scenario.env):
                skipped.append(f"{policy} on {scenario.id}")
                continue
            path = runs / f"{safe_name(scenario.id)}__{safe_name(policy)}.json"
            try:
                res = run(
                    scenario.id,
                    policy,
                    path,
                    episodes=episodes,
                    seeds_file=seeds_file,
                    workers=workers,
                    progress=progress,
                )
            except ValueError as err:
                if policy in baselines.available() or policy.startswith("ppo:"):
                    # a baseline that declines this config (e.g. explore_exploit needs unknown
                    # scales), or a learned policy whose spaces do not fit this scenario
                    skipped.append(f"{policy} on {scenario.id}: {err}")
                    continue
                raise
            results.append(res)
    rows = [row for res in results for row in rows_for(res)]
    normalise(rows)
    header = {
        "suite": suite,
        "policies": policies,
        "git_commit": git_commit(),
        "hardware": hardware(),
        "skipped": skipped,
        "versions": versions(),
        "wall_time_s": round(time.perf_counter() - start, 2),
    }
    write_atomic(out / "leaderboard.json", {"header": header, "rows": rows})
    write_atomic(out / "marl_eval.json", marl_eval_export(results))
    with open(out / "leaderboard.csv", "w", newline="") as f:
        fields = [
            "scenario",
            "env",
            "policy",
            "metric",
            "primary",
            "iqm",
            "mean",
            "ci_low",
            "ci_high",
            "normalised",
            "episodes",
            "privileged",
        ]
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    (out / "LEADERBOARD.md").write_text(markdown(rows, header))
    header["plots"] = plots(rows, results, out)
    return {"header": header, "rows": rows}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m eval.leaderboard",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--suite", required=True, help="suite name (eval/suites/NAME.toml)")
    parser.add_argument("--policies", required=True, help="comma-separated policy SPECs")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--episodes", type=int, default=None)
    parser.add_argument("--seeds-file", default=None)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    try:
        board = build(
            args.suite,
            policies,
            args.out,
            args.workers,
            args.episodes,
            args.seeds_file,
            progress=not args.quiet,
        )
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(markdown(board["rows"], board["header"]))
    print(
        f"wrote {args.out}/LEADERBOARD.md, leaderboard.json, leaderboard.csv, marl_eval.json and "
        f"{len(board['header']['plots'])} plots"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
