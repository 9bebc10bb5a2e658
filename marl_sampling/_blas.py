"""Run small dense linear algebra on one BLAS thread.

On these 2-core machines OpenBLAS's default of two threads made the GP map's triangular solves
(a few hundred unknowns, hundreds of right-hand sides) 2.5–3.5x slower than one thread
(measured in ``python -m eval.perf gp_coverage``), and far slower when another process shares
the cores. ``single_blas_thread`` limits BLAS to one thread for the duration of a call through
``threadpoolctl`` (one controller, about 12 us per call).
"""

from __future__ import annotations

import functools

_CONTROLLER = None


def _controller():
    global _CONTROLLER
    if _CONTROLLER is None:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER


def single_blas_thread(fn):
    """Decorator: run ``fn`` with BLAS limited to one thread."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with _controller().limit(limits=1, user_api="blas"):
            return fn(*args, **kwargs)

    return wrapper
