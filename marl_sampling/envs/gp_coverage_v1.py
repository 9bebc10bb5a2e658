"""``gp_coverage_v1``: PettingZoo's module convention (as MPE2's ``simple_spread_v3``)
for the env of ``marl_sampling.envs.gp_coverage``, whose docstring follows (and ``help(env)``).

    from marl_sampling.envs import gp_coverage_v1
    env = gp_coverage_v1.parallel_env()  # the ParallelEnv
    aec = gp_coverage_v1.env()  # the AEC one
"""

from marl_sampling.envs.gp_coverage import __doc__ as _doc
from marl_sampling.envs.gp_coverage import env_v1 as env
from marl_sampling.envs.gp_coverage import parallel_env_v1 as parallel_env
from marl_sampling.envs.gp_coverage import raw_env_v1 as raw_env

__doc__ = f"{__doc__}\n{_doc}"
__all__ = ["env", "parallel_env", "raw_env"]
