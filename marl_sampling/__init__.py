"""marl_sampling: multi-agent benchmark environments for quadrotor teams sampling spatiotemporal
processes in wind, after "Rotorcraft Flight Dynamics and Control in Wind for Autonomous Sampling
of Spatiotemporal Processes". Equation numbers in docstrings, such as "(3.9)", are that text's.

    import marl_sampling
    marl_sampling.registered_envs()
    env = marl_sampling.make("target_detection_v0", n_vehicles=5)
    vec = marl_sampling.make_vec("target_detection_v0", 256, n_vehicles=10)  # B copies
"""

from marl_sampling import _numerics

_numerics.setup()  # before numpy and numba load: episodes that do not depend on the CPU

from marl_sampling import (  # noqa: E402
    _numba_cache,  # noqa: F401  (first: keys numba's cache on the source)
    envs,  # noqa: F401  (registers the environments)
)
from marl_sampling.envs.vector import make_vec  # noqa: E402
from marl_sampling.registry import make, register, registered_envs  # noqa: E402

__version__ = "0.2.0"

__all__ = ["make", "make_vec", "register", "registered_envs", "__version__"]
