"""Add a submitted policy directory to a board:

    python -m eval.leaderboard.submit DIR --suite NAME --board BOARD_DIR [--seeds-file private.json]
        [--scenarios ID,ID] [--workers W] [--no-sandbox] [--require-isolation]
        [--memory-mb ...] [--act-s ...] [--lock-timeout S]

``DIR`` is a policy directory (``manifest.json`` + safetensors weights, read defensively by
``eval.leaderboard.policies``; code is never accepted). Submitting is all or nothing, under the
board's lock (``BOARD_DIR/board.lock``, waited for up to ``--lock-timeout`` seconds) from reading
the board to writing it:

1. the two files are read once each (regular files with one name inside ``DIR``: a symlink, a
   hard link or a special file is refused before anything is hashed), the manifest and the
   weights validated, and the policy built for the env of every board scenario it was trained
   on (there must be one);
2. the bytes are copied into the board's own store, ``BOARD_DIR/store/ID/``, where ``ID`` is
   the SHA-256 of the manifest's and the weights' SHA-256 (``submission_id``): the submission
   is ``policy:BOARD_DIR/store/ID`` from then on, its results are keyed by it, and the board
   never reads ``DIR`` again (a changed directory is a new submission; the same bytes again
   change nothing);
3. it is evaluated in the sandbox (``eval.leaderboard.sandbox``, the default here) on those
scenarios, on
   the suite's seeds or on the private seeds of ``--seeds-file``, and its rows are added to the
   board (``eval.leaderboard.board``; the policies already on it are reused from their complete
   result files, never loaded again). A board built on private seeds keeps its per-episode results
   in ``BOARD_DIR/private/`` and publishes no seed.

Any invalid submission (a file refused, a policy that does not fit any of the board's scenarios,
one that cannot start in its sandbox) exits with code 2 and leaves the board unchanged. A board
whose ``leaderboard.json`` header is malformed is refused the same way.

The header's ``submissions`` records each submission's ``id``, SPEC, env, the SHA-256 of its
manifest and weights and the path it was submitted from (``source``), and the seeds file's
SHA-256 (``seeds_sha256``): anyone holding the seeds reproduces the rows with this command on a
copy of the same directory.
"""

from __future__ import annotations

import argparse
import hashlib
import pathlib
import shutil
import sys
import tempfile

from pydantic import BaseModel, ConfigDict, Field, ValidationError

import marl_sampling
from eval.leaderboard.board import board_lock, build, select_scenarios
from eval.leaderboard.policies import (
    PolicyLoadError,
    load_policy_dir,
    read_policy_files,
    validation_message,
)
from eval.leaderboard.results import ResultFileError, read_json
from eval.leaderboard.run import add_policy_arguments, sandbox_limits
from eval.leaderboard.text import estimate_text, terminal_text

SHA256 = r"^[0-9a-f]{64}$"


class Submission(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid")
    id: str | None = Field(default=None, pattern=SHA256)
    policy: str
    env_id: str
    manifest_sha256: str = Field(pattern=SHA256)
    weights_sha256: str = Field(pattern=SHA256)
    source: str | None = None


class BoardHeader(BaseModel):
    """What ``submit`` reads of a board's header (other keys are rewritten by the board)."""

    model_config = ConfigDict(strict=True, extra="allow")
    suite: str
    scenarios: list[str]
    policies: list[str]
    private_seeds: bool
    submissions: list[Submission] = []


def submission_id(manifest_sha256: str, weights_sha256: str) -> str:
    """The content address of a submission: SHA-256 of its two files' SHA-256 (hex, joined)."""
    return hashlib.sha256(f"{manifest_sha256}:{weights_sha256}".encode()).hexdigest()


def read_submission(policy_dir):
    """(record, manifest, {file name: bytes}) of a policy directory, after every check of
    ``eval.leaderboard.policies.read_policy_files``."""

    manifest, manifest_raw, weights_raw = read_policy_files(policy_dir)
    record = {
        "env_id": manifest.env_id,
        "manifest_sha256": hashlib.sha256(manifest_raw).hexdigest(),
        "weights_sha256": hashlib.sha256(weights_raw).hexdigest(),
    }
    record["id"] = submission_id(record["manifest_sha256"], record["weights_sha256"])
    files = {"manifest.json": manifest_raw, manifest.weights: weights_raw}
    return record, manifest, files


def read_header(board_dir, suite: str, seeds_file) -> BoardHeader | None:
    """The validated header of the board in ``board_dir`` (None for a new board)."""

    existing = pathlib.Path(board_dir) / "leaderboard.json"
    if not existing.exists():
        return None
    try:
        data = read_json(existing, "board")
        if not isinstance(data, dict):
            raise ValueError(f"{existing}: not a board (holds {type(data).__name__})")
        header = BoardHeader.model_validate(data.get("header"))
    except ResultFileError as err:
        raise ValueError(f"{existing}: not a board ({err})") from None
    except ValidationError as err:
        raise ValueError(validation_message(err, f"{existing}: not a board: header")) from None
    if header.suite != suite:
        raise ValueError(f"{existing} is a board of suite {header.suite!r}, not {suite!r}")
    if header.private_seeds != (seeds_file is not None):
        raise ValueError(f"{existing}: public and private seeds cannot share a board")
    return header


def _store(board_dir: pathlib.Path, sid: str, files: dict) -> tuple[pathlib.Path, bool]:
    """``BOARD_DIR/store/ID`` holding ``files`` (written through a temporary folder and a
    rename); True if this call created it."""
    store = board_dir / "store"
    final = store / sid
    if final.is_dir():
        return final, False
    store.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{sid[:12]}-", dir=store))
    for name, data in files.items():
        (tmp / name).write_bytes(data)
    tmp.rename(final)
    return final, True


def submit(
    policy_dir, suite: str, board_dir, seeds_file=None, sandbox=None, scenarios=None, workers=None,
    progress=False, lock_timeout: float = 600.0,
) -> dict:  # fmt: skip
    """Evaluate ``policy_dir`` and add it to the board in ``board_dir``; returns the board, whose
    header's ``submission`` is this submission's record. ``ValueError`` (the board unchanged)
    for an invalid submission."""

    board_dir = pathlib.Path(board_dir).resolve()
    with board_lock(board_dir, lock_timeout):
        header = read_header(board_dir, suite, seeds_file)
        record, manifest, files = read_submission(policy_dir)
        scenarios = scenarios or (header.scenarios if header else None)
        chosen = select_scenarios(suite, scenarios)
        mine = [sc for sc in chosen if sc.env == manifest.env_id]
        if not mine:
            raise PolicyLoadError(
                f"{policy_dir}: trained on {manifest.env_id!r}; the board's scenarios are on "
                f"{sorted({sc.env for sc in chosen})}"
            )
        store, created = _store(board_dir, record["id"], files)
        try:
            for sc in mine:  # the policy fits every scenario of its env, before any run
                env = marl_sampling.make(sc.env, **sc.config)
                try:
                    load_policy_dir(store, env)
                except PolicyLoadError as err:
                    raise PolicyLoadError(f"{policy_dir} on {sc.id}: {err}") from None
                finally:
                    env.close()
            spec = f"policy:{store}"
            record = {"id": record["id"], "policy": spec, **record, "source": str(policy_dir)}
            policies = list(header.policies) if header else []
            submissions = [s.model_dump() for s in header.submissions] if header else []
            if spec not in policies:
                policies.append(spec)
            if record["id"] not in {s["id"] for s in submissions}:
                submissions.append(record)
            board = build(
                suite,
                policies,
                board_dir,
                workers=workers,
                seeds_file=seeds_file,
                progress=progress,
                scenarios=[sc.id for sc in chosen],
                sandbox=sandbox,
                extra_header={"submissions": submissions},
                locked=True,
                required=[(sc.id, spec) for sc in mine],
            )
        except BaseException:
            if created:
                shutil.rmtree(store, ignore_errors=True)
            raise
    board["header"]["submission"] = record
    return board


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m eval.leaderboard.submit",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("dir", help="the submitted policy directory")
    parser.add_argument(
        "--suite", required=True, help="suite name (eval/leaderboard/suites/NAME.toml)"
    )
    parser.add_argument("--board", required=True, help="the board's folder (created if new)")
    parser.add_argument("--seeds-file", default=None, help="private test seeds (JSON)")
    parser.add_argument("--scenarios", default=None, help="comma-separated scenario ids only")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument(
        "--lock-timeout", type=float, default=600.0, help="seconds to wait for the board's lock"
    )
    add_policy_arguments(parser, code=False, sandbox_default=True)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    scenarios = [s.strip() for s in args.scenarios.split(",")] if args.scenarios else None
    try:
        if not 0 <= args.lock_timeout <= 86400:
            raise ValueError(f"--lock-timeout must be 0 to 86400 s, got {args.lock_timeout}")
        board = submit(
            args.dir,
            args.suite,
            args.board,
            seeds_file=args.seeds_file,
            sandbox=sandbox_limits(args),
            scenarios=scenarios,
            workers=args.workers,
            progress=not args.quiet,
            lock_timeout=args.lock_timeout,
        )
    except ValueError as err:  # includes PolicyLoadError
        print(f"error: {terminal_text(err)}", file=sys.stderr)
        return 2
    spec = board["header"]["submission"]["policy"]
    rows = [r for r in board["rows"] if r["policy"] == spec and r["primary"]]
    for r in rows:
        failed = f", {r['failures']} failed" if r["failures"] else ""
        estimate = estimate_text(r["iqm"], r["ci_low"], r["ci_high"])
        print(f"{terminal_text(r['scenario'])}: {r['metric']} IQM {estimate} (95% CI){failed}")
    print(
        f"added {terminal_text(args.dir)} to {terminal_text(args.board)} as {spec}: {len(rows)} "
        "rows"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
