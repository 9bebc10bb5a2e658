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

#: the team env ids the adapters serve (the registered PettingZoo ``ParallelEnv`` ids)
TEAM_ENV_IDS = ("target_detection_v0", "proximity_flight_v0", "gp_coverage_v0")
