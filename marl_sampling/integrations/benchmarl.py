"""BenchMARL adapter: the team envs as a BenchMARL task family (``MarlSamplingTask``).

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from marl_sampling.integrations.benchmarl import MarlSamplingTask

    task = MarlSamplingTask.TARGET_DETECTION_V0.get_task({"n_vehicles": 4, "horizon": 200})
    Experiment(task, MappoConfig.get_from_yaml(), MlpConfig.get_from_yaml(), seed=0,
               config=ExperimentConfig.get_from_yaml()).run()

A task's config is the env's config overrides (the fields of its config dataclass, as in
``marl_sampling.make``; ``action_repeat`` = k the env steps per decision, ``max_steps`` is then
the horizon in decisions, ceil(horizon / k)), optionally the TorchRL adapter's
``temperature_reward``, and the normalisers of the task's env transforms (TorchRL's, applied by
BenchMARL to its training and evaluation envs alike, ``get_env_transforms``):

* ``observation_norm``: ``{"loc": [...], "scale": [...]}``, one entry per observation feature:
  TorchRL's ``ObservationNorm`` (``standard_normal``: ``(obs - loc) / scale``) on
  ``("agents", "observation")``, fixed statistics (the trainer measures them once, e.g. on
  random rollouts, and exports them with the actor so that NumPy evaluation does the same);
* ``reward_scale``: a float, TorchRL's ``RewardScaling`` (``reward * scale``) on
  ``("agents", "reward")``: return normalisation with a fixed scale (BenchMARL's episode returns
  in its logs are then scaled too).

``get_task()`` / ``get_from_yaml()`` without a path use the env's own
defaults (there is no yaml inside BenchMARL's package for these tasks). The envs are the TorchRL
adapter's (``marl_sampling.integrations.torchrl``): already batched, one group ``"agents"``,
continuous actions in [-1, 1] only (MAPPO, IPPO, MASAC, ISAC, IDDPG, MADDPG, ...), the global
``"state"`` given to BenchMARL as its state spec (centralised critics read it), the per-agent
infos as its info spec (BenchMARL logs them), no action mask. ``max_steps`` is the env's
``horizon`` over ``action_repeat``, rounded up. The agents' ``"mask"`` (agents still acting) is
left out of the observation spec, so no model reads it; an agent that left sees zeros and gets
reward 0 (black death).
"""

from __future__ import annotations

import copy
from collections.abc import Callable

from marl_sampling._extras import needs_extra

with needs_extra("marl_sampling.integrations.benchmarl", "marl"):
    from benchmarl.environments.common import Task, TaskClass
    from torchrl.data import Composite
    from torchrl.envs import EnvBase

from marl_sampling.integrations import TEAM_ENV_IDS
from marl_sampling.integrations.torchrl import GROUP, make_env

#: task config keys that are the TorchRL adapter's options, not env config fields
ADAPTER_KEYS = ("temperature_reward",)
#: task config keys that configure the task's env transforms (``get_env_transforms``)
TRANSFORM_KEYS = ("observation_norm", "reward_scale")


def _base(env: EnvBase):
    """The ``TeamTorchRLEnv`` under BenchMARL's transforms."""
    while hasattr(env, "base_env"):
        env = env.base_env
    return env


class MarlSamplingClass(TaskClass):
    """The TaskClass of every team env: ``name`` is the env id upper-cased."""

    @property
    def env_id(self) -> str:
        return self.name.lower()

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed, device
    ) -> Callable[[], EnvBase]:
        if not continuous_actions:
            raise ValueError(f"{self.env_id} has continuous actions only")
        config = copy.deepcopy(self.config)
        adapter = {k: config.pop(k) for k in ADAPTER_KEYS if k in config}
        for key in TRANSFORM_KEYS:
            config.pop(key, None)
        env_id = self.env_id
        return lambda: make_env(env_id, num_envs, device=device, seed=seed, **adapter, **config)

    def get_env_transforms(self, env: EnvBase) -> list:
        """TorchRL's ``ObservationNorm`` and ``RewardScaling`` for the task config's
        ``observation_norm`` and ``reward_scale`` (see the module docstring); none by default."""
        import torch
        from torchrl.envs import ObservationNorm, RewardScaling

        out = []
        norm = self.config.get("observation_norm")
        if norm is not None:
            loc = torch.as_tensor(norm["loc"], dtype=torch.float32)
            scale = torch.as_tensor(norm["scale"], dtype=torch.float32)
            dim = _base(env).full_observation_spec_unbatched[GROUP, "observation"].shape[-1]
            if loc.shape != (dim,) or scale.shape != (dim,) or not bool((scale > 0).all()):
                raise ValueError(
                    f"observation_norm needs loc and positive scale of {dim} features, got "
                    f"{tuple(loc.shape)} and {tuple(scale.shape)}"
                )
            out.append(
                ObservationNorm(loc, scale, in_keys=[(GROUP, "observation")], standard_normal=True)
            )
        scale = self.config.get("reward_scale")
        if scale is not None:
            if not float(scale) > 0:
                raise ValueError(f"reward_scale must be positive, got {scale!r}")
            out.append(RewardScaling(0.0, float(scale), in_keys=[(GROUP, "reward")]))
        return out

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        base = _base(env)
        return -(-int(base.cfg.horizon) // base.cfg.action_repeat)

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return {GROUP: list(_base(env).agent_names)}

    def _group_entries(self, env: EnvBase, keep: str) -> Composite:
        spec = _base(env).full_observation_spec_unbatched.clone()
        for key in list(spec[GROUP].keys()):
            if key != keep:
                del spec[(GROUP, key)]
        del spec["state"]
        return spec

    def observation_spec(self, env: EnvBase) -> Composite:
        return self._group_entries(env, "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        if not _base(env).info_keys:
            return None
        return self._group_entries(env, "info")

    def state_spec(self, env: EnvBase) -> Composite | None:
        spec = _base(env).full_observation_spec_unbatched
        return Composite({"state": spec["state"].clone()})

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return _base(env).full_action_spec_unbatched.clone()

    @staticmethod
    def env_name() -> str:
        return "marl_sampling"


class _MarlSamplingTasks(Task):
    """The methods of ``MarlSamplingTask`` (an Enum with members cannot be subclassed)."""

    @staticmethod
    def associated_class():
        return MarlSamplingClass

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        """The task with the env's default config, or with the overrides in the yaml at
        ``path``."""
        if path is None:
            return self.get_task(config={})
        from benchmarl.utils import _read_yaml_config

        return self.get_task(config=dict(_read_yaml_config(path)))


#: The team envs of ``marl_sampling`` as BenchMARL tasks: one member per registered team env
#: id, upper case (``GP_COVERAGE_V1``), from the registry's records (``TEAM_ENV_IDS``)
MarlSamplingTask = _MarlSamplingTasks(
    "MarlSamplingTask",
    [e.upper() for e in TEAM_ENV_IDS],
    module=__name__,
    qualname="MarlSamplingTask",
)
