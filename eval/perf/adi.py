"""Speed of the ADI predict step of 4.2.2 (``marl_sampling.estimation.diffusion``), one core.

``perf_adi(seconds)`` times ``ADIDiffuser.step`` on the chapter-4 grid (50 x 50, dx = 0.2 m,
alpha = 0.5 m^2/s, dt = 0.03 s) against the twin in ``tests/twins/diffusion.py`` that solves the
same scheme with ``scipy.linalg.solve_banded``, one call per grid line (100 calls a step), and
the same twin with one call per half step (all 50 lines as right-hand sides), plus a single
50-unknown ``solve_banded`` call, to show where the per-line twin's time goes. Run it from a
checkout (the twins live in ``tests``): ``python -m eval.perf.adi [--seconds S]``.
"""

from __future__ import annotations

import eval.perf.threads  # noqa: F401  (first: one thread before numpy loads)

# isort: split

import argparse
import sys

import numpy as np
from scipy.linalg import solve_banded

from eval.perf.timing import rate
from marl_sampling.estimation.diffusion import ADIDiffuser

SHAPE, ALPHA, DT, DX = (50, 50), 0.5, 0.03, 0.2


def perf_adi(seconds: float) -> list[tuple[str, float]]:
    from tests.twins import diffusion as twin

    rng = np.random.default_rng(0)
    start = rng.uniform(0.5, 1.5, SHAPE)
    fast = ADIDiffuser(SHAPE, ALPHA, DT, DX)
    rows = twin.BandedADI(SHAPE, ALPHA, DT, DX, per_row=True)
    lines = twin.BandedADI(SHAPE, ALPHA, DT, DX, per_row=False)
    u = start.copy()
    state = {"rows": start.copy(), "lines": start.copy()}

    def step_rows():
        state["rows"] = rows.step(state["rows"])

    def step_lines():
        state["lines"] = lines.step(state["lines"])

    rhs = start[:, 0].copy()
    numba_rate = rate(lambda: fast.step(u), 1, seconds)
    rows_rate = rate(step_rows, 1, seconds)
    lines_rate = rate(step_lines, 1, seconds)
    call_rate = rate(lambda: solve_banded((1, 1), rows.ab_x, rhs), 1, seconds)
    return [
        ("ADIDiffuser.step numba, 50x50 (steps/s)", numba_rate),
        ("solve_banded per line twin, 50x50 (steps/s)", rows_rate),
        ("ratio numba / solve_banded per line", numba_rate / rows_rate),
        ("solve_banded one call per half step, 50x50 (steps/s)", lines_rate),
        ("ratio numba / solve_banded per half step", numba_rate / lines_rate),
        ("one solve_banded call, 50 unknowns (calls/s)", call_rate),
    ]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eval.perf.adi", description=__doc__)
    parser.add_argument("--seconds", type=float, default=1.0, help="minimum time per timed run")
    args = parser.parse_args(argv)
    for label, value in perf_adi(args.seconds):
        print(f"adi        {label:55s} {value:12,.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
