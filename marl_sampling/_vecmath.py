"""``exp``, ``log``, ``sin`` and ``cos`` that numba can vectorise (or inline without a call).

The LRT's predict step (``estimation/lrt.py``) takes the exponential of every cell of a map,
diffuses it and takes the logarithm back: at 50 x 50 cells that was most of a batched
``target_detection_v0`` step. ``math.exp`` and ``math.log`` in a numba loop are calls into the C
library, which keep LLVM from vectorising the loop, and numba's vectorised SVML needs an LLVM
build that PyPI's llvmlite is not. These two functions are plain arithmetic on the bits of a
float64 (range reduction and a polynomial, the textbook method), so a loop over an array of cells
compiles to SIMD code, 2-3x the C library's speed on this machine's AVX2, when the function
holding the loop is compiled with ``error_model="numpy"`` (Python's error model puts a
zero-division branch in ``log_normal``) and ``fastmath={"contract"}`` (fused multiply-adds; the
inlined code takes its caller's flags), as ``estimation.lrt._predict_one`` is.

Accuracy (``tests/core/test_vecmath.py`` measures it against NumPy, i.e. the C library): within 1
ulp of the C library's on the ranges below; exp(0) = 1 and log(1) = 0 exactly.

* ``exp_normal(x)`` for -708 <= x <= 709 (a normal result). Below -708 it returns exp(-708): the
  caller leaves those cells (rare: a map's cells are seldom 708 below its maximum) to
  ``math.exp``. k = round(x / ln 2), r = x - k ln 2 in two parts (the
  classic Cody-Waite split; |r| <= ln(2) / 2), exp(r) = 1 + q with q the Taylor series to r^13
  (truncation below 5e-18 relative), then 2^k built from its exponent bits.
* ``log_normal(x)`` for positive normal x (>= 2.2e-308; the predict step floors the ratio at
  exp(-700)): x = 2^e m with m in [sqrt(1/2), sqrt(2)), f = m - 1 (exact), s = f / (2 + f) and
  log(1 + f) = 2 atanh(s) = f - s (f - T), T = 2 z (1/3 + z/5 + ... + z^11/25), z = s^2
  (|s| <= 0.172: truncation below 1e-19), plus e ln 2 in two parts.

* ``sin_cos_reduced(x)``, sin and cos at once, for |x| <= ``SINCOS_MAX`` = 2^20 (about 1e6 rad;
  unchecked: the caller guarantees the range, as the Dryden gust does once per evaluation):
  k = round(x 2 / pi), r = x - k pi / 2 with pi / 2 in four parts (fdlibm's split: three of 33
  bits, whose products with k are exact for |k| < 2^20, and a 53-bit rest), kept as a head and
  a tail (two-sums), so that r is accurate also next to multiples of pi / 2; then fdlibm's
  ``__kernel_sin`` / ``__kernel_cos`` polynomials on [-pi/4, pi/4] with the tail's first-order
  term, and the quadrant k mod 4 chosen with selects (no branch), so that a loop over it
  vectorises: the gust's 150 sines per evaluation (``wind.turbulence``), where libm's were the
  largest part of a ``quadrotor_wind_v0`` step. ``sin_cos(x)`` is the C library's pair, for
  scalar code (the 6-DOF model, the controllers), where it measured faster.

Hand-rolled for speed (the library alternatives cannot be inlined into a numba loop); the bit
casts are LLVM ``bitcast`` instructions (``_float_bits``, ``_bits_float``).
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic


@intrinsic
def _float_bits(typingctx, x):
    """The IEEE-754 bits of a float64 as an int64 (an LLVM bitcast: no instruction)."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _bits_float(typingctx, x):
    """The float64 whose IEEE-754 bits are the int64 x."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


INV_LN2 = 1.4426950408889634  # 1 / ln 2
# ln 2 = LN2_HI + LN2_LO, LN2_HI with its low 21 bits zero, so k LN2_HI is exact for |k| < 2^21
LN2_HI = 0.6931471803691238
LN2_LO = 1.9082149292705877e-10
_SHIFT = 6755399441055744.0  # 1.5 * 2^52: x + _SHIFT rounds x to an integer in the low bits
EXP_MIN = -708.0  # exp_normal's smallest argument (exp(-708) ~ 3.3e-308 is normal)
_SQRT2 = 1.4142135623730951
_MANTISSA = (1 << 52) - 1
_ONE_BITS = 1023 << 52  # the bits of 1.0
_TWO52 = 4503599627370496.0  # 2^52
_TWO52_BITS = 0x4330000000000000  # the bits of 2^52


@njit(cache=True, inline="always", error_model="numpy")
def exp_normal(x):
    """e^x for -708 <= x <= 709 (see the module docstring); arguments below -708 give e^-708,
    NaN gives NaN."""
    x = EXP_MIN if x < EXP_MIN else x
    t = x * INV_LN2 + _SHIFT
    kf = t - _SHIFT  # round(x / ln 2), an integer valued float
    k = _float_bits(t) - _float_bits(_SHIFT)
    r = (x - kf * LN2_HI) - kf * LN2_LO
    # q = e^r - 1 = r + r^2 (1/2! + r (1/3! + ... + r^11 / 13!))
    p = 1.0 / 6227020800.0
    p = p * r + 1.0 / 479001600.0
    p = p * r + 1.0 / 39916800.0
    p = p * r + 1.0 / 3628800.0
    p = p * r + 1.0 / 362880.0
    p = p * r + 1.0 / 40320.0
    p = p * r + 1.0 / 5040.0
    p = p * r + 1.0 / 720.0
    p = p * r + 1.0 / 120.0
    p = p * r + 1.0 / 24.0
    p = p * r + 1.0 / 6.0
    p = p * r + 0.5
    q = r + (r * r) * p
    return (1.0 + q) * _bits_float((k + 1023) << 52)


@njit(cache=True, inline="always", error_model="numpy")
def log_normal(x):
    """ln x for positive normal x (see the module docstring)."""
    bits = _float_bits(x)
    m = _bits_float((bits & _MANTISSA) | _ONE_BITS)  # in [1, 2)
    # the biased exponent as a float without an int-to-float conversion (AVX2 has no packed
    # one for int64, which would keep the loop scalar): the bits of 2^52 + b, less 2^52
    ef = _bits_float((bits >> 52) | _TWO52_BITS) - _TWO52 - 1023.0
    big = m > _SQRT2
    m = 0.5 * m if big else m
    ef = ef + 1.0 if big else ef
    f = m - 1.0
    s = f / (2.0 + f)
    z = s * s
    p = 1.0 / 25.0
    p = p * z + 1.0 / 23.0
    p = p * z + 1.0 / 21.0
    p = p * z + 1.0 / 19.0
    p = p * z + 1.0 / 17.0
    p = p * z + 1.0 / 15.0
    p = p * z + 1.0 / 13.0
    p = p * z + 1.0 / 11.0
    p = p * z + 1.0 / 9.0
    p = p * z + 1.0 / 7.0
    p = p * z + 1.0 / 5.0
    p = p * z + 1.0 / 3.0
    log1p = f - s * (f - 2.0 * z * p)
    return ef * LN2_HI + (log1p + ef * LN2_LO)


# ----------------------------------------------------------------------------- sin, cos

SINCOS_MAX = 1048576.0  # 2^20: |k| < 2^20 keeps k times each 33-bit part of pi / 2 exact
_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00  # the first 33 bits of pi / 2 (fdlibm's pio2_1)
_PIO2_2 = 6.07710050630396597660e-11  # the next 33 bits (pio2_2)
_PIO2_3 = 2.02226624871116645580e-21  # the next 33 (pio2_3)
_PIO2_3T = 8.47842766036889956997e-32  # pi / 2 less the three, rounded (pio2_3t)
# fdlibm's __kernel_sin and __kernel_cos coefficients on [-pi/4, pi/4]
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


@njit(cache=True, inline="always", error_model="numpy")
def sin_cos_reduced(x):
    """(sin x, cos x) for |x| <= SINCOS_MAX (unchecked; see the module docstring)."""
    t = x * _TWO_OVER_PI + _SHIFT
    kf = t - _SHIFT  # round(2 x / pi), an integer valued float
    q = _float_bits(t) & 3  # k mod 4 (the low bits of 1.5 2^52 + k, also for k < 0)
    a = x - kf * _PIO2_1  # exact
    b = kf * _PIO2_2  # exact
    hi = a - b  # two-sum of a and -b: a - b = hi + e1
    bb = hi - a
    e1 = (a - (hi - bb)) - (b + bb)
    c = kf * _PIO2_3  # exact
    h2 = hi - c  # two-sum of hi and -c
    cc = h2 - hi
    e2 = (hi - (h2 - cc)) - (c + cc)
    lo = (e1 + e2) - kf * _PIO2_3T
    r = h2 + lo
    y = lo - (r - h2)  # r + y = h2 + lo
    z = r * r
    # fdlibm __kernel_sin(r, y)
    v = z * r
    ps = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    sn = r - ((z * (0.5 * y - v * ps) - y) - v * _S1)
    # fdlibm __kernel_cos(r, y)
    w = z * z
    pc = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    cs = w + (((1.0 - w) - hz) + (z * pc - r * y))
    odd = (q & 1) == 1
    s = cs if odd else sn
    c = sn if odd else cs
    s = -s if (q & 2) == 2 else s
    c = -c if ((q + 1) & 2) == 2 else c
    return s, c


@njit(cache=True, inline="always", error_model="numpy")
def sin_cos(x):
    """(sin x, cos x) of any float, the C library's: in scalar code (the 6-DOF model's and the
    controllers' angles) they ran 2-5% faster than ``sin_cos_reduced`` (``eval.perf
    dynamics``); loops that numba vectorises (the Dryden gust's sum) call ``sin_cos_reduced``."""
    return math.sin(x), math.cos(x)
