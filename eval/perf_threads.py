"""One thread for the speed benchmarks: the ``eval.perf*`` modules import this first.

Sets ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS`` and
``NUMBA_NUM_THREADS`` to 1 where they are unset (for the libraries that load later and for child
processes), and limits the BLAS libraries already loaded (``eval/__init__.py`` imports
``marl_sampling``, and with it NumPy, first) to one thread through threadpoolctl. In a process
where numba is already loaded the numba variable is left alone: numba refuses to compile once
its threads run with another count than the variable says; the single-threaded benchmarks run
no parallel kernel, and the threaded ones set their thread counts themselves.
"""

import os
import sys

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    if not (_var == "NUMBA_NUM_THREADS" and "numba" in sys.modules):
        os.environ.setdefault(_var, "1")

if "numpy" in sys.modules:
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
