"""Policy SPECs for the runner: a baseline name, ``ppo:PATH``, or ``module:callable``.

* ``physics_inspired`` (any name in ``baselines.available()``): ``baselines.make(name, env)``.
* ``ppo:PATH``: a policy directory written by ``train/`` (PPO or SAC): ``manifest.json``
  describing the architecture and ``weights.safetensors`` holding the arrays. The network is
  rebuilt in NumPy from the manifest and evaluated deterministically (the action mean, clipped
  to the action Box, or for SAC squashed by tanh and rescaled to it); no torch is needed. It acts
  for every agent of a ParallelEnv or for the one agent of a Gymnasium env.
  Nothing a submitter sends is ever unpickled: a weights file that is not a safetensors file
  (a pickle, a ``torch.save`` zip, ...) is refused before any of it is interpreted.
* ``module:callable``: ``callable(env)`` must return a ``baselines.Policy``. This runs the
  submitter's code: use it for your own policies, not for untrusted submissions.
"""

from __future__ import annotations

import importlib
import json
import pathlib
import struct

import numpy as np

MANIFEST_FORMAT = "marl_sampling-policy"
MANIFEST_VERSION = 1
ACTIVATIONS = {"tanh": np.tanh, "relu": lambda x: np.maximum(x, 0.0)}
# how the network's last layer becomes an action in the Box [low, high]
OUTPUTS = {
    "clip": lambda x, low, high: np.clip(x, low, high),  # PPO (and manifests without "output")
    "tanh_scale": lambda x, low, high: low + (np.tanh(x) + 1.0) * 0.5 * (high - low),  # SAC
}


class PolicyLoadError(ValueError):
    """A policy SPEC or file that cannot (or must not) be loaded."""


def _read_safetensors(path: pathlib.Path) -> dict:
    """Arrays of a safetensors file, after checking that it is one (8-byte length + JSON)."""
    raw = path.read_bytes()
    if len(raw) < 10:
        raise PolicyLoadError(f"{path}: too short to be a safetensors file")
    (n,) = struct.unpack("<Q", raw[:8])
    header = raw[8 : 8 + n] if 8 + n <= len(raw) else b""
    if not header.lstrip().startswith(b"{"):
        raise PolicyLoadError(
            f"{path} is not a safetensors file (refusing it: pickled or torch.save weights can "
            "run code when loaded; export the weights with safetensors)"
        )
    try:
        json.loads(header)
        from safetensors.numpy import load

        return load(raw)
    except Exception as err:  # noqa: BLE001 - any parse failure is a refusal
        raise PolicyLoadError(f"{path}: malformed safetensors file ({err})") from None


def _spaces(env) -> tuple:
    """(observation space, action space) of one agent of a ParallelEnv, or of a Gymnasium env."""
    if hasattr(env, "possible_agents"):
        agent = env.possible_agents[0]
        return env.observation_space(agent), env.action_space(agent)
    return env.observation_space, env.action_space


def env_id_of(env):
    """The registered id of ``env``: ``metadata["name"]`` (every env of this package sets it),
    else the id under which a Gymnasium env made by ``gymnasium.make`` is registered here."""
    name = env.metadata.get("name")
    gym_id = getattr(getattr(env, "spec", None), "id", None)
    if name is None and gym_id is not None:
        from marl_sampling import registry

        for env_id in registry.registered_envs():
            if registry.spec(env_id).gymnasium_id == gym_id:
                return env_id
    return name


class MLPPolicy:
    """A deterministic MLP policy with Box actions, built from a manifest and named arrays: for a
    PettingZoo env one network shared by all agents (parameter sharing; ``act`` maps the
    observation dict to an action dict), for a Gymnasium env ``act`` maps the observation array
    to an action array. The architecture's ``output`` is ``"clip"`` (default) or
    ``"tanh_scale"`` (``low + (tanh(x) + 1) / 2 * (high - low)``)."""

    privileged = False

    def __init__(self, env, manifest: dict, arrays: dict, name: str):
        arch = manifest["architecture"]
        self.name = name
        activation = arch.get("activation", "tanh")
        output = arch.get("output", "clip")
        if activation not in ACTIVATIONS:
            raise PolicyLoadError(
                f"policy {name}: activation must be one of {sorted(ACTIVATIONS)}, "
                f"got {activation!r}"
            )
        if output not in OUTPUTS:
            raise PolicyLoadError(
                f"policy {name}: output must be one of {sorted(OUTPUTS)}, got {output!r}"
            )
        self.activation, self.output = ACTIVATIONS[activation], OUTPUTS[output]
        self.layers = []
        for i in range(len(arch["hidden"]) + 1):
            w, b = arrays[f"pi.{i}.weight"], arrays[f"pi.{i}.bias"]
            self.layers.append((np.asarray(w, np.float64), np.asarray(b, np.float64)))
        self.multi = hasattr(env, "possible_agents")
        obs_space, act_space = _spaces(env)
        obs_dim = int(np.prod(obs_space.shape))
        n_in, n_out = self.layers[0][0].shape[1], self.layers[-1][0].shape[0]
        act_dim = act_space.shape[0] if len(act_space.shape) == 1 else act_space.shape
        if n_in != obs_dim or n_out != act_dim:
            raise PolicyLoadError(
                f"policy {name}: network maps {n_in} -> {n_out}, env needs {obs_dim} -> {act_dim}"
            )
        self.low = np.asarray(act_space.low, np.float64)
        self.high = np.asarray(act_space.high, np.float64)
        if output == "tanh_scale" and not np.all(np.isfinite(self.high - self.low)):
            raise PolicyLoadError(f"policy {name}: output 'tanh_scale' needs a bounded Box")
        self.obs_mean = np.asarray(arrays.get("obs.mean", np.zeros(obs_dim)), np.float64)
        self.obs_std = np.asarray(arrays.get("obs.std", np.ones(obs_dim)), np.float64)

    def reset(self, seed=None):
        return None

    def forward(self, obs: np.ndarray) -> np.ndarray:
        """Actions of a batch of flat observations ``(n, obs_dim)`` (or of one, ``(obs_dim,)``)."""
        x = (np.asarray(obs, np.float64) - self.obs_mean) / self.obs_std
        for i, (w, b) in enumerate(self.layers):
            x = x @ w.T + b
            if i < len(self.layers) - 1:
                x = self.activation(x)
        return self.output(x, self.low, self.high)

    def act(self, observations):
        if not self.multi:
            return self.forward(np.asarray(observations).reshape(-1)).astype(np.float32)
        agents = list(observations)
        if not agents:
            return {}
        batch = np.stack([np.asarray(observations[a]).reshape(-1) for a in agents])
        out = self.forward(batch).astype(np.float32)
        return {a: out[i] for i, a in enumerate(agents)}


def load_policy_dir(path, env) -> MLPPolicy:
    """A policy directory (manifest.json + weights.safetensors) for ``env``."""
    root = pathlib.Path(path)
    manifest_path = root / "manifest.json"
    if not manifest_path.is_file():
        raise PolicyLoadError(f"{root}: no manifest.json (not a policy directory)")
    try:
        manifest = json.loads(manifest_path.read_text())
    except json.JSONDecodeError as err:
        raise PolicyLoadError(f"{manifest_path}: not JSON ({err})") from None
    if manifest.get("format") != MANIFEST_FORMAT or manifest.get("version") != MANIFEST_VERSION:
        raise PolicyLoadError(
            f"{manifest_path}: not a {MANIFEST_FORMAT} v{MANIFEST_VERSION} manifest"
        )
    if manifest.get("env_id") != env_id_of(env):
        raise PolicyLoadError(
            f"policy {root} was trained on {manifest.get('env_id')!r}, not {env_id_of(env)!r}"
        )
    weights = root / manifest.get("weights", "weights.safetensors")
    if weights.suffix != ".safetensors":
        raise PolicyLoadError(f"{weights}: only .safetensors weights are accepted")
    return MLPPolicy(env, manifest, _read_safetensors(weights), name=f"ppo:{root}")


def make_policy(spec: str, env):
    """The policy of ``spec`` for ``env`` (see the module docstring)."""
    import baselines

    if spec in baselines.available():
        return baselines.make(spec, env)
    if spec.startswith("ppo:"):
        return load_policy_dir(spec[4:], env)
    if ":" in spec:
        module, _, attr = spec.partition(":")
        try:
            factory = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as err:
            raise PolicyLoadError(f"cannot import policy {spec!r}: {err}") from None
        policy = factory(env)
        if not hasattr(policy, "act") or not hasattr(policy, "reset"):
            raise PolicyLoadError(f"{spec} returned {type(policy).__name__}, not a Policy")
        return policy
    raise PolicyLoadError(
        f"unknown policy {spec!r}: use a baseline ({', '.join(baselines.available())}), "
        "ppo:PATH or module:callable"
    )
