"""Speed of the incremental mapping error: ``python -m eval.perf.gp [--seconds S]`` (one core).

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

The end-of-episode figures of ``gp_coverage_v0`` (Fig. 5.7's space-time error, hourly slices
of the 20 x 20 map, each from the measurements correlated with it before and after) in the
soak's largest window (``eval.perf.soak``'s ``gp-largest-window``: 72 h, eight vehicles, threshold
1e-8, the same random walk): ``windowed_errors`` (one sliding ``GPMap``) against each slice
computed from scratch with ``mapping_error`` (what the env did before) and with the NumPy twin.

The sliding factor (``fields.covariance.WindowCholesky``) in that same largest window (784
measurements, 20 x 20 grid): a ``GPMap`` step, and its ``drop_stale`` alone, at the default
re-anchoring against ``reanchor=None`` (every drop a rank-m update of the time-ordered factor,
the method before); and ``windowed_errors`` with each.

Each figure is ``eval.perf.timing.rate``'s best of three runs of at least ``--seconds``.
"""

from __future__ import annotations

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from eval.perf.timing import rate  # first: it pins BLAS to one thread before NumPy loads

# isort: split

import functools
from unittest import mock

from marl_sampling.estimation import gp
from marl_sampling.estimation.gp import GPMap, mapping_error, windowed_errors
from marl_sampling.fields.covariance import REANCHOR_FRACTION, WindowCholesky, temporal_covariance
from marl_sampling.fields.scales import DipScales

DT_H = 0.25
EPISODE_H = 24.0
N_VEHICLES = 5
HALF_WIDTH_KM = 5.0
STEP_KM = 0.3
NOISE_VARIANCE = 0.01
LARGEST_WINDOW_VEHICLES = 8  # the soak's gp-largest-window


def _walker(rng, n_vehicles: int = N_VEHICLES):
    pos = rng.uniform(-HALF_WIDTH_KM, HALF_WIDTH_KM, (n_vehicles, 2))

    def next_points(t):
        nonlocal pos
        pos = np.clip(pos + rng.normal(0.0, STEP_KM, pos.shape), -HALF_WIDTH_KM, HALF_WIDTH_KM)
        return np.column_stack([pos, np.full(n_vehicles, t)])

    return next_points


def _largest_window(seed: int = 0):
    """The soak's largest window (module docstring): scales, threshold, the 20 x 20 cell-centre
    grid (G, 2), a 72 h random walk of eight vehicles (D, 3) and the hourly slice times."""

    hours, grid_n = 72.0, 20
    cells = -HALF_WIDTH_KM + (np.arange(grid_n) + 0.5) * (2 * HALF_WIDTH_KM / grid_n)
    X, Y = np.meshgrid(cells, cells, indexing="ij")
    walk = _walker(np.random.default_rng(seed), LARGEST_WINDOW_VEHICLES)
    points = np.concatenate([walk(step * DT_H) for step in range(1, int(hours / DT_H) + 1)])
    times = np.linspace(0.0, hours, int(hours) + 1)
    return DipScales(), 1e-8, np.column_stack([X.ravel(), Y.ravel()]), points, times


def perf_gpmap(seconds: float, grid_n: int = 30, threshold: float = 1e-6) -> list:
    """GPMap step against full recomputes on a grid_n x grid_n grid (module docstring)."""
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


def perf_windowed(seconds: float) -> list:
    """``windowed_errors`` against per-slice recomputes (module docstring)."""
    from tests.twins import gp as twin

    scales, threshold, grid, points, times = _largest_window()

    def per_slice(error):
        for t in times:
            q = np.column_stack([grid, np.full(len(grid), t)])
            near = points[temporal_covariance(q[:1], points, scales)[0] >= threshold]
            error(q, near, scales, NOISE_VARIANCE)

    rho = temporal_covariance(times, points, scales) >= threshold
    sizes = rho.sum(axis=1)
    runs = [np.flatnonzero(r) for r in rho]
    windows = sum(1 for r in runs if len(r) and r[-1] - r[0] + 1 == len(r))
    fast = rate(
        lambda: windowed_errors(grid, points, times, scales, NOISE_VARIANCE, threshold), 1, seconds
    )
    direct = rate(lambda: per_slice(mapping_error), 1, seconds)
    numpy = rate(lambda: per_slice(twin.full_recompute_error), 1, seconds)
    tag = f"72 h, {LARGEST_WINDOW_VEHICLES} vehicles, {len(times)} slices"
    return [
        (f"[{tag}] measurements per slice, largest", float(sizes.max())),
        (f"[{tag}] slices whose set is one window (sliding map)", float(windows)),
        (f"[{tag}] windowed_errors (s/episode)", 1.0 / fast),
        (f"[{tag}] per slice, mapping_error (s/episode)", 1.0 / direct),
        (f"[{tag}] per slice, NumPy/SciPy twin (s/episode)", 1.0 / numpy),
        (f"[{tag}] ratio per-slice mapping_error / windowed", fast / direct),
        (f"[{tag}] ratio per-slice NumPy / windowed", fast / numpy),
    ]


def perf_sliding(seconds: float) -> list:
    """``WindowCholesky``'s re-anchoring against plain updates (module docstring)."""

    scales, threshold, grid, points, times = _largest_window(seed=1)
    rows = []
    for reanchor in (REANCHOR_FRACTION, None):
        walk = _walker(np.random.default_rng(0), LARGEST_WINDOW_VEHICLES)
        gmap = gp.GPMap(grid, scales, NOISE_VARIANCE, threshold)
        gmap._factor = WindowCholesky(reanchor)
        state = {"step": 1}

        def gp_step(gmap=gmap, walk=walk, state=state, error=True):
            t = state["step"] * DT_H
            gmap.append(walk(t))
            start = time.perf_counter()
            gmap.drop_stale(t)
            state["drop"] = state.get("drop", 0.0) + time.perf_counter() - start
            state["step"] += 1
            if error:
                gmap.error_at(t)

        for _ in range(int(40.0 / DT_H)):  # past t = 35 h: the steady largest window
            gp_step(error=False)
        state["drop"], first = 0.0, state["step"]
        step_rate = rate(gp_step, 1, seconds)
        drop_ms = 1e3 * state["drop"] / (state["step"] - first)
        with mock.patch.object(gp, "WindowCholesky", functools.partial(WindowCholesky, reanchor)):
            windowed = rate(
                lambda: gp.windowed_errors(grid, points, times, scales, NOISE_VARIANCE, threshold),
                1,
                seconds,
            )
        tag = f"reanchor {reanchor}, window {len(gmap)}"
        rows += [
            (f"[{tag}] GPMap step (ms)", 1e3 / step_rate),
            (f"[{tag}] of which drop_stale, mean (ms)", drop_ms),
            (f"[{tag}] windowed_errors, 72 h (s/episode)", 1.0 / windowed),
        ]
    rows += [
        ("ratio step, updates only / re-anchored", rows[3][1] / rows[0][1]),
        ("ratio drop_stale, updates only / re-anchored", rows[4][1] / rows[1][1]),
        ("ratio windowed, updates only / re-anchored", rows[5][1] / rows[2][1]),
    ]
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eval.perf.gp", description=__doc__)
    parser.add_argument("--seconds", type=float, default=1.0, help="minimum time per timed run")
    args = parser.parse_args(argv)
    for label, value in perf_gpmap(args.seconds):
        print(f"gpmap      {label:55s} {value:12,.1f}")
    for label, value in perf_windowed(args.seconds):
        print(f"windowed   {label:55s} {value:12,.2f}")
    for label, value in perf_sliding(args.seconds):
        print(f"sliding    {label:55s} {value:12,.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
