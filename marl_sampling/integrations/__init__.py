"""Adapters from the batched team envs (``marl_sampling.envs.vector.make_vec``) to learning
frameworks. Each submodule imports its framework when it is imported itself; importing this
package (or ``marl_sampling``) imports none of them.

| submodule     | entry point                                     | framework                   |
|---------------|-------------------------------------------------|-----------------------------|
| ``torchrl``   | ``make_env(env_id, num_envs, device, seed,      | TorchRL ``EnvBase``, one    |
|               | **config)``                                     | ``"agents"`` group          |
| ``benchmarl`` | ``MarlSamplingTask`` (a BenchMARL ``Task``)     | BenchMARL 1.5 (on TorchRL)  |
| ``sb3``       | ``make_vec_env(env_id, num_envs, seed,          | stable-baselines3 ``VecEnv``|
|               | **config)``                                     |                             |

Requirements: the ``marl`` extra (``benchmarl``, ``torchrl``, ``tensordict``) for the first two,
the ``train`` extra (``stable-baselines3``) for the last.
"""

from marl_sampling import registry as _registry

#: the team env ids the adapters serve: the package's registered PettingZoo ``ParallelEnv`` ids
#: (every version: ``gp_coverage_v0`` and ``gp_coverage_v1``), from their records
TEAM_ENV_IDS = tuple(e for e in _registry.registered_envs() if _registry.spec(e).kind == "parallel")


def team_vec(env_id: str, num_envs: int, autoreset_mode: str, **config):
    """``make_vec`` of a team env, or ``ValueError`` for a single-agent Gymnasium env id (those
    have their frameworks' own Gymnasium wrappers)."""
    from marl_sampling import registry
    from marl_sampling.envs.vector import make_vec

    kind = registry.spec(env_id).kind
    if kind != "parallel":
        raise ValueError(
            f"{env_id} is a single-agent Gymnasium env; these adapters take the team envs "
            f"{TEAM_ENV_IDS} (and any other registered PettingZoo parallel env)"
        )
    return make_vec(env_id, num_envs, autoreset_mode=autoreset_mode, **config)


def autoreset_name(vec) -> str:
    """The vector env's auto-reset mode in snake case (``"same_step"``, ``"disabled"``)."""
    mode = vec.autoreset_mode
    name = getattr(mode, "name", None)
    return name.lower() if name is not None else str(mode)
