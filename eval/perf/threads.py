"""One thread for the speed benchmarks: the ``eval.perf*`` modules import this first.

Sets ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS`` and
``NUMBA_NUM_THREADS`` to 1 where they are unset, before NumPy and numba load. In a process where
numba is already loaded (a test session that imports a benchmark's helpers) the numba variable is
left alone: numba refuses to compile once its threads run with another count than the variable
says. Then it imports ``marl_sampling``, which sets up the numerics mode before numpy loads.
"""

import os
import sys

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    if not (_var == "NUMBA_NUM_THREADS" and "numba" in sys.modules):
        os.environ.setdefault(_var, "1")

import marl_sampling  # noqa: E402, F401  (then: the numerics mode, before numpy loads)
