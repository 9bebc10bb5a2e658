"""``pitch_stand_v0``: the versioned module name of ``marl_sampling.envs.pitch_stand``
(a Gymnasium env), whose docstring follows (and ``help(env)``).

    from marl_sampling.envs import pitch_stand_v0
    env = pitch_stand_v0.env()  # a gymnasium.Env
    vec = pitch_stand_v0.vector_env(8)  # its VectorEnv
"""

from marl_sampling.envs.pitch_stand import __doc__ as _doc
from marl_sampling.envs.pitch_stand import env, raw_env, vector_env

__doc__ = f"{__doc__}\n{_doc}"
__all__ = ["env", "raw_env", "vector_env"]
