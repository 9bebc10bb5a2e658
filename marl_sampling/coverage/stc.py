"""Spanning Tree Coverage (Gabriely and Rimon), as section 5.4 uses it (Fig. 5.4).

The domain is divided into square cells of size 2 sigma; a spanning tree joins the centres of
the free cells (4-neighbour lattice graph G); the coverage path is the closed path that runs
around the tree. Each cell splits into four sub-cells of size sigma, and the path joins the
sub-cell centres: it runs at sigma/2 from the tree's edges (the standard construction). The
text's "the set of points that are a distance sigma away from the spanning tree" and "the path is
always sigma/2 away from the tree" are read so: sigma/2 from the tree, sigma between the two
sides of a branch, i.e. one lane per sub-cell. A vehicle with a sensor of size sigma then covers
every sub-cell once, without gaps or overlaps.

The path (``StcPath.vertices``) lists the centres of all sub-cells of all free cells, each once,
in the order of the closed path, counterclockwise, the first not repeated. Consecutive vertices
(and the last and the first) are adjacent sub-cells, so the path is a simple closed polygon.

Construction (cell (i, j) has sub-cells SW, SE, NW, NE): inside a cell, two sub-cells on the
same side of the cell centre are joined unless the tree leaves the cell between them (SW-SE
unless a tree edge goes south, SE-NE unless east, NE-NW unless north, NW-SW unless west);
across a tree edge, the two pairs of facing sub-cells are joined (SE-SW and NE-NW across an
east edge, NW-SW and NE-SE across a north edge). Every sub-cell then has exactly two links, and
for a spanning tree the links form one cycle.

Tree: Kruskal's algorithm with edges along ``direction`` (default ``"y"``) taken first, so that
the tree is a comb of long teeth and the path a lawnmower-like pattern, as in Fig. 5.4 (any
spanning tree gives a path of the same length, one sigma per sub-cell; fewer turns are easier
to follow). Ties are broken by cell order, so the tree and path are deterministic.

Domains: a boolean mask of free cells (``stc_path``), or a polygon (``free_cells_in_polygon``:
a cell is free when the centres of its four sub-cells lie inside the polygon, so the whole path
does for a convex polygon). ``fit_grid`` places the grid on a polygon's bounding box with a whole
number of cells in each direction, cells no larger than 2 sigma (so sub-cells no larger than
sigma: no gaps, the text's guarantee). No free cell, or free cells that are not 4-connected,
raise ``ValueError``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from marl_sampling._validation import as_array, positive

SW, SE, NW, NE = (0, 0), (1, 0), (0, 1), (1, 1)


@dataclass(frozen=True, eq=False)
class StcPath:
    """A spanning-tree coverage path.

    vertices : (n, 2) the closed path through the sub-cell centres (counterclockwise, the first
        vertex not repeated), in the domain's units.
    sub_cells : (n, 2) int, the sub-cell index (2 i + a, 2 j + b) of each vertex.
    tree : (m, 2, 2) int, the spanning tree's edges as pairs of cell indices (i, j).
    free : (nx, ny) bool, the cells covered.
    origin : (2,) lower-left corner of cell (0, 0). cell : (2,) cell sizes (x, y).
    """

    vertices: np.ndarray
    sub_cells: np.ndarray
    tree: np.ndarray
    free: np.ndarray
    origin: np.ndarray
    cell: np.ndarray

    @property
    def length(self) -> float:
        d = np.diff(np.vstack([self.vertices, self.vertices[:1]]), axis=0)
        return float(np.hypot(d[:, 0], d[:, 1]).sum())

    def cell_centres(self) -> np.ndarray:
        """(k, 2) centres of the free cells (the tree's nodes)."""
        ij = np.argwhere(self.free)
        return self.origin + (ij + 0.5) * self.cell


def _cell_sizes(cell) -> np.ndarray:
    c = np.broadcast_to(np.asarray(cell, dtype=np.float64), (2,)).copy()
    for k in range(2):
        positive(c[k], "cell")
    return c


def spanning_tree(free, direction: str = "y") -> np.ndarray:
    """A spanning tree (m, 2, 2) of the 4-neighbour graph of the ``free`` cells (Kruskal).

    Edges along ``direction`` (``"x"`` or ``"y"``) come first, so the tree is a comb of long
    teeth along that axis. ``ValueError`` if no cell is free or the free cells are not
    4-connected (STC needs a connected domain).
    """
    free = np.asarray(free, dtype=bool)
    if free.ndim != 2:
        raise ValueError(f"free must be a 2-D boolean mask of cells, got shape {free.shape}")
    if direction not in ("x", "y"):
        raise ValueError(f"direction must be 'x' or 'y', got {direction!r}")
    cells = np.argwhere(free)
    if len(cells) == 0:
        raise ValueError(
            "no free cell: the grid cannot cover the domain (it is smaller than a cell)"
        )
    _, n_parts = ndimage.label(free)
    if n_parts != 1:
        raise ValueError(
            f"the free cells form {n_parts} separate 4-connected parts; STC needs one connected "
            "domain"
        )
    index = -np.ones(free.shape, dtype=np.intp)
    index[free] = np.arange(len(cells))
    x_edges = [((i, j), (i + 1, j)) for i, j in cells if i + 1 < free.shape[0] and free[i + 1, j]]
    y_edges = [((i, j), (i, j + 1)) for i, j in cells if j + 1 < free.shape[1] and free[i, j + 1]]
    ordered = y_edges + x_edges if direction == "y" else x_edges + y_edges
    parent = np.arange(len(cells))

    def root(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    tree = []
    for a, b in ordered:
        ra, rb = root(index[a]), root(index[b])
        if ra != rb:
            parent[ra] = rb
            tree.append((a, b))
    return np.array(tree, dtype=np.intp).reshape(-1, 2, 2)


def stc_path(free, origin=(0.0, 0.0), cell=2.0, direction: str = "y") -> StcPath:
    """The STC path of the ``free`` cells (nx, ny) of a grid with ``origin`` and ``cell`` size
    (a number, or (cx, cy)): see the module docstring."""
    free = np.asarray(free, dtype=bool)
    cell = _cell_sizes(cell)
    origin = as_array(origin, "origin", (2,))
    tree = spanning_tree(free, direction)
    nx, ny = free.shape
    has = np.zeros((nx, ny, 4), dtype=bool)  # tree edge leaving (i, j) to E, W, N, S
    for (i, j), (k, m) in tree:
        if k == i + 1:
            has[i, j, 0] = has[k, m, 1] = True
        else:
            has[i, j, 2] = has[k, m, 3] = True
    links: dict = {}

    def link(a, b):
        links.setdefault(a, []).append(b)
        links.setdefault(b, []).append(a)

    def sub(i, j, corner):
        return (2 * i + corner[0], 2 * j + corner[1])

    for i, j in np.argwhere(free):
        e, w, n, s = has[i, j]
        if not s:
            link(sub(i, j, SW), sub(i, j, SE))
        if not e:
            link(sub(i, j, SE), sub(i, j, NE))
        if not n:
            link(sub(i, j, NE), sub(i, j, NW))
        if not w:
            link(sub(i, j, NW), sub(i, j, SW))
        if e:
            link(sub(i, j, SE), sub(i + 1, j, SW))
            link(sub(i, j, NE), sub(i + 1, j, NW))
        if n:
            link(sub(i, j, NW), sub(i, j + 1, SW))
            link(sub(i, j, NE), sub(i, j + 1, SE))
    start = min(links)
    order = [start]
    prev, cur = None, start
    while True:
        a, b = links[cur]
        nxt = a if a != prev else b
        if nxt == start:
            break
        order.append(nxt)
        prev, cur = cur, nxt
    if len(order) != len(links):  # cannot happen for a spanning tree; a guard for the proof
        raise ValueError("STC construction failed: the sub-cell links do not form one cycle")
    subs = np.array(order, dtype=np.intp)
    verts = origin + (subs + 0.5) * (cell / 2.0)
    if _signed_area(verts) < 0:
        subs, verts = subs[::-1].copy(), verts[::-1].copy()
    return StcPath(verts, subs, tree, free.copy(), origin, cell)


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def points_in_polygon(points, polygon) -> np.ndarray:
    """Whether each of ``points`` (n, 2) lies inside the closed ``polygon`` (m, 2) (even-odd
    ray casting; a point exactly on an edge may go either way)."""
    p = as_array(points, "points", (-1, 2))
    poly = as_array(polygon, "polygon", (-1, 2))
    if len(poly) < 3:
        raise ValueError(f"polygon needs at least 3 vertices, got {len(poly)}")
    a, b = poly, np.roll(poly, -1, axis=0)
    px, py = p[:, :1], p[:, 1:]
    crosses = (a[:, 1] > py) != (b[:, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (crosses & (px < x_at)).sum(axis=1) % 2 == 1


def fit_grid(polygon, sigma: float) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """(origin, cell (2,), shape) of a grid on the polygon's bounding box: n = ceil(extent / 2
    sigma) cells along each axis, each extent / n (at most 2 sigma; see the module docstring)."""
    poly = as_array(polygon, "polygon", (-1, 2))
    s = positive(sigma, "sigma")
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    extent = hi - lo
    shape = tuple(max(1, int(math.ceil(e / (2.0 * s) - 1e-9))) for e in extent)
    return lo, extent / np.array(shape), shape


def free_cells_in_polygon(polygon, origin, cell, shape, largest_part: bool = True) -> np.ndarray:
    """(nx, ny) mask: cells whose four sub-cell centres lie inside ``polygon``.

    largest_part : keep only the largest 4-connected part of the free cells (a curved domain
    can leave isolated cells that one closed path cannot reach). ``ValueError`` if none is free.
    """
    cell = _cell_sizes(cell)
    origin = as_array(origin, "origin", (2,))
    nx, ny = shape
    a, b = np.meshgrid(np.arange(2 * nx), np.arange(2 * ny), indexing="ij")
    centres = origin + (np.column_stack([a.ravel(), b.ravel()]) + 0.5) * (cell / 2.0)
    inside = points_in_polygon(centres, polygon).reshape(2 * nx, 2 * ny)
    free = inside[0::2, 0::2] & inside[1::2, 0::2] & inside[0::2, 1::2] & inside[1::2, 1::2]
    if not free.any():
        raise ValueError(
            "no free cell: no cell of the grid fits inside the polygon (the domain is smaller "
            "than a cell)"
        )
    if largest_part:
        labels, n = ndimage.label(free)
        if n > 1:
            sizes = ndimage.sum(free, labels, index=np.arange(1, n + 1))
            free = labels == 1 + int(np.argmax(sizes))
    return free


def stc_path_in_polygon(polygon, sigma: float, direction: str = "y") -> StcPath:
    """The STC path inside ``polygon`` (m, 2) for decorrelation scale ``sigma``: ``fit_grid``,
    ``free_cells_in_polygon`` (largest part), ``stc_path``."""
    origin, cell, shape = fit_grid(polygon, sigma)
    free = free_cells_in_polygon(polygon, origin, cell, shape)
    return stc_path(free, origin, cell, direction)
