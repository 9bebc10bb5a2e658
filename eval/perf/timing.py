"""The speed benchmarks' clock: ``rate``, the best throughput of a call over three timed runs;
and ``record``, the figures written into a JSON speed record (``docs/speed.json``).

Importing it first (before NumPy) pins the thread counts to one (``eval.perf.threads``).
"""

from __future__ import annotations

import eval.perf.threads  # noqa: F401  (first: one thread before numpy loads)

# isort: split

import json
import pathlib
import time

from eval.provenance import provenance, write_atomic


def rate(fn, work: float, seconds: float, clock=time.process_time) -> float:
    """Best throughput (work units per s) of ``fn`` over three runs of at least ``seconds``.

    ``clock``: this process's CPU time by default (the benchmarks run on one thread, where it is
    the wall time of an idle machine, and the shared development machines are seldom idle: other
    processes then slow the figure much less than the wall clock); ``time.perf_counter`` for a
    figure on several threads, whose CPU time would count each thread."""
    fn()
    best = 0.0
    for _ in range(3):
        calls, start = 0, clock()
        while True:
            fn()
            calls += 1
            elapsed = clock() - start
            if elapsed >= seconds:
                break
        best = max(best, calls * work / elapsed)
    return best


SPEED_FORMAT = "marl_sampling-speed"


def record(path, name: str, rows, seconds: float, command: str) -> None:
    """Write benchmark ``name``'s ``rows`` ((label, value) pairs) into the JSON speed record at
    ``path`` (a new file if there is none): ``{"format", "benchmarks": {name: {label: {"value",
    "git_commit", "hardware", "versions", "seconds", "command"}}}}``. Each row replaces the row
    of the same benchmark and label; the rows this run did not measure stay as they were."""
    path = pathlib.Path(path)
    data = json.loads(path.read_text()) if path.exists() else {"format": SPEED_FORMAT}
    if data.get("format") != SPEED_FORMAT:
        raise ValueError(f"--record: {path} is not a speed record (format {data.get('format')!r})")
    stamp = {**provenance(), "seconds": seconds, "command": command}
    entry = data.setdefault("benchmarks", {}).setdefault(name, {})
    for label, value in rows:
        entry[label] = {"value": float(value), **stamp}
    write_atomic(path, data)
