"""Training scripts for learned policies.

Importing any of them imports ``marl_sampling`` first, so that every ``python -m train.X`` runs in
the package's numerics mode (``marl_sampling._numerics``: set up before numpy loads).
"""

import marl_sampling  # noqa: F401  (first: the numerics mode, before numpy loads)
