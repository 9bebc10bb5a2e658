"""Speed benchmarks (``python -m eval.perf NAME``, ``python -m eval.perf.flight`` and the other
modules here, each timed by ``eval.perf.timing.rate`` on one thread) and the soak
(``python -m eval.perf.soak``: long randomised runs checking every step's outputs)."""
