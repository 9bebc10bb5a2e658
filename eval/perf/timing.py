"""The speed benchmarks' clock: ``rate``, the best throughput of a call over three timed runs.

Importing it first (before NumPy) pins the thread counts to one (``eval.perf.threads``).
"""

from __future__ import annotations

import eval.perf.threads  # noqa: F401  (first: one thread before numpy loads)

# isort: split

import time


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
