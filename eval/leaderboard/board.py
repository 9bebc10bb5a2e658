"""The leaderboard of a suite: ``python -m eval.leaderboard --suite NAME --policies A,B --out DIR``.

For every scenario of the suite (or of ``--scenarios ID,ID`` / ``--envs ENV,ENV`` only) and every
policy it runs (or reuses, from ``DIR/runs/``, after ``eval.leaderboard.results`` validated them)
the result file of ``eval.leaderboard.run`` and writes

* ``leaderboard.json``: rows ``{scenario, policy, metric, iqm, mean, ci_low, ci_high, episodes,
  privileged, normalised}`` plus a header with wall time, hardware, package versions and the git
  commit;
* ``leaderboard.csv`` and ``LEADERBOARD.md`` (the primary metric of each scenario, with its
  interquartile mean and stratified-bootstrap 95% interval: rliable's estimates, computed as
  ``interval_estimates`` explains);
* ``marl_eval.json``: the same episodes in the nested layout the marl-eval tooling reads
  (``{env: {scenario: {policy: {seed: {"absolute_metrics": {...}}}}}}``);
* PNG plots: per-scenario bars with intervals, and the curves (captures, coverage, mapping error)
  averaged over episodes;
* ``index.html``: the static HTML board (``eval.leaderboard.html``), sortable tables, the intervals
drawn,
  the plots, the provenance and links to the per-episode results.

Normalised score on the primary metric: 0 = ``random``, 1 = the best analytic baseline of the
scenario's stored reference (``eval.leaderboard.reference``: the suite's public seeds, the commit
that produced them), the same whatever ``--policies`` says; None, with the reason in
``normalised_note``, where the reference is missing or degenerate. The same inputs give the same
leaderboard, timing fields aside: the bootstrap draws from its own generator with a fixed seed.

A pair that cannot run is skipped with its reason in the header's ``skipped`` (a baseline that
does not support the env or declines the config, a policy whose spaces do not fit, a policy
directory or result file that fails validation, a ``module:callable`` that raises): one bad
submission never stops the board (``--verify N`` reruns N stored episodes of each reused runs
file and skips the pair unless they reproduce; each row lists the commits of its episodes in
``git_commits``). A pair whose runs file is valid and complete is reused as it is, without
loading its policy. ``--sandbox`` evaluates every policy but the analytic
baselines (the package's own code) in ``eval.leaderboard.sandbox``. Failed episodes are counted per
row (``failures``, with ``failure_reasons`` their categories only) and left out of the estimates;
the details, and the full reasons of skipped pairs, go to ``DIR/private/`` (``failures.log``,
``skipped.json``): the public skip reason of a ``module:callable`` names only the error's type.
Names are escaped in ``LEADERBOARD.md`` and on the terminal. Run files are named
``SCENARIO__POLICY__HASH.json``, the hash over the policy SPEC and the seed set, so that SPECs
that spell alike (``policy:a/b``, ``policy:a_b``) never share a file. Strict JSON throughout.

With ``--seeds-file`` (private test seeds) the per-episode results, the marl-eval export and the
full reasons of skipped pairs go to ``DIR/private/`` and the public part (``leaderboard.json``,
CSV, Markdown, ``index.html``, plots) names no seed: its header records the seeds file's
SHA-256, so that anyone holding the seeds can check they reproduce the board.
"""

from __future__ import annotations

import marl_sampling  # noqa: F401  (first: the numerics mode, before numpy loads)

# isort: split

import argparse
import contextlib
import csv
import hashlib
import pathlib
import sys
import time

import numpy as np

import baselines
from eval.leaderboard.html import write_index
from eval.leaderboard.policies import (
    PolicyLoadError,
    is_code_spec,
    policy_dir_of,
    policy_labels,
    read_manifest,
)
from eval.leaderboard.reference import load_references, normalised_score
from eval.leaderboard.results import (
    ResultFileError,
    read_json,
    runs_file_name,
    safe_name,
    validate_result,
)
from eval.leaderboard.run import add_policy_arguments, run, run_seeds, sandbox_limits
from eval.leaderboard.sandbox import CATEGORIES
from eval.leaderboard.stats import BOOTSTRAP_REPS, interval_estimates
from eval.leaderboard.suites import get_scenario, load_suite, read_seeds_file
from eval.leaderboard.text import direction_text, markdown_text, terminal_text
from eval.metrics import primary
from eval.metrics import primary as primary_metric
from eval.provenance import git_commit, hardware, versions, write_atomic
from marl_sampling import registry


def failure_category(reason: str) -> str:
    """The category of a stored failure reason (``eval.leaderboard.sandbox.CATEGORIES``, or the
    runner's ``non-finite metrics``); ``"other"`` for any other text, which is never published."""

    if reason in CATEGORIES:
        return reason
    return "non-finite metrics" if reason.startswith("non-finite metrics [") else "other"


def rows_for(result: dict) -> list[dict]:
    """One row per metric over the episodes that did not fail (``failures`` counts the others);
    a result whose episodes all failed gives one primary row with no estimates."""

    rows = []
    ok = [e for e in result["episodes"] if e.get("failure") is None]
    failures = len(result["episodes"]) - len(ok)
    reasons = sorted(
        {failure_category(e["failure"]) for e in result["episodes"] if e.get("failure")}
    )

    primary = primary_metric(result["env"])
    metrics = sorted({k for e in ok for k in e["metrics"]}) or [primary]
    for metric in metrics:
        record = registry.spec(result["env"]).metric(metric)
        values = [e["metrics"][metric] for e in ok if metric in e["metrics"]]
        estimates = (
            interval_estimates(values)
            if values
            else dict.fromkeys(("iqm", "mean", "ci_low", "ci_high"))
        )
        rows.append(
            {
                "scenario": result["scenario"],
                "env": result["env"],
                "policy": result["policy"],
                "metric": metric,
                "primary": metric == primary,
                "higher_is_better": record.higher_is_better,
                "unit": record.unit,
                **estimates,
                "episodes": len(values),
                "failures": failures,
                "failure_reasons": reasons[:3],
                "git_commits": sorted({e["git_commit"] for e in result["episodes"]}),
                "privileged": bool(result["privileged"]),
            }
        )
    return rows


def normalise(rows: list[dict], references=None) -> None:
    """Add ``normalised`` (and ``normalised_note``) to primary-metric rows from the scenarios'
    stored references (``eval.leaderboard.reference``); ``references`` defaults to the stored
    ones."""

    references = load_references() if references is None else references
    for r in rows:
        if r["primary"]:
            score, note = normalised_score(
                r["iqm"], get_scenario(r["scenario"]), r["metric"], references
            )
            r["normalised"], r["normalised_note"] = score, note


def marl_eval_export(results: list[dict]) -> dict:
    out: dict = {}
    for res in results:
        per_seed = {
            f"seed_{e['seed']}": {"absolute_metrics": dict(e["metrics"])} for e in res["episodes"]
        }
        out.setdefault(res["env"], {}).setdefault(res["scenario"], {})[res["policy"]] = per_seed
    return out


def markdown(rows: list[dict], header: dict) -> str:
    """The board as Markdown, every name escaped (``markdown_text``)."""
    md = markdown_text
    lines = [
        f"# Leaderboard: suite {md(header['suite'])}",
        "",
        f"Commit {md(header['git_commit'])}, {md(header['hardware'])}; IQM over episodes with "
        f"stratified-bootstrap 95% intervals ({BOOTSTRAP_REPS} resamples, rliable); "
        "normalised: 0 = random, 1 = best analytic baseline of the stored reference scores.",
        "",
        "| scenario | policy | metric | IQM | 95% CI | mean | normalised | episodes | privileged |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if not r["primary"]:
            continue
        norm = "" if r.get("normalised") is None else f"{r['normalised']:.2f}"
        episodes = f"{r['episodes']}" + (f" ({r['failures']} failed)" if r["failures"] else "")
        if r["iqm"] is None:
            iqm = ci = mean = "-"
        else:
            iqm, mean = f"{r['iqm']:.3f}", f"{r['mean']:.3f}"
            ci = f"[{r['ci_low']:.3f}, {r['ci_high']:.3f}]"
        lines.append(
            f"| {md(r['scenario'])} | {md(label(r))} | {md(r['metric'])} | {iqm} | {ci} | "
            f"{mean} | {norm} | {episodes} | {'yes' if r['privileged'] else 'no'} |"
        )
    legend = sorted({direction_text(r) for r in rows if r["primary"] and "unit" in r})
    if legend:
        lines += ["", "Metrics: " + "; ".join(legend) + "."]
    notes = sorted({r["normalised_note"] for r in rows if r.get("normalised_note")})
    if notes:
        lines += ["", "Not normalised: " + "; ".join(map(md, notes)) + "."]
    return "\n".join(lines) + "\n"


def label(row: dict) -> str:
    """The short name of a row's policy (``eval.leaderboard.policies.policy_label``; a board
    written before rows had labels: its SPEC)."""
    return row.get("label") or row["policy"]


def plots(rows: list[dict], results: list[dict], out: pathlib.Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for scenario in sorted({r["scenario"] for r in rows}):
        prim = [
            r for r in rows if r["scenario"] == scenario and r["primary"] and r["iqm"] is not None
        ]
        if prim:
            fig, ax = plt.subplots(figsize=(6, 3.5))
            names = [p if len(p) <= 40 else "..." + p[-37:] for p in (label(r) for r in prim)]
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
                    eps = [e for e in r["episodes"] if key in e["curves"] and not e["failure"]]
                    if not eps:
                        continue
                    n = min(len(e["curves"][key]) for e in eps)
                    mean = np.mean([e["curves"][key][:n] for e in eps], axis=0)
                    ax.plot(eps[0]["curves"]["step"][:n], mean, label=label(r))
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


def _sha256(path) -> str:
    return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()


def select_scenarios(suite: str, scenarios=None, envs=None) -> list:
    """The suite's scenarios, only ``scenarios`` (ids) and only ``envs`` (env ids) where given;
    ``ValueError`` for an id the suite lacks, or when nothing is left."""

    chosen = load_suite(suite)
    ids = {sc.id for sc in chosen}
    unknown = sorted(set(scenarios or ()) - ids)
    if unknown:
        raise ValueError(f"suite {suite} has no scenarios {unknown}; it has {sorted(ids)}")
    known_envs = {sc.env for sc in chosen}
    unknown = sorted(set(envs or ()) - known_envs)
    if unknown:
        raise ValueError(f"suite {suite} has no scenarios of {unknown}; envs {sorted(known_envs)}")
    chosen = [sc for sc in chosen if not scenarios or sc.id in scenarios]
    chosen = [sc for sc in chosen if not envs or sc.env in envs]
    if not chosen:
        raise ValueError(f"no scenario of suite {suite} matches both --scenarios and --envs")
    return chosen


CSV_FIELDS = [
    "scenario",
    "env",
    "policy",
    "label",
    "metric",
    "primary",
    "iqm",
    "mean",
    "ci_low",
    "ci_high",
    "normalised",
    "normalised_note",
    "episodes",
    "failures",
    "privileged",
]


def build(
    suite: str,
    policies: list[str],
    out,
    workers=None,
    episodes=None,
    seeds_file=None,
    progress: bool = True,
    scenarios=None,
    envs=None,
    allow_code: bool = False,
    sandbox=None,
    rerun_invalid: bool = False,
    lock_timeout: float = 0.0,
    extra_header=None,
    verify: int = 0,
    locked: bool = False,
    required=(),
) -> dict:
    """Run (or resume) every pair and write the board; see the module docstring.
    ``extra_header``: more header keys (``eval.leaderboard.submit``'s ``submissions``); ``locked``:
    the caller holds the board's lock (``board_lock``); ``required``: (scenario id, policy) pairs
    that must not be skipped (``ValueError`` before anything is written)."""

    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    chosen = select_scenarios(suite, scenarios, envs)
    if episodes is not None:
        run_seeds(chosen[0], episodes)  # --episodes out of range: refused before any run
    with contextlib.nullcontext() if locked else board_lock(out, lock_timeout):
        return _build_locked(
            suite, chosen, policies, out, workers, episodes, seeds_file, progress, allow_code,
            sandbox, rerun_invalid, extra_header, verify, set(required),
        )  # fmt: skip


@contextlib.contextmanager
def board_lock(out, timeout: float = 0.0):
    """Hold ``OUT/board.lock`` (waiting up to ``timeout`` s, then ``ValueError``)."""
    from filelock import FileLock, Timeout

    pathlib.Path(out).mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(pathlib.Path(out) / "board.lock"), timeout=timeout)
    try:
        lock.acquire()
    except Timeout:
        raise ValueError(
            f"another leaderboard holds {pathlib.Path(out) / 'board.lock'} (waited {timeout:g} s)"
        ) from None
    try:
        yield
    finally:
        lock.release()


def complete_result(path, scenario, policy: str, seeds):
    """The result file at ``path`` if it is valid (``eval.leaderboard.results.validate_result``)
    and holds every seed of ``seeds`` with the env's primary metric, else None: the board reuses it
    as it is, without loading the policy again."""

    if not pathlib.Path(path).is_file():
        return None
    try:
        data = validate_result(read_json(path, "result file"), path, scenario, policy, seeds)
    except ResultFileError:
        return None
    key = primary(scenario.env)
    episodes = data["episodes"]
    if len(episodes) != len(seeds) or any(
        e["failure"] is None and key not in e["metrics"] for e in episodes
    ):
        return None
    return data


def _skip_without_running(policy: str, scenario) -> str | None:
    """Why ``policy`` cannot run on ``scenario``, known without running it, or None."""

    if policy in baselines.available() and not baselines.supports(policy, scenario.env):
        return f"does not support {scenario.env}"
    directory = policy_dir_of(policy)
    if directory is not None:
        try:
            env_id = read_manifest(directory).env_id
        except PolicyLoadError:
            return None  # run() gives the reason
        if env_id != scenario.env:
            return f"trained on {env_id}, not {scenario.env}"
    return None


def _build_locked(
    suite, chosen, policies, out, workers, episodes, seeds_file, progress, allow_code, sandbox,
    rerun_invalid, extra_header, verify, required,
) -> dict:  # fmt: skip

    private = seeds_file is not None
    runs = out / "private" / "runs" if private else out / "runs"
    start = time.perf_counter()
    results, skipped, private_skipped = [], [], []
    for scenario in chosen:
        for policy in policies:
            why = _skip_without_running(policy, scenario)
            if why is not None:
                skipped.append(f"{policy} on {scenario.id}: {why}")
                private_skipped.append(skipped[-1])
                continue
            try:
                sc = scenario
                if seeds_file is not None:
                    sc = scenario.with_seeds(read_seeds_file(seeds_file, scenario.id))
                seeds = run_seeds(sc, episodes)
                path = runs / runs_file_name(scenario.id, policy, seeds)
                res = None if verify else complete_result(path, sc, policy, seeds)
                if res is None:
                    res = run(
                        scenario.id,
                        policy,
                        path,
                        episodes=episodes,
                        seeds_file=seeds_file,
                        workers=workers,
                        progress=progress,
                        allow_code=allow_code,
                        sandbox=None if policy in baselines.available() else sandbox,
                        rerun_invalid=rerun_invalid,
                        verify=verify,
                        failure_log=out / "private" / "failures.log",
                    )
            except Exception as err:  # noqa: BLE001 - one bad pair never stops the board
                if policy in baselines.available() and not isinstance(err, ValueError):
                    raise  # a baseline's own bug
                # a baseline that declines this config (explore_exploit needs unknown scales),
                # a policy whose spaces do not fit, a file that fails validation, code that raises
                reason = f"{policy} on {scenario.id}: {type(err).__name__}: {err}"
                private_skipped.append(reason)
                # a reason may quote seeds, and code's own words are never published
                public = f"{policy} on {scenario.id}: {type(err).__name__} (see private/)"
                skipped.append(public if private or is_code_spec(policy) else reason)
                if (scenario.id, policy) in required:
                    raise ValueError(reason) from None
                continue
            res["runs_file"] = None if private else f"runs/{path.name}"
            results.append(res)
    missing = required - {(res["scenario"], res["policy"]) for res in results}
    if missing:
        raise ValueError(f"cannot run {sorted(missing)}: {'; '.join(private_skipped)}")
    rows = [row for res in results for row in rows_for(res)]
    files = {(res["scenario"], res["policy"]): res["runs_file"] for res in results}
    labels = policy_labels({row["policy"] for row in rows})
    for row in rows:
        row["runs_file"] = files[(row["scenario"], row["policy"])]
        row["label"] = labels[row["policy"]]
    references = load_references()
    normalise(rows, references)
    header = {
        "suite": suite,
        "scenarios": [sc.id for sc in chosen],
        "policies": policies,
        "git_commit": git_commit(),
        "hardware": hardware(),
        "skipped": skipped,
        "versions": versions(),
        "reference_commits": {
            sc.id: references[sc.id]["git_commit"] for sc in chosen if sc.id in references
        },
        "private_seeds": private,
        "seeds_sha256": _sha256(seeds_file) if private else None,
        "wall_time_s": round(time.perf_counter() - start, 2),
    }
    if extra_header:
        header.update(extra_header)
    write_atomic(out / "private" / "skipped.json", private_skipped)
    if private:
        write_atomic(out / "private" / "marl_eval.json", marl_eval_export(results))
    else:
        write_atomic(out / "marl_eval.json", marl_eval_export(results))
    with open(out / "leaderboard.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    (out / "LEADERBOARD.md").write_text(markdown(rows, header))
    header["plots"] = plots(rows, results, out)
    board = {"header": header, "rows": rows}
    write_atomic(out / "leaderboard.json", board)

    write_index(board, out)
    return board


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m eval.leaderboard",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--suite", required=True, help="suite name (eval/leaderboard/suites/NAME.toml)"
    )
    parser.add_argument("--policies", required=True, help="comma-separated policy SPECs")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--scenarios", default=None, help="comma-separated scenario ids only")
    parser.add_argument("--envs", default=None, help="comma-separated env ids only")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--episodes", type=int, default=None)
    parser.add_argument("--seeds-file", default=None)
    add_policy_arguments(parser)
    parser.add_argument(
        "--rerun-invalid", action="store_true", help="discard invalid runs files and rerun"
    )
    parser.add_argument(
        "--verify", type=int, default=0, help="rerun N stored episodes of each reused runs file"
    )
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)

    def split(text):
        return [p.strip() for p in text.split(",") if p.strip()] if text else None

    try:
        board = build(
            args.suite,
            split(args.policies) or [],
            args.out,
            args.workers,
            args.episodes,
            args.seeds_file,
            progress=not args.quiet,
            scenarios=split(args.scenarios),
            envs=split(args.envs),
            allow_code=args.allow_code,
            sandbox=sandbox_limits(args),
            rerun_invalid=args.rerun_invalid,
            verify=args.verify,
        )
    except ValueError as err:
        print(f"error: {terminal_text(err)}", file=sys.stderr)
        return 2
    print(markdown(board["rows"], board["header"]))
    for line in board["header"]["skipped"]:
        print(f"skipped: {terminal_text(line)}", file=sys.stderr)
    print(
        f"wrote {args.out}/LEADERBOARD.md, leaderboard.json, leaderboard.csv, marl_eval.json and "
        f"{len(board['header']['plots'])} plots"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
