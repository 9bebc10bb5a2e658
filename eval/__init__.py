"""The leaderboard, the benchmarks and the reproductions of the dissertation's figures.

Importing any of them imports ``marl_sampling`` first, so that every ``python -m eval.X`` runs in
the package's numerics mode (``marl_sampling._numerics``: set up before numpy loads).
"""

import marl_sampling  # noqa: F401  (first: the numerics mode, before numpy loads)
