"""Policy SPECs for the runner: a baseline name, ``policy:PATH``, or ``module:callable``.

* ``physics_inspired`` (any name in ``baselines.available()``): ``baselines.make(name, env)``.
* ``policy:PATH``: a policy directory written by ``train/``, read defensively and rebuilt in
  NumPy (``eval.leaderboard.policy_dir``, whose names this module also provides:
  ``read_manifest``, ``MLPPolicy``, ``PolicyLoadError``, ...); ``load_policy_dir(path, env)``.
* ``module:callable``: ``callable(env)`` must return a ``baselines.Policy``. This imports and
  runs arbitrary code (the module's import alone may do anything), so it is refused unless the
  caller opts in (``allow_code=True``, the runner's ``--allow-code``); never use it for
  untrusted submissions.

Also the labels boards give policies (``policy_label``) and the env config a policy plays a
scenario under (``evaluation_config``, ``config_differences``).
"""

from __future__ import annotations

import dataclasses
import importlib
import pathlib

import baselines
import marl_sampling
from eval.leaderboard.policy_dir import (
    ACTIVATIONS,
    ALGOS,
    MANIFEST_FORMAT,
    MANIFEST_VERSION,
    MAX_HEADER_BYTES,
    MAX_LAYERS,
    MAX_MANIFEST_BYTES,
    MAX_WEIGHTS_BYTES,
    MAX_WIDTH,
    OUTPUTS,
    SPEC_PREFIX,
    Architecture,
    Manifest,
    MLPPolicy,
    PolicyLoadError,
    parse_manifest,
    policy_dir_of,
    policy_from_dir,
    read_manifest,
    read_policy_files,
    read_regular_file,
    shipped_policies_dir,
    shipped_policy_hint,
    validation_message,
)
from marl_sampling import registry

__all__ = [
    "ACTIVATIONS",
    "ALGOS",
    "CODE_REFUSED",
    "FROM_SCRATCH_TRAINERS",
    "MANIFEST_FORMAT",
    "MANIFEST_VERSION",
    "MAX_HEADER_BYTES",
    "MAX_LABEL",
    "MAX_LAYERS",
    "MAX_MANIFEST_BYTES",
    "MAX_WEIGHTS_BYTES",
    "MAX_WIDTH",
    "OUTPUTS",
    "SPEC_PREFIX",
    "Architecture",
    "MLPPolicy",
    "Manifest",
    "PolicyLoadError",
    "config_differences",
    "env_id_of",
    "evaluation_config",
    "is_code_spec",
    "load_policy_dir",
    "make_policy",
    "parse_manifest",
    "policy_dir_of",
    "policy_label",
    "policy_labels",
    "read_manifest",
    "read_policy_files",
    "read_regular_file",
    "resolved_config",
    "shipped_policies_dir",
    "shipped_policy_hint",
    "training_origin",
    "validation_message",
]


def env_id_of(env):
    """The registered id of ``env``: ``metadata["name"]`` (every env of this package sets it),
    else the id under which a Gymnasium env made by ``gymnasium.make`` is registered here."""
    name = env.metadata.get("name")
    gym_id = getattr(getattr(env, "spec", None), "id", None)
    if name is None and gym_id is not None:
        for env_id in registry.registered_envs():
            if registry.spec(env_id).gymnasium_id == gym_id:
                return env_id
    return name


def load_policy_dir(path, env) -> MLPPolicy:
    """A policy directory (manifest.json + weights.safetensors) for ``env``
    (``policy_dir.policy_from_dir`` with the env's registered id, ``env_id_of``)."""
    return policy_from_dir(path, env, env_id_of(env))


MAX_LABEL = 60  # characters of a manifest's own ``name`` shown as a label


def training_origin(manifest: Manifest) -> str:
    """How a stored policy was trained, for boards: ``"from scratch"`` (a learner with no
    teacher and no initial policy: the benchmark's cells, ``from_scratch`` in the manifest, or a
    ``train.benchmarl`` / ``train.ppo`` run without ``init_policy``), ``"cloned"``
    (behaviour cloning of a baseline, ``train.imitate``), ``"from a clone"`` (a learner started
    from a cloned actor, ``init_policy``), or ``""`` where the manifest does not say."""
    extra = manifest.model_extra or {}
    training = manifest.training or {}
    # train.benchmarl nests its flags under "args"; train.ppo writes them beside "trainer"
    args = training.get("args") if isinstance(training.get("args"), dict) else training
    if training.get("trainer") == "train.imitate" or manifest.algo == "bc":
        return "cloned"
    if args.get("init_policy"):
        return "from a clone"
    if extra.get("from_scratch") is True or training.get("trainer") in FROM_SCRATCH_TRAINERS:
        return "from scratch"
    return ""


#: trainers whose runs learn from scratch unless an ``init_policy`` is given
FROM_SCRATCH_TRAINERS = ("train.benchmarl", "train.ppo")


def policy_label(spec: str) -> str:
    """A short name for ``spec`` on boards and in plots: a baseline's name; for a policy
    directory its manifest's ``name`` (a string of at most ``MAX_LABEL`` characters, optional)
    or else the directory's name, with the algorithm that trained it and how
    (``training_origin``): ``td_ippo_bc (ippo, from a clone)``; a ``module:callable`` SPEC as
    it is."""
    path = policy_dir_of(spec)
    if path is None:
        return spec
    name = pathlib.PurePath(path).name or path
    try:
        manifest = read_manifest(path)
    except PolicyLoadError:
        return name
    own = (manifest.model_extra or {}).get("name")
    if isinstance(own, str) and 0 < len(own.strip()) <= MAX_LABEL:
        name = own.strip()
    notes = ", ".join(n for n in (manifest.algo, training_origin(manifest)) if n)
    return f"{name} ({notes})" if notes else name


def policy_labels(specs) -> dict[str, str]:
    """``{spec: policy_label(spec)}``, where a label two SPECs share is the SPEC itself (a
    board's labels tell its policies apart)."""
    labels = {spec: policy_label(spec) for spec in specs}
    taken = [label for label in labels.values()]
    return {spec: label if taken.count(label) == 1 else spec for spec, label in labels.items()}


def resolved_config(env_id: str, overrides: dict) -> dict:
    """Every field of env ``env_id``'s config dataclass with ``overrides`` applied."""

    env = marl_sampling.make(env_id, **overrides)
    cfg = getattr(getattr(env, "unwrapped", env), "cfg", None)
    env.close()
    if cfg is None or not dataclasses.is_dataclass(cfg):
        return dict(overrides)
    return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)}


def config_differences(spec: str, env_id: str, scenario_config: dict) -> dict:
    """``{field: (trained, scenario)}`` for each env config field in which the training config
    that policy SPEC ``spec``'s manifest records differs from ``scenario_config`` (both resolved
    against the env's defaults); empty for a SPEC that is not a policy directory."""
    path = policy_dir_of(spec)
    if path is None:
        return {}
    manifest = read_manifest(path)
    target = resolved_config(env_id, evaluation_config(spec, scenario_config))
    try:
        trained = resolved_config(env_id, dict(manifest.config))
    except (ValueError, TypeError) as err:  # a config this env does not take: say so, run on
        return {"config": (f"{dict(manifest.config)} (not a valid {env_id} config: {err})",
                           dict(scenario_config))}  # fmt: skip
    return {k: (trained.get(k), v) for k, v in target.items() if trained.get(k) != v}


def evaluation_config(spec: str, scenario_config: dict) -> dict:
    """The env config overrides under which policy SPEC ``spec`` plays a scenario: the
    scenario's ``scenario_config``, and for a policy directory the decision interval it was
    trained at (``action_repeat``, its manifest's ``decision_interval``; 1, the field's default,
    is left out). Baselines and ``module:callable`` policies act at the scenario's interval
    (every step unless the scenario sets ``action_repeat``)."""
    config = dict(scenario_config)
    path = policy_dir_of(spec)
    if path is None:
        return config
    k = read_manifest(path).decision_interval
    if k != 1 or "action_repeat" in config:
        config["action_repeat"] = k
    return config


CODE_REFUSED = (
    "policy {spec!r} is module:callable, which imports and runs arbitrary code; pass "
    "--allow-code (allow_code=True) only for code you trust"
)


def is_code_spec(spec: str) -> bool:
    return policy_dir_of(spec) is None and ":" in spec and spec not in baselines.available()


def make_policy(spec: str, env, allow_code: bool = False):
    """The policy of ``spec`` for ``env`` (see the module docstring); a ``module:callable``
    SPEC only with ``allow_code``."""
    path = policy_dir_of(spec)
    if path is not None:
        return load_policy_dir(path, env)
    if spec in baselines.available():
        return baselines.make(spec, env)
    if ":" in spec:
        if not allow_code:
            raise PolicyLoadError(CODE_REFUSED.format(spec=spec))
        module, _, attr = spec.partition(":")
        try:
            factory = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as err:
            raise PolicyLoadError(f"cannot import policy {spec!r}: {err}") from None
        if not callable(factory):
            raise PolicyLoadError(f"policy {spec!r}: {attr} is not callable")
        try:
            policy = factory(env)
        except Exception as err:  # noqa: BLE001 - a submitter's factory failing is a refusal
            raise PolicyLoadError(
                f"policy {spec!r}: {attr}(env) raised {type(err).__name__}: {err}"
            ) from None
        if not callable(getattr(policy, "act", None)) or not callable(
            getattr(policy, "reset", None)
        ):
            raise PolicyLoadError(f"{spec} returned {type(policy).__name__}, not a Policy")
        return policy
    raise PolicyLoadError(
        f"unknown policy {spec!r}: use a baseline ({', '.join(baselines.available())}), "
        "policy:PATH or module:callable (with --allow-code)"
    )
