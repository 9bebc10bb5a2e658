"""``quadrotor_wind_v0``: the versioned module name of ``marl_sampling.envs.quadrotor_wind``
(a Gymnasium env), whose docstring follows (and ``help(env)``).

    from marl_sampling.envs import quadrotor_wind_v0
    env = quadrotor_wind_v0.env()  # a gymnasium.Env
    vec = quadrotor_wind_v0.vector_env(8)  # its VectorEnv
"""

from marl_sampling.envs.quadrotor_wind import __doc__ as _doc
from marl_sampling.envs.quadrotor_wind import env, raw_env, vector_env

__doc__ = f"{__doc__}\n{_doc}"
__all__ = ["env", "raw_env", "vector_env"]
