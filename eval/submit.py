"""Add a submitted policy directory to a board:

    python -m eval.submit DIR --suite NAME --board BOARD_DIR [--seeds-file private.json]
        [--scenarios ID,ID] [--workers W] [--no-sandbox] [--memory-mb ...] [--act-s ...]

``DIR`` is a policy directory (``manifest.json`` + safetensors weights, read defensively by
``eval.policies``; code is never accepted). It is evaluated in the sandbox (``eval.sandbox``,
the default here) on the suite's seeds, or on the private seeds of ``--seeds-file``, and its
rows are added to the board in ``BOARD_DIR`` (``eval.leaderboard``; the policies already on it
are reused from their result files, the board's scenarios kept). A board built on private seeds
keeps its per-episode results in ``BOARD_DIR/private/`` and publishes no seed.

The header's ``submissions`` records each submission's SPEC and the SHA-256 of its manifest and
weights, and the seeds file's SHA-256 (``seeds_sha256``): anyone holding the seeds reproduces the
rows with this command on a copy of the same directory. A directory that fails validation exits
with code 2 and changes nothing.
"""

from __future__ import annotations

import argparse
import hashlib
import pathlib
import sys


def submission_record(policy_dir) -> dict:
    """SPEC and content hashes of a (validated) policy directory."""
    from eval.policies import MAX_MANIFEST_BYTES, MAX_WEIGHTS_BYTES, read_manifest
    from eval.policies import read_regular_file as read

    root = pathlib.Path(policy_dir)
    manifest = read_manifest(root)
    return {
        "policy": f"ppo:{root}",
        "env_id": manifest.env_id,
        "manifest_sha256": hashlib.sha256(
            read(root, "manifest.json", MAX_MANIFEST_BYTES)
        ).hexdigest(),
        "weights_sha256": hashlib.sha256(
            read(root, manifest.weights, MAX_WEIGHTS_BYTES)
        ).hexdigest(),
    }


def submit(
    policy_dir, suite: str, board_dir, seeds_file=None, sandbox=None, scenarios=None, workers=None,
    progress=False,
) -> dict:  # fmt: skip
    """Evaluate ``policy_dir`` and add it to the board in ``board_dir``; returns the board."""
    from eval.leaderboard import build
    from eval.results import ResultFileError, read_json

    record = submission_record(policy_dir)
    board_dir = pathlib.Path(board_dir)
    policies, submissions = [], []
    existing = board_dir / "leaderboard.json"
    if existing.exists():
        try:
            header = read_json(existing, "board")["header"]
        except (ResultFileError, KeyError, TypeError) as err:
            raise ValueError(f"{existing}: not a board ({err})") from None
        if header.get("suite") != suite:
            raise ValueError(
                f"{existing} is a board of suite {header.get('suite')!r}, not {suite!r}"
            )
        if bool(header.get("private_seeds")) != (seeds_file is not None):
            raise ValueError(f"{existing}: public and private seeds cannot share a board")
        policies = list(header.get("policies", []))
        submissions = [s for s in header.get("submissions", []) if s["policy"] != record["policy"]]
        scenarios = scenarios or header.get("scenarios")
    if record["policy"] not in policies:
        policies.append(record["policy"])
    return build(
        suite,
        policies,
        board_dir,
        workers=workers,
        seeds_file=seeds_file,
        progress=progress,
        scenarios=scenarios,
        sandbox=sandbox,
        extra_header={"submissions": [*submissions, record]},
    )


def main(argv=None) -> int:
    from eval.leaderboard import estimate_text
    from eval.run import add_policy_arguments, sandbox_limits

    parser = argparse.ArgumentParser(
        prog="python -m eval.submit",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("dir", help="the submitted policy directory")
    parser.add_argument("--suite", required=True, help="suite name (eval/suites/NAME.toml)")
    parser.add_argument("--board", required=True, help="the board's folder (created if new)")
    parser.add_argument("--seeds-file", default=None, help="private test seeds (JSON)")
    parser.add_argument("--scenarios", default=None, help="comma-separated scenario ids only")
    parser.add_argument("--workers", type=int, default=None)
    add_policy_arguments(parser, code=False, sandbox_default=True)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    scenarios = [s.strip() for s in args.scenarios.split(",")] if args.scenarios else None
    try:
        board = submit(
            args.dir,
            args.suite,
            args.board,
            seeds_file=args.seeds_file,
            sandbox=sandbox_limits(args),
            scenarios=scenarios,
            workers=args.workers,
            progress=not args.quiet,
        )
    except ValueError as err:  # includes PolicyLoadError
        print(f"error: {err}", file=sys.stderr)
        return 2
    spec = f"ppo:{pathlib.Path(args.dir)}"
    rows = [r for r in board["rows"] if r["policy"] == spec and r["primary"]]
    for r in rows:
        failed = f", {r['failures']} failed" if r["failures"] else ""
        estimate = estimate_text(r["iqm"], r["ci_low"], r["ci_high"])
        print(f"{r['scenario']}: {r['metric']} IQM {estimate} (95% CI){failed}")
    skipped = [s for s in board["header"]["skipped"] if s.startswith(spec + " on ")]
    for s in skipped:
        print(f"skipped: {s}", file=sys.stderr)
    print(f"added {spec} to {args.board}: {len(rows)} rows, {len(skipped)} scenarios skipped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
