"""``numpy.random.Generator``'s uniform and standard-normal draws inside numba kernels, bit for bit.

A batched env draws from B generators per step, each its own stream (same seed, same episode).
Through ``Generator.random(out=...)`` and ``Generator.standard_normal(out=...)`` each draw of a
few dozen numbers costs a Python call of 1.4-2 us (argument parsing, the generator's lock, the
``out`` checks): at B = 256 the four calls per copy of a ``target_detection_v0`` step were 6.7 us
of its ~50 us per env-step. Here one kernel call draws for every copy: it calls each copy's bit
generator through the C functions NumPy exposes for this (``BitGenerator.ctypes``: the state's
address and its ``next_uint64`` / ``next_double``), so the numbers, and the generators' states
after them, are NumPy's own:

* ``uniform``: ``next_double``, which is what ``Generator.random`` returns for each number.
* ``standard_normal``: NumPy's ziggurat (``random_standard_normal`` of NumPy's
  ``distributions.c``, as numba's own ``np.random.Generator`` support ports it, with numba's
  copy of NumPy's tables): one ``next_uint64`` per number 99.3 % of the time, else the wedge or
  tail test with ``next_double``, ``log1p`` and ``exp`` (the C library's, as NumPy's).

``tests/core/test_bitgen.py`` checks both against NumPy's over a million draws (the tail and wedge
paths included) and that the generators continue in step with NumPy's. The addresses are
runtime arguments (``handles``), so the kernels cache; a handle is valid while its generator
lives (the caller keeps the generators).
"""

from __future__ import annotations

import ctypes

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic
from numba.np.random._constants import (
    fi_double,
    ki_double,
    wi_double,
    ziggurat_nor_inv_r,
    ziggurat_nor_r,
)

_STATE, _NEXT_UINT64, _NEXT_DOUBLE = 0, 1, 2  # the columns of ``handles``


def handles(generators) -> np.ndarray:
    """(len(generators), 3) int64: each ``numpy.random.Generator``'s bit-generator state
    address and its ``next_uint64`` and ``next_double`` function addresses."""
    out = np.empty((len(generators), 3), np.int64)
    for i, g in enumerate(generators):
        c = g.bit_generator.ctypes
        out[i, _STATE] = c.state_address
        out[i, _NEXT_UINT64] = ctypes.cast(c.next_uint64, ctypes.c_void_p).value
        out[i, _NEXT_DOUBLE] = ctypes.cast(c.next_double, ctypes.c_void_p).value
    return out


def _caller(result):
    """An intrinsic calling the C function at address ``fn`` with the pointer ``state``."""

    def call(typingctx, fn, state):
        sig = result(types.int64, types.int64)

        def codegen(context, builder, signature, args):
            ptr = ir.IntType(8).as_pointer()
            fnty = ir.FunctionType(context.get_value_type(result), [ptr])
            f = builder.inttoptr(args[0], fnty.as_pointer())
            return builder.call(f, [builder.inttoptr(args[1], ptr)])

        return sig, codegen

    return intrinsic(call)


_next_uint64 = _caller(types.uint64)
_next_double = _caller(types.float64)

_U8 = np.uint64(8)
_U1 = np.uint64(1)
_U0 = np.uint64(0)
_LOW8 = np.uint64(0xFF)
_LOW52 = np.uint64(0x000FFFFFFFFFFFFF)


@njit(cache=True, inline="always")
def _standard_normal(state, next_uint64, next_double):
    """One standard normal by NumPy's ziggurat (``random_standard_normal``)."""
    while True:
        r = _next_uint64(next_uint64, state)
        idx = r & _LOW8
        r >>= _U8
        sign = r & _U1
        rabs = (r >> _U1) & _LOW52
        x = rabs * wi_double[idx]
        if sign & _U1:
            x = -x
        if rabs < ki_double[idx]:
            return x  # 99.3 % of the time
        if idx == _U0:  # the tail
            while True:
                xx = -ziggurat_nor_inv_r * np.log1p(-_next_double(next_double, state))
                yy = -np.log1p(-_next_double(next_double, state))
                if yy + yy > xx * xx:
                    if (rabs >> _U8) & _U1:
                        return -(ziggurat_nor_r + xx)
                    return ziggurat_nor_r + xx
        else:  # a wedge
            if (fi_double[idx - _U1] - fi_double[idx]) * _next_double(
                next_double, state
            ) + fi_double[idx] < np.exp(-0.5 * x * x):
                return x


@njit(cache=True)
def uniform(h, out):
    """Row b of ``out`` (B, k) from generator b of handles h (B, 3), as
    ``Generator.random(out=out[b])`` fills it, copy after copy."""
    for b in range(out.shape[0]):
        s, f = h[b, _STATE], h[b, _NEXT_DOUBLE]
        for q in range(out.shape[1]):
            out[b, q] = _next_double(f, s)


@njit(cache=True)
def uniform_ragged(h, out, starts, counts):
    """``out[starts[b] : starts[b] + counts[b]]`` from generator b (``Generator.random``)."""
    for b in range(h.shape[0]):
        s, f = h[b, _STATE], h[b, _NEXT_DOUBLE]
        for q in range(starts[b], starts[b] + counts[b]):
            out[q] = _next_double(f, s)


@njit(cache=True)
def standard_normal(h, out):
    """Row b of ``out`` (B, k) from generator b, as ``Generator.standard_normal(out=out[b])``
    fills it."""
    for b in range(out.shape[0]):
        s, f64, fd = h[b, _STATE], h[b, _NEXT_UINT64], h[b, _NEXT_DOUBLE]
        for q in range(out.shape[1]):
            out[b, q] = _standard_normal(s, f64, fd)
