"""Spanning Tree Coverage (section 5.4, Fig. 5.4) on random simply connected domains."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from marl_sampling.coverage.stc import (
    fit_grid,
    free_cells_in_polygon,
    points_in_polygon,
    spanning_tree,
    stc_path,
    stc_path_in_polygon,
)


def random_blob(rng, shape=(8, 8), size=None):
    """A random 4-connected set of cells grown from one seed (it may have holes)."""
    free = np.zeros(shape, dtype=bool)
    free[tuple(rng.integers(0, s) for s in shape)] = True
    target = size or int(rng.integers(1, free.size))
    while free.sum() < target:
        ii, jj = np.nonzero(free)
        k = int(rng.integers(len(ii)))
        di, dj = ((1, 0), (-1, 0), (0, 1), (0, -1))[int(rng.integers(4))]
        i, j = ii[k] + di, jj[k] + dj
        if 0 <= i < shape[0] and 0 <= j < shape[1]:
            free[i, j] = True
    return free


def simply_connected(free) -> bool:
    """Connected, and its complement (padded by a ring) is one 4-connected region: no holes."""
    _, parts = ndimage.label(free)
    _, outside = ndimage.label(~np.pad(free, 1))
    return parts == 1 and outside == 1


def random_domains(n, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        free = random_blob(rng)
        if simply_connected(free):
            out.append(free)
    return out


def segments_cross(p, q, r, s) -> bool:
    """Whether closed segments pq and rs share a point (general test with collinear overlap)."""

    def orient(a, b, c):
        v = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        return 0 if abs(v) < 1e-12 else (1 if v > 0 else -1)

    def on(a, b, c):
        return (
            min(a[0], b[0]) - 1e-12 <= c[0] <= max(a[0], b[0]) + 1e-12
            and min(a[1], b[1]) - 1e-12 <= c[1] <= max(a[1], b[1]) + 1e-12
        )

    o1, o2, o3, o4 = orient(p, q, r), orient(p, q, s), orient(r, s, p), orient(r, s, q)
    if o1 != o2 and o3 != o4:
        return True
    return any(
        o == 0 and on(a, b, c)
        for o, a, b, c in ((o1, p, q, r), (o2, p, q, s), (o3, r, s, p), (o4, r, s, q))
    )


@pytest.mark.parametrize("free", random_domains(25), ids=lambda f: f"cells{int(f.sum())}")
def test_stc_path_is_closed_simple_and_visits_every_sub_cell(free):
    cell = 2.0
    path = stc_path(free, origin=(-3.0, 1.0), cell=cell)
    v, subs = path.vertices, path.sub_cells
    n = len(v)
    # every sub-cell of every free cell, each exactly once
    want = {(2 * i + a, 2 * j + b) for i, j in np.argwhere(free) for a in (0, 1) for b in (0, 1)}
    assert len({tuple(s) for s in subs}) == n == len(want)
    assert {tuple(s) for s in subs} == want
    # closed: consecutive vertices (and last -> first) are neighbouring sub-cells
    steps = np.abs(np.diff(np.vstack([subs, subs[:1]]), axis=0)).sum(axis=1)
    assert np.all(steps == 1)
    assert path.length == pytest.approx(n * cell / 2)
    # counterclockwise
    x, y = v[:, 0], v[:, 1]
    assert np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) > 0
    # simple: no two non-neighbouring edges share a point
    ends = np.vstack([v, v[:1]])
    for a in range(n):
        for b in range(a + 2, n):
            if a == 0 and b == n - 1:
                continue
            assert not segments_cross(ends[a], ends[a + 1], ends[b], ends[b + 1])
    # the tree spans the free cells
    assert len(path.tree) == free.sum() - 1
    # a sensor of size sigma = cell / 2 on the path covers the domain: every point of a free
    # cell is within sigma / 2 (max-norm) of the path
    rng = np.random.default_rng(int(free.sum()))
    ij = np.argwhere(free)[rng.integers(0, int(free.sum()), 300)]
    pts = path.origin + (ij + rng.uniform(0, 1, (300, 2))) * cell
    a, b = ends[:-1], ends[1:]
    d = b - a
    u = np.clip(((pts[:, None] - a) * d).sum(-1) / (d * d).sum(-1), 0, 1)
    gap = np.abs(pts[:, None] - (a + u[..., None] * d)).max(-1).min(1)
    assert gap.max() <= cell / 4 + 1e-9


def test_a_single_cell_and_the_comb_tree():
    one = stc_path(np.ones((1, 1), dtype=bool), cell=2.0)
    assert len(one.vertices) == 4 and one.length == pytest.approx(4.0)
    tree = spanning_tree(np.ones((3, 4), dtype=bool), direction="y")
    along_y = sum(1 for (i, j), (k, m) in tree if i == k)
    assert along_y == 3 * 3  # every y-edge: teeth along y (a lawnmower-like path)


def test_no_free_cell_or_a_disconnected_domain_raises():
    with pytest.raises(ValueError, match="no free cell"):
        stc_path(np.zeros((4, 4), dtype=bool))
    split = np.zeros((4, 4), dtype=bool)
    split[0, 0] = split[3, 3] = True
    with pytest.raises(ValueError, match="separate"):
        stc_path(split)
    sliver = np.array([[0.0, 0.0], [10.0, 10.0], [10.0, 10.3], [0.0, 0.3]])  # thinner than a cell
    with pytest.raises(ValueError, match="no free cell"):
        stc_path_in_polygon(sliver, sigma=1.0)


def test_polygon_domains():
    square = np.array([[-2.5, -2.5], [2.5, -2.5], [2.5, 2.5], [-2.5, 2.5]])
    origin, cell, shape = fit_grid(square, 1.0)
    assert shape == (3, 3) and np.all(cell <= 2.0) and np.allclose(cell, 5 / 3)
    path = stc_path_in_polygon(square, 1.0)
    assert path.free.all() and len(path.vertices) == 36
    assert points_in_polygon(path.vertices, square).all()
    # a curved (convex) domain: the path stays inside, only whole cells are used
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    disc = np.column_stack([4 * np.cos(t), 3 * np.sin(t)])
    path = stc_path_in_polygon(disc, 0.5)
    assert points_in_polygon(path.vertices, disc).all()
    free = free_cells_in_polygon(disc, path.origin, path.cell, path.free.shape)
    assert free.sum() == path.free.sum() > 10
