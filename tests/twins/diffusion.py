"""Plain NumPy / SciPy twin of ``marl_sampling.estimation.diffusion`` (the ADI step of 4.2.2).

Written from the equations: the cell-centred Neumann second difference is built as a matrix,
and the two Peaceman-Rachford half steps are solved with ``scipy.linalg.solve_banded``, either
line by line (``adi_step_rows``, the per-line baseline that ``eval/perf/adi.py`` times) or all lines
of a half step in one call (``adi_step_banded``). ``adi_step_text`` solves the text's factorised
equation (I - h A_x)(I - h A_y) P_new = (I + h A_x)(I + h A_y) P_old as one dense system, to
check that the half steps are the text's scheme.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_banded


def neumann_second_difference(n: int, d: float) -> np.ndarray:
    """Dense n x n cell-centred Neumann 3-point second difference (ghost u_{-1} = u_0), / d^2."""
    A = np.diag(np.full(n, -2.0)) + np.diag(np.ones(n - 1), 1) + np.diag(np.ones(n - 1), -1)
    A[0, 0] = A[-1, -1] = -1.0
    return A / d**2


def implicit_bands(n: int, h: float, d: float) -> np.ndarray:
    """(3, n) banded storage of I - h A (solve_banded's (1, 1) layout)."""
    M = np.eye(n) - h * neumann_second_difference(n, d)
    ab = np.zeros((3, n))
    ab[0, 1:] = np.diag(M, 1)
    ab[1] = np.diag(M)
    ab[2, :-1] = np.diag(M, -1)
    return ab


def explicit_x(u, h, dx):
    """(I + h A_x) u, A_x along axis 0, from the ghost-padded array."""
    p = np.pad(u, ((1, 1), (0, 0)), mode="edge")
    return u + h * (p[2:] - 2.0 * u + p[:-2]) / dx**2


def explicit_y(u, h, dy):
    p = np.pad(u, ((0, 0), (1, 1)), mode="edge")
    return u + h * (p[:, 2:] - 2.0 * u + p[:, :-2]) / dy**2


class BandedADI:
    """The two half steps with solve_banded; ``per_row`` solves each grid line by its own call."""

    def __init__(self, shape, diffusivity, dt, dx, dy=None, per_row=True):
        self.dx, self.dy = dx, dx if dy is None else dy
        self.h = 0.5 * diffusivity * dt
        self.ab_x = implicit_bands(shape[0], self.h, self.dx)
        self.ab_y = implicit_bands(shape[1], self.h, self.dy)
        self.per_row = per_row

    def step(self, u):
        rhs = explicit_y(u, self.h, self.dy)
        if self.per_row:  # one x line per column j
            star = np.empty_like(rhs)
            for j in range(rhs.shape[1]):
                star[:, j] = solve_banded((1, 1), self.ab_x, rhs[:, j])
        else:
            star = solve_banded((1, 1), self.ab_x, rhs)
        rhs = explicit_x(star, self.h, self.dx)
        if self.per_row:  # one y line per row i
            new = np.empty_like(rhs)
            for i in range(rhs.shape[0]):
                new[i] = solve_banded((1, 1), self.ab_y, rhs[i])
        else:
            new = solve_banded((1, 1), self.ab_y, rhs.T).T
        return new


def adi_step_rows(u, diffusivity, dt, dx, dy=None):
    return BandedADI(u.shape, diffusivity, dt, dx, dy, per_row=True).step(np.asarray(u, float))


def adi_step_banded(u, diffusivity, dt, dx, dy=None):
    return BandedADI(u.shape, diffusivity, dt, dx, dy, per_row=False).step(np.asarray(u, float))


def adi_step_text(u, diffusivity, dt, dx, dy=None):
    """The text's equation of 4.2.2 solved densely (small grids only: (n_x n_y)^2 memory)."""
    dy = dx if dy is None else dy
    nx, ny = u.shape
    h = 0.5 * diffusivity * dt
    # P flattened in C order (index i * ny + j): A_x acts on the first factor
    Ax = np.kron(neumann_second_difference(nx, dx), np.eye(ny))
    Ay = np.kron(np.eye(nx), neumann_second_difference(ny, dy))
    eye = np.eye(nx * ny)
    lhs = (eye - h * Ax) @ (eye - h * Ay)
    rhs = (eye + h * Ax) @ (eye + h * Ay) @ np.ravel(u)
    return np.linalg.solve(lhs, rhs).reshape(nx, ny)
