"""Speed of the incremental mapping error: ``python -m eval.perf_gp [--seconds S]`` (one core).

Scenario (assumed; the text gives only "five vehicles" and the dip at x = y = 0 km, t = 12 h for
Fig. 5.7): ``DipScales()`` defaults, a 30 x 30 grid on [-5, 5]^2 km, five vehicles taking one
measurement each every 0.25 h for a 24 h episode, random-walk positions (0.3 km steps, clipped to
the domain), noise variance 0.01, ``GPMap``'s default correlation threshold 1e-6. The largest
window of that episode (printed) is about 425 measurements (t near 24 h). Past t ~ 35 h the dip
has left the window and tau = 4 h stays constant, so the window is steady at the same size:
the timed ``GPMap`` step (append 5, drop stale, error on the 900 grid points) runs there,
continuing the random walk, so every timed call is a real step at the largest window.

Baselines at the same measurement set, each a full recompute per step:

* NumPy/SciPy: (2.6) with whole-array NumPy (``tests/twins/gp.full_recompute_error``),
  Cholesky of M, one triangular solve with 900 right-hand sides;
* this package's ``mapping_error`` (numba covariance kernel, same linear algebra), the best a
  from-scratch step can do here: the incremental map saves the covariance evaluations and the
  O(n^3) factorisation, not the O(n^2 G) solve, which both pay.

Each figure is ``eval.perf.rate``'s best of three runs of at least ``--seconds``.
"""

from __future__ import annotations

import argparse  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402

from eval.perf import rate  # first: it pins BLAS to one thread before NumPy loads

DT_H = 0.25
EPISODE_H = 24.0
N_VEHICLES = 5
HALF_WIDTH_KM = 5.0
STEP_KM = 0.3
NOISE_VARIANCE = 0.01


def _walker(rng):
    pos = rng.uniform(-HALF_WIDTH_KM, HALF_WIDTH_KM, (N_VEHICLES, 2))

    def next_points(t):
        nonlocal pos
        pos = np.clip(pos + rng.normal(0.0, STEP_KM, pos.shape), -HALF_WIDTH_KM, HALF_WIDTH_KM)
        return np.column_stack([pos, np.full(N_VEHICLES, t)])

    return next_points


def perf_gpmap(seconds: float, grid_n: int = 30, threshold: float = 1e-6) -> list:
    """GPMap step against full recomputes on a grid_n x grid_n grid (module docstring)."""
    from marl_sampling.estimation.gp import GPMap, mapping_error
    from marl_sampling.fields.scales import DipScales
    from tests.twins import gp as twin

    scales = DipScales()
    g = np.linspace(-HALF_WIDTH_KM, HALF_WIDTH_KM, grid_n)
    X, Y = np.meshgrid(g, g, indexing="ij")
    grid = np.column_stack([X.ravel(), Y.ravel()])
    rng = np.random.default_rng(0)
    walk = _walker(rng)
    gmap = GPMap(grid, scales, NOISE_VARIANCE, correlation_threshold=threshold)

    step = 0
    largest = 0
    while step * DT_H < EPISODE_H:  # the 24 h episode: its largest window
        t = step * DT_H
        gmap.append(walk(t))
        gmap.drop_stale(t)
        largest = max(largest, len(gmap))
        step += 1
    while step * DT_H < 40.0:  # on to the steady window (tau = 4 h everywhere in it)
        t = step * DT_H
        gmap.append(walk(t))
        gmap.drop_stale(t)
        step += 1

    state = {"step": step}

    def gp_step():
        t = state["step"] * DT_H
        gmap.append(walk(t))
        gmap.drop_stale(t)
        gmap.error_at(t)
        state["step"] += 1

    points = gmap.points
    t_now = float(points[:, 2].max())
    query = np.column_stack([grid, np.full(len(grid), t_now)])
    n = len(points)
    incremental = rate(gp_step, 1, seconds)
    full_numpy = rate(
        lambda: twin.full_recompute_error(query, points, scales, NOISE_VARIANCE), 1, seconds
    )
    full_numba = rate(lambda: mapping_error(query, points, scales, NOISE_VARIANCE), 1, seconds)
    tag = f"{grid_n}x{grid_n}, threshold {threshold:g}"
    return [
        (f"[{tag}] largest window in the 24 h episode (measurements)", float(largest)),
        (f"[{tag}] window while timing, start / end (measurements)", float(n)),
        (f"[{tag}] GPMap step: append 5, drop, error on the grid (ms/step)", 1e3 / incremental),
        (f"[{tag}] full NumPy/SciPy recompute (ms/step)", 1e3 / full_numpy),
        (f"[{tag}] full recompute, numba covariance (ms/step)", 1e3 / full_numba),
        (f"[{tag}] ratio full NumPy/SciPy / GPMap", incremental / full_numpy),
        (f"[{tag}] ratio full numba / GPMap", incremental / full_numba),
    ]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eval.perf_gp", description=__doc__)
    parser.add_argument("--seconds", type=float, default=1.0, help="minimum time per timed run")
    args = parser.parse_args(argv)
    for label, value in perf_gpmap(args.seconds):
        print(f"gpmap      {label:55s} {value:12,.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
