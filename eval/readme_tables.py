"""The README's board and speed tables, drawn from stored results: ``marl-sampling readme-tables``.

    marl-sampling readme-tables                     rewrite README.md's two tables
    marl-sampling readme-tables --board out/board   first merge a board's rows into the store
    marl-sampling readme-tables --check             exit 1 if README.md's tables are not these

README.md holds each table between two markers, ``<!-- readme-tables: NAME -->`` and
``<!-- readme-tables: end -->``; everything between them is written here, never by hand:

* ``board``: the primary-metric rows of the ``dissertation`` suite's leaderboard, stored in
  ``docs/leaderboard.json`` (``{"header", "rows"}``, each row as ``eval.leaderboard`` writes it
  in ``leaderboard.json``, plus ``source``: the board it came from), drawn by
  ``eval.leaderboard.markdown``, the board's own Markdown. ``--board DIR`` (or a
  ``leaderboard.json``) first merges that board's primary rows into the store: a row replaces
  the stored row of the same scenario and policy, a new one follows its scenario's rows.
* ``speed``: the figures of ``SPEED_ROWS`` from ``docs/speed.json``, the record that
  ``python -m eval.perf NAME --record docs/speed.json`` and ``python -m eval.perf.flight
  --record docs/speed.json`` update (``eval.perf.record``); a figure the record lacks is an
  error naming it.

``tests/test_readme_tables.py`` checks that README.md's tables are what this writes, so that a
hand edit of a table fails.
"""

from __future__ import annotations

import argparse
import difflib
import json
import pathlib
import re
import sys

from eval.leaderboard.board import markdown
from eval.perf.timing import SPEED_FORMAT
from eval.provenance import write_atomic

ROOT = pathlib.Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
BOARD_STORE = ROOT / "docs" / "leaderboard.json"
SPEED_RECORD = ROOT / "docs" / "speed.json"
BOARD_SUITE = "dissertation"

#: The Speed table: (benchmark, label of its row in the speed record, what the README calls it).
SPEED_ROWS = [
    ("dynamics", "rk4_step numba, N=  1 (vehicle-RK4-steps/s)", "`rk4_step`, N = 1, Dryden gusts"),
    ("dynamics", "rk4_step numba, N=100 (vehicle-RK4-steps/s)", "`rk4_step`, N = 100"),
    (
        "dynamics",
        "fleet quadrotor, N=10, dt=0.03 s (env-steps/s)",
        "fleet, N = 10, 6-DOF (6 inner steps, FL control, gusts, mutual downwash)",
    ),
    (
        "target_detection",
        "target_detection_v0 kinematic, N=10, n=50, random actions (env-steps/s)",
        "`target_detection_v0`, N = 10, kinematic, random actions",
    ),
    (
        "target_detection",
        "target_detection_v0 quadrotor, N=10, n=50, random actions (env-steps/s)",
        "`target_detection_v0`, quadrotor mode in gusts",
    ),
    (
        "gp_coverage",
        "gp_coverage_v0 default, window 345 measurements (env-steps/s)",
        "`gp_coverage_v0`, default scenario, largest window",
    ),
    (
        "proximity",
        "proximity_flight_v0, N=3, K=1, random (env-steps/s)",
        "`proximity_flight_v0`, 3 lower + 1 upper vehicle, estimators",
    ),
    (
        "vector",
        "target_detection_v0 kinematic N=10, B= 256 (env-steps/s)",
        "`make_vec` `target_detection_v0`, B = 256, kinematic",
    ),
    (
        "vector",
        "target_detection_v0 quadrotor N=10, B= 256 (env-steps/s)",
        "`make_vec` `target_detection_v0`, B = 256, quadrotor mode",
    ),
    (
        "vector",
        "proximity_flight_v0, B= 256 (env-steps/s)",
        "`make_vec` `proximity_flight_v0`, B = 256",
    ),
    (
        "quadrotor_wind_v0",
        "quadrotor_wind_v0 hover, vector env B = 256 (env-steps/s)",
        "hover, rotor actions, vector env, B = 256 (`eval.perf.flight`)",
    ),
    (
        "train",
        "BenchMARL MAPPO, B=200: end to end (agent-steps/s)",
        "BenchMARL MAPPO on `target_detection_v0`, N = 10, collection and updates",
    ),
]

_BEGIN = "<!-- readme-tables: {} -->"
_END = "<!-- readme-tables: end -->"


def read_json(path, fmt: str | None = None) -> dict:
    """The JSON object at ``path``; with ``fmt``, its ``format`` must be ``fmt``."""
    path = pathlib.Path(path)
    data = json.loads(path.read_text())
    if fmt is not None and data.get("format") != fmt:
        raise ValueError(f"{path}: format {data.get('format')!r}, expected {fmt!r}")
    return data


def figure_text(value: float) -> str:
    """``value`` at 3 significant digits, with thousands separators: ``21,300``, ``3.5``."""
    rounded = float(f"{value:.3g}")
    return f"{rounded:,.0f}" if abs(rounded) >= 100 else f"{rounded:g}"


def unit_of(label: str) -> str:
    """The unit a speed row's label ends with, ``"... (env-steps/s)"``; ``x`` for a ratio."""
    found = re.search(r"\(([^()]*)\)$", label)
    return found.group(1) if found else "x"


def speed_table(record: dict) -> str:
    """The README's Speed table from a speed record (``eval.perf.record``'s format)."""
    lines = [
        "| benchmark | what | figure |",
        "|---|---|---|",
    ]
    hardware = set()
    for benchmark, label, what in SPEED_ROWS:
        row = record.get("benchmarks", {}).get(benchmark, {}).get(label)
        if row is None:
            raise ValueError(f"speed record: no figure {label!r} of benchmark {benchmark!r}")
        unit = unit_of(label)
        figure = (
            f"{figure_text(row['value'])}x"
            if unit == "x"
            else (f"{figure_text(row['value'])} {unit}")
        )
        lines.append(f"| `{benchmark}` | {what} | {figure} |")
        hardware.add(row["hardware"])
    lines += [
        "",
        f"On {', '.join(sorted(hardware))}, the best of three runs (`eval.perf.rate`); each "
        "figure's command, commit and versions: [`docs/speed.json`](docs/speed.json); how they "
        "were measured, and earlier figures: [`docs/speed-log.md`](docs/speed-log.md).",
    ]
    return "\n".join(lines)


def board_table(store: dict) -> str:
    """The README's board table: the stored rows as ``eval.leaderboard.markdown`` draws them
    (its table and the metrics' directions, without its title and commit line)."""
    text = markdown(store["rows"], store["header"])
    lines = text.splitlines()
    return "\n".join(lines[lines.index(next(x for x in lines if x.startswith("| scenario"))) :])


def merge_board(store: dict, board: dict, source: str) -> dict:
    """``store`` with ``board``'s primary rows merged in (``source`` recorded on each): a row
    replaces the stored row of the same scenario and policy, a new row follows its scenario's
    stored rows (or goes last)."""
    if board.get("header", {}).get("suite") != store["header"]["suite"]:
        raise ValueError(
            f"--board: suite {board.get('header', {}).get('suite')!r}, the README's board is "
            f"{store['header']['suite']!r}"
        )
    rows = list(store["rows"])
    stamp = {k: board["header"].get(k) for k in ("git_commit", "hardware")}
    for new in (r for r in board["rows"] if r.get("primary")):
        new = {**new, "source": {**stamp, "board": source}}
        key = (new["scenario"], new["policy"])
        at = [i for i, r in enumerate(rows) if (r["scenario"], r["policy"]) == key]
        if at:
            rows[at[0]] = new
            continue
        same = [i for i, r in enumerate(rows) if r["scenario"] == new["scenario"]]
        rows.insert(same[-1] + 1 if same else len(rows), new)
    return {**store, "rows": rows}


def render(text: str, tables: dict[str, str]) -> str:
    """``text`` with each named table written between its markers (both must be there)."""
    for name, table in tables.items():
        begin = _BEGIN.format(name)
        if text.count(begin) != 1:
            raise ValueError(f"README: expected one {begin!r}, found {text.count(begin)}")
        start = text.index(begin) + len(begin)
        end = text.find(_END, start)
        if end < 0:
            raise ValueError(f"README: no {_END!r} after {begin!r}")
        text = text[:start] + "\n" + table + "\n" + text[end:]
    return text


def tables(board_store=BOARD_STORE, speed_record=SPEED_RECORD) -> dict[str, str]:
    """The tables ``render`` writes, from the stored board and speed record."""
    return {
        "board": board_table(read_json(board_store)),
        "speed": speed_table(read_json(speed_record, SPEED_FORMAT)),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="marl-sampling readme-tables",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--board",
        metavar="DIR",
        default=None,
        help="a board folder (or its leaderboard.json) whose primary rows are merged into the "
        "stored board first",
    )
    parser.add_argument(
        "--check", action="store_true", help="write nothing; exit 1 if README.md's tables differ"
    )
    parser.add_argument("--readme", default=str(README), help="the README to rewrite")
    parser.add_argument("--board-store", default=str(BOARD_STORE), help="the stored board")
    parser.add_argument("--speed-record", default=str(SPEED_RECORD), help="the speed record")
    args = parser.parse_args(argv)
    try:
        if args.board:
            path = pathlib.Path(args.board)
            path = path / "leaderboard.json" if path.is_dir() else path
            store = merge_board(read_json(args.board_store), read_json(path), str(path))
            write_atomic(args.board_store, store)
        readme = pathlib.Path(args.readme)
        old = readme.read_text()
        new = render(old, tables(args.board_store, args.speed_record))
    except (OSError, ValueError, KeyError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.check:
        if new != old:
            diff = difflib.unified_diff(
                old.splitlines(), new.splitlines(), "README.md", "written", lineterm=""
            )
            print("\n".join(diff))
            print("README.md's tables differ: run marl-sampling readme-tables", file=sys.stderr)
            return 1
        return 0
    if new != old:
        readme.write_text(new)
    print(f"wrote {readme}'s tables" if new != old else f"{readme}'s tables are up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
