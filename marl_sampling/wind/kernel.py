"""Numba evaluation of any ``KernelSpec``: the wind inside the quadrotor and fleet kernels.

``wind_batch`` loops over the components of a spec and calls each kind's ``add`` function, which
lives in the module of its maths (see ``marl_sampling.wind.base``). Note for developers: numba's
on-disk cache keys a function on its own file, so after editing one of the ``*_add`` kernels,
clear ``__pycache__`` before trusting a cached caller.
"""

from __future__ import annotations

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
from marl_sampling.wind.turbulence import dryden_add
from marl_sampling.wind.uniform import uniform_add


@njit(cache=True)
def wind_batch(codes, offsets, params, points, owners, t, out):
    """Set ``out[i]`` to the summed wind (m/s) at ``points[i]`` (m) at time ``t`` (s)."""
    out[:, :] = 0.0
    for c in range(codes.shape[0]):
        block = params[offsets[c] : offsets[c + 1]]
        kind = codes[c]
        if kind == KIND_UNIFORM:
            uniform_add(block, points, owners, t, out)
        elif kind == KIND_AIRWAKE:
            airwake_add(block, points, owners, t, out)
        elif kind == KIND_ROTOR_DOWNWASH:
            rotor_downwash_add(block, points, owners, t, out)
        elif kind == KIND_JET:
            jet_add(block, points, owners, t, out)
        elif kind == KIND_DRYDEN:
            dryden_add(block, points, owners, t, out)
