"""Numba evaluation of any ``KernelSpec``: the wind inside the quadrotor and fleet kernels.

``wind_batch`` loops over the components of a spec and calls each kind's ``add`` function, which
lives in the module of its maths (see ``marl_sampling.wind.base``). ``wind_batch_memo`` is the
same sum with a memo of the time-only Dryden gust: an RK4 step asks for it at t + dt/2 twice and
at its end time again as the next step's start, and the gust's sines are most of the cost of
a single vehicle's step in gusts. The memo returns the value computed for the same t, and a gust
table (``wind.turbulence.gust_table``, shared by a batch of copies) holds the sines of the
times an integration asks for, so both functions give the same bits. Note for developers: numba's
on-disk cache keys a function on its own file, so after editing one of the ``*_add`` kernels,
clear ``__pycache__`` before trusting a cached caller.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from marl_sampling.wind.airwake import airwake_add
from marl_sampling.wind.base import (
    KIND_AIRWAKE,
    KIND_DRYDEN,
    KIND_JET,
    KIND_ROTOR_DOWNWASH,
    KIND_UNIFORM,
)
from marl_sampling.wind.downwash import jet_add, rotor_downwash_add
from marl_sampling.wind.turbulence import (
    _gust_at,
    _gust_streamed,
    _gust_sum,
    add_to_points,
    gust_row,
    no_gust_table,
)


@njit(cache=True)
def new_memo(n_codes):
    """An empty gust memo (``wind_batch_memo``) for a spec of n_codes components."""
    memo = np.empty((n_codes, 4))
    memo[:, 0] = np.nan
    return memo


@njit(cache=True, inline="always")
def wind_batch(codes, offsets, params, points, owners, t, out):
    """Set ``out[i]`` to the summed wind (m/s) at ``points[i]`` (m) at time ``t`` (s). Inlined
    into a compiled caller (a call of ``wind_batch_memo``: no second copy of the wind's code)."""
    wind_batch_memo(codes, offsets, params, points, owners, t, out, new_memo(codes.shape[0]),
                    no_gust_table())  # fmt: skip


@njit(cache=True)
def wind_batch_memo(codes, offsets, params, points, owners, t, out, memo, gusts):
    """``wind_batch`` with memo (n_codes, 4): row c = (t, w_x, w_y, w_z) of the last gust of a
    Dryden component c (t = NaN: none yet), read when asked again at the same t and updated
    otherwise, from the sines and cosines of the table ``gusts`` (``gust_table``; the same
    values) where it holds t and the component's frequencies (``no_gust_table()``: none). A memo
    belongs to one spec: clear it (``memo[:, 0] = NaN``) when the spec changes."""
    wind_into(codes, offsets, params, points, owners, t, out, memo, gusts, True)


@njit(cache=True, error_model="numpy", _nrt=False)
def wind_time_only(codes, offsets, params, points, owners, t, out, memo, gusts):
    """``wind_batch_memo`` for a spec without the kinds that depend on the point (uniform winds
    and Dryden gusts only; the others are left out): it allocates nothing (a gust not in the
    table is ``_gust_streamed``), so it is compiled without numba's reference counting
    (``_nrt=False``, as ``envs.quadrotor_wind.step_batch_time_only``, which calls it)."""
    wind_into(codes, offsets, params, points, owners, t, out, memo, gusts, False)


@njit(cache=True, error_model="numpy", inline="always")
def wind_into(codes, offsets, params, points, owners, t, out, memo, gusts, spatial):
    """``wind_batch_memo``, inlined into its caller. ``spatial`` (a constant of the caller):
    False leaves out the kinds that depend on the point (airwake, downwash, jet), for a caller
    that knows its spec has none (``wind_time_only``). The components are summed in their
    order."""
    for i in range(out.shape[0]):
        out[i, 0] = 0.0
        out[i, 1] = 0.0
        out[i, 2] = 0.0
    for c in range(codes.shape[0]):
        kind = codes[c]
        a = offsets[c]
        if kind == KIND_UNIFORM:
            add_to_points(params[a], params[a + 1], params[a + 2], out)
        elif kind == KIND_DRYDEN:
            if memo[c, 0] != t:  # also when memo[c, 0] is NaN
                r = gust_row(gusts, params, a, t)
                if r >= 0:
                    memo[c, 1], memo[c, 2], memo[c, 3] = _gust_sum(params, a, gusts, r)
                elif spatial:
                    memo[c, 1], memo[c, 2], memo[c, 3] = _gust_at(params, a, t)
                else:  # wind_time_only allocates nothing
                    memo[c, 1], memo[c, 2], memo[c, 3] = _gust_streamed(params, a, t)
                memo[c, 0] = t
            add_to_points(memo[c, 1], memo[c, 2], memo[c, 3], out)
        elif spatial:
            block = params[a : offsets[c + 1]]
            if kind == KIND_AIRWAKE:
                airwake_add(block, points, owners, t, out)
            elif kind == KIND_ROTOR_DOWNWASH:
                rotor_downwash_add(block, points, owners, t, out)
            elif kind == KIND_JET:
                jet_add(block, points, owners, t, out)
