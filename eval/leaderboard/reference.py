"""Reference scores per scenario, stored with the suite:
 ``eval/leaderboard/suites/NAME.reference.json``.

    python -m eval.leaderboard.reference --suite NAME [--scenarios ID,...] [--workers W] [--runs
    DIR]

For every scenario of the suite: the primary metric's IQM on the scenario's public seeds of
``random`` and of every analytic baseline that runs on it (``baselines.supporting``; a baseline
that declines the scenario's config is left out), oriented by the metric's direction (the env's
record), the best of them, and the commit, hardware and versions that produced them
(``eval.provenance``). The runs go to ``--runs`` (resumed there) or to a temporary folder.
``--scenarios`` recomputes only those scenarios and keeps the others of the stored file; each
recomputed one records its own ``git_commit``, hardware, versions and command (a scenario
without them was made by the file's).

Every board normalises with these, whatever its ``--policies`` (0 = random, 1 = the best
analytic baseline): ``normalised_score`` gives None with a reason, never a number, where the
reference is missing, was made for another config, seeds or metric, or is degenerate (the best
analytic baseline no better than random, as on ``td-smoke`` where random captures most).
"""

from __future__ import annotations

import marl_sampling  # noqa: F401  (first: the numerics mode, before numpy loads)

# isort: split

import argparse
import math
import pathlib
import sys
import tempfile

import baselines
from eval.leaderboard.results import read_json, runs_file_name
from eval.leaderboard.run import run
from eval.leaderboard.stats import interval_estimates
from eval.leaderboard.suites import SUITE_DIR, load_suite
from eval.metrics import higher_is_better, primary
from eval.provenance import git_commit, hardware, versions, write_atomic

REFERENCE_FORMAT = "marl_sampling-reference"


def reference_path(suite: str) -> pathlib.Path:
    return SUITE_DIR / f"{suite}.reference.json"


def compute(suite: str, runs_dir, workers=None, progress=False, only=None) -> dict:
    """The reference of ``suite`` (the scenarios' public seeds), running what is missing;
    ``only``: the ids of the scenarios to compute (the others are left out), or None for all."""

    commit = git_commit()  # the code that runs is the code imported now
    runs_dir = pathlib.Path(runs_dir)
    scenarios = {}
    chosen = load_suite(suite)
    if only is not None:
        unknown = sorted(set(only) - {sc.id for sc in chosen})
        if unknown:
            raise ValueError(f"scenarios {unknown} are not in suite {suite!r}")
        chosen = [sc for sc in chosen if sc.id in only]
    for sc in chosen:
        metric = primary(sc.env)
        higher = higher_is_better(sc.env, metric)
        scores = {}
        for name in baselines.supporting(sc.env):
            path = runs_dir / runs_file_name(sc.id, name, sc.seeds)
            try:
                res = run(sc.id, name, path, workers=workers, progress=progress)
            except ValueError:
                continue  # declines this config (explore_exploit needs unknown scales)
            values = [e["metrics"][metric] for e in res["episodes"] if e["failure"] is None]
            if values:
                scores[name] = interval_estimates(values)["iqm"]
        analytic = {k: v for k, v in scores.items() if k != "random"}
        best = None
        if analytic:
            pick = max if higher else min
            name = pick(sorted(analytic), key=lambda k: analytic[k])
            best = {"policy": name, "iqm": analytic[name]}
        scenarios[sc.id] = {
            "env": sc.env,
            "config": sc.config,
            "seeds": list(sc.seeds),
            "metric": metric,
            "higher_is_better": higher,
            "random": scores.get("random"),
            "best": best,
            "baselines": scores,
        }
    return {
        "format": REFERENCE_FORMAT,
        "suite": suite,
        "git_commit": commit,
        "hardware": hardware(),
        "versions": versions(),
        "command": f"python -m eval.leaderboard.reference --suite {suite}",
        "scenarios": scenarios,
    }


def load_references() -> dict:
    """Scenario id -> its stored reference (with ``suite`` and ``git_commit`` added), over every
    ``eval/leaderboard/suites/*.reference.json``."""

    found = {}
    for path in sorted(SUITE_DIR.glob("*.reference.json")):
        data = read_json(path, "reference file")
        if not isinstance(data, dict) or data.get("format") != REFERENCE_FORMAT:
            raise ValueError(f"{path}: not a {REFERENCE_FORMAT} file")
        for sid, ref in data["scenarios"].items():
            commit = ref.get("git_commit", data["git_commit"])
            found[sid] = {**ref, "suite": data["suite"], "git_commit": commit}
    return found


def normalised_score(value, scenario, metric: str, references: dict):
    """(score, reason): 0 = random, 1 = the best analytic baseline of the stored reference, in
    the metric's direction; (None, reason) where the reference cannot normalise."""
    ref = references.get(scenario.id)
    if ref is None:
        return None, "no reference score (python -m eval.leaderboard.reference)"
    if ref["metric"] != metric or ref["config"] != scenario.config:
        return None, "the reference was made for another metric or config"
    if list(ref["seeds"]) != list(scenario.seeds):
        return None, "the reference was made on other seeds"
    if ref["random"] is None or ref["best"] is None:
        return None, "the reference lacks random or an analytic baseline"
    sign = 1.0 if ref["higher_is_better"] else -1.0
    gap = sign * (ref["best"]["iqm"] - ref["random"])
    scale = max(1.0, abs(ref["random"]), abs(ref["best"]["iqm"]))
    if not gap > 1e-9 * scale:
        return None, (
            f"degenerate reference: the best analytic baseline ({ref['best']['policy']}) is no "
            "better than random"
        )
    if value is None or not math.isfinite(value):
        return None, "no finite score"
    return sign * (value - ref["random"]) / gap + 0.0, None


def merged(stored: dict, new: dict) -> dict:
    """``stored`` (a suite's reference file) with the scenarios of ``new`` (``compute`` with
    ``only``) replaced, each stamped with the commit, hardware, versions and command that made
    it; the other scenarios keep the file's, in the suite's order."""

    if stored.get("format") != REFERENCE_FORMAT or stored.get("suite") != new["suite"]:
        raise ValueError(f"the stored reference is not a {new['suite']!r} reference file")
    command = f"{new['command']} --scenarios {','.join(new['scenarios'])}"
    stamp = {k: new[k] for k in ("git_commit", "hardware", "versions")}
    scenarios = {}
    for sc in load_suite(new["suite"]):
        if sc.id in new["scenarios"]:
            scenarios[sc.id] = {**new["scenarios"][sc.id], **stamp, "command": command}
        elif sc.id in stored["scenarios"]:
            scenarios[sc.id] = stored["scenarios"][sc.id]
    return {**stored, "scenarios": scenarios}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m eval.leaderboard.reference",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--suite", required=True, help="suite name (eval/leaderboard/suites/NAME.toml)"
    )
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--runs", default=None, help="keep (and resume) the runs in this folder")
    parser.add_argument(
        "--scenarios", default=None, help="comma-separated ids: recompute these only, keep the rest"
    )
    parser.add_argument(
        "--out", default=None, help="default eval/leaderboard/suites/NAME.reference.json"
    )
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    only = None if args.scenarios is None else [s for s in args.scenarios.split(",") if s]
    out = pathlib.Path(args.out) if args.out else reference_path(args.suite)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            ref = compute(args.suite, args.runs or tmp, args.workers, not args.quiet, only)
        if only is not None:
            ref = merged(read_json(reference_path(args.suite), "reference file"), ref)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    write_atomic(out, ref)
    for sid, r in ref["scenarios"].items():
        best = r["best"] or {"policy": "-", "iqm": float("nan")}
        print(f"{sid}: random {r['random']}, best {best['policy']} {best['iqm']}")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
