"""Policy directories: their format, their checked reading and the NumPy policy they hold.

A policy directory (``policy:PATH``), written by ``train/`` (SB3 PPO or SAC, BenchMARL MAPPO,
IPPO, MASAC or ISAC, RLlib PPO): ``manifest.json`` describing the architecture and
``weights.safetensors`` holding the arrays. The network is rebuilt in NumPy from the manifest and
evaluated deterministically (``MLPPolicy``: the action mean, clipped to the action Box, or for the
SAC-like and BenchMARL actors squashed by tanh and rescaled to it); no torch is needed. It acts
for every agent of a ParallelEnv or for the one agent of a Gymnasium env. Nothing a submitter
sends is ever unpickled: a weights file that is not a safetensors file (a pickle, a
``torch.save`` zip, ...) is refused before any of it is interpreted.

This module imports neither ``marl_sampling`` nor ``baselines`` (numpy, pydantic and safetensors
only), so that the sandbox's worker (``eval.leaderboard.sandbox_worker``) builds a policy
directory's policy without loading the envs, numba or the baselines;
``eval.leaderboard.policies`` adds the other SPECs and the env registry
(``policies.load_policy_dir(path, env)`` takes the env's registered id from it).

A policy directory is untrusted input and is read defensively (every refusal is a
``PolicyLoadError`` naming the file or the manifest field; the runner exits 2):

* only regular files directly inside the directory are read: ``weights`` is a plain file name
  (no ``/``, no ``..``, not absolute); a symlink (wherever it points), a hard link (a file with
  more than one name may be a file outside the directory), a FIFO, a device or a directory is
  refused after an ``lstat`` and before it is opened, and the file is opened with
  ``O_NOFOLLOW | O_NONBLOCK`` and checked again on its descriptor (no blocking, no swap);
* size caps: ``MAX_MANIFEST_BYTES`` for the manifest, ``MAX_WEIGHTS_BYTES`` for the weights,
  checked before reading and while reading, and ``MAX_HEADER_BYTES`` for the safetensors
  header, checked from its 8-byte length before any of it is parsed;
* the manifest's schema (``Manifest``): strict types, ``architecture.hidden`` at most
  ``MAX_LAYERS`` widths of 1 to ``MAX_WIDTH``, the activation and output from the lists below,
  ``algo`` one of ``ALGOS``, ``config`` (the env config overrides it was trained with) and
  ``training`` (the trainer's settings) JSON objects with string keys, counts non-negative;
* exact shapes: ``pi.i.weight`` is ``(sizes[i + 1], sizes[i])`` and ``pi.i.bias``
  ``(sizes[i + 1],)`` with ``sizes = [obs_dim, *hidden, act_dim]``, optional ``obs.mean`` and
  ``obs.std`` ``(obs_dim,)`` (the std positive), every array floating point and finite, no other
  array names.
"""

from __future__ import annotations

import json
import os
import pathlib
import stat
import struct
from typing import Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    JsonValue,
    ValidationError,
    field_validator,
    model_validator,
)
from safetensors.numpy import load as load_safetensors

# the policy-directory format: its name and version, the one definition the trainers
# (``train.common.write_policy_dir``) write and this module reads
MANIFEST_FORMAT = "marl_sampling-policy"
MANIFEST_VERSION = 1
MAX_MANIFEST_BYTES = 1 << 20  # 1 MiB
MAX_WEIGHTS_BYTES = 256 << 20  # 256 MiB
MAX_HEADER_BYTES = 1 << 20  # a safetensors header: the largest network allowed needs about 2 KiB
MAX_LAYERS = 16
MAX_WIDTH = 4096
#: the trainers' ``algo`` values: ``train.ppo`` (SB3), ``train.benchmarl``, ``train.rllib``
ALGOS = ("ppo", "sac", "mappo", "ippo", "masac", "isac", "rllib_ppo", "bc")
SPEC_PREFIX = "policy:"
ACTIVATIONS = {"tanh": np.tanh, "relu": lambda x: np.maximum(x, 0.0)}
# how the network's last layer becomes an action in the Box [low, high]
OUTPUTS = {
    "clip": lambda x, low, high: np.clip(x, low, high),  # PPO (and manifests without "output")
    "tanh_scale": lambda x, low, high: low + (np.tanh(x) + 1.0) * 0.5 * (high - low),  # SAC
}


class PolicyLoadError(ValueError):
    """A policy SPEC or file that cannot (or must not) be loaded."""


class Architecture(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid")
    type: Literal["mlp"] = "mlp"
    hidden: list[int] = Field(max_length=MAX_LAYERS)
    activation: Literal["tanh", "relu"] = "tanh"
    output: Literal["clip", "tanh_scale"] = "clip"

    @field_validator("hidden")
    @classmethod
    def _widths(cls, hidden):
        for h in hidden:
            if not 1 <= h <= MAX_WIDTH:
                raise ValueError(f"widths must be 1 to {MAX_WIDTH}, got {h}")
        return hidden


class Manifest(BaseModel):
    """``manifest.json`` of a policy directory (the keys below are checked; other top-level keys,
    such as a ``note``, are kept, unchecked)."""

    model_config = ConfigDict(strict=True, extra="allow")
    format: Literal[MANIFEST_FORMAT]
    version: Literal[MANIFEST_VERSION]
    env_id: str
    architecture: Architecture
    weights: str = "weights.safetensors"
    privileged: bool = False
    algo: Literal[ALGOS] | None = None
    config: dict[str, JsonValue] = Field(default_factory=dict)
    training: dict[str, JsonValue] | None = None
    trained_timesteps: int | None = Field(default=None, ge=0)
    trained_frames: int | None = Field(default=None, ge=0)
    seed: int | None = None
    wall_time_s: float | int | None = Field(default=None, ge=0)
    action_repeat: int | None = Field(default=None, ge=1)

    @property
    def decision_interval(self) -> int:
        """k, the env steps per decision the policy was trained at: ``action_repeat`` (what
        ``train.common.write_policy_dir`` records), else its training ``config``'s, else 1 (a
        manifest from before the field: its policy acted every step)."""
        k = self.config.get("action_repeat", 1)
        return k if self.action_repeat is None else self.action_repeat

    @model_validator(mode="after")
    def _one_interval(self):
        k = self.config.get("action_repeat", 1)
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ValueError(f"config.action_repeat must be an integer >= 1, got {k!r}")
        if (
            self.action_repeat is not None
            and "action_repeat" in self.config
            and (k != self.action_repeat)
        ):
            raise ValueError(
                f"action_repeat {self.action_repeat} and config.action_repeat {k} disagree"
            )
        return self

    @field_validator("weights")
    @classmethod
    def _plain_name(cls, name):
        if not name.endswith(".safetensors"):
            raise ValueError(f"only .safetensors weights are accepted, got {name!r}")
        bad = ("/", "\\", "\x00")
        if name == ".safetensors" or any(c in name for c in bad) or name.startswith(".."):
            raise ValueError(f"must be a file name inside the policy directory, got {name!r}")
        return name


def validation_message(err: ValidationError, what: str) -> str:
    """One line naming the first failing field of a pydantic ``ValidationError``."""
    first = err.errors()[0]
    where = ".".join(str(p) for p in first["loc"]) or "(top level)"
    more = f" (and {err.error_count() - 1} more)" if err.error_count() > 1 else ""
    return f"{what}: field {where}: {first['msg']}{more}"


def read_regular_file(root, name: str, cap: int) -> bytes:
    """The bytes of ``root/name``, only if it is a regular file (not a symlink, hard link, FIFO,
    device or directory) directly inside ``root`` and at most ``cap`` bytes; else
    ``PolicyLoadError``."""
    root = pathlib.Path(root)
    path = root / name
    if os.sep in name or (os.altsep and os.altsep in name) or name in ("", ".", ".."):
        raise PolicyLoadError(f"{path}: must be a file name inside {root}")
    try:
        dir_fd = os.open(root, os.O_RDONLY | os.O_DIRECTORY)
    except OSError as err:
        raise PolicyLoadError(f"{root}: not a readable directory ({err.strerror})") from None
    try:
        try:
            st = os.stat(name, dir_fd=dir_fd, follow_symlinks=False)
        except FileNotFoundError:
            raise PolicyLoadError(f"{path}: no such file") from None
        if stat.S_ISLNK(st.st_mode):
            raise PolicyLoadError(f"{path}: is a symlink (only regular files are read)")
        if not stat.S_ISREG(st.st_mode):
            raise PolicyLoadError(f"{path}: not a regular file (only regular files are read)")
        if st.st_nlink != 1:
            raise PolicyLoadError(
                f"{path}: has {st.st_nlink} hard links (only files with one name are read)"
            )
        if st.st_size > cap:
            raise PolicyLoadError(f"{path}: {st.st_size} bytes, more than the cap of {cap}")
        flags = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
        try:
            fd = os.open(name, flags, dir_fd=dir_fd)
        except OSError as err:
            raise PolicyLoadError(f"{path}: cannot open ({err.strerror})") from None
        with os.fdopen(fd, "rb") as f:
            st2 = os.fstat(f.fileno())
            same = (st2.st_dev, st2.st_ino, st2.st_nlink) == (st.st_dev, st.st_ino, 1)
            if not stat.S_ISREG(st2.st_mode) or not same:
                raise PolicyLoadError(f"{path}: changed while being opened")
            raw = f.read(cap + 1)
        if len(raw) > cap:
            raise PolicyLoadError(f"{path}: more than the cap of {cap} bytes")
        return raw
    finally:
        os.close(dir_fd)


def _read_safetensors(raw: bytes, path) -> dict:
    """Arrays of a safetensors file's bytes, after checking that it is one (8-byte length +
    JSON header)."""
    if len(raw) < 10:
        raise PolicyLoadError(f"{path}: too short to be a safetensors file")
    (n,) = struct.unpack("<Q", raw[:8])
    header = raw[8 : 8 + min(n, MAX_HEADER_BYTES)] if 8 + n <= len(raw) else b""
    if not header.lstrip().startswith(b"{"):
        raise PolicyLoadError(
            f"{path} is not a safetensors file (refusing it: pickled or torch.save weights can "
            "run code when loaded; export the weights with safetensors)"
        )
    if n > MAX_HEADER_BYTES:  # before any of it is parsed
        raise PolicyLoadError(
            f"{path}: safetensors header of {n} bytes, more than the cap of {MAX_HEADER_BYTES}"
        )
    try:
        json.loads(header)
        return load_safetensors(raw)
    except Exception as err:  # noqa: BLE001 - any parse failure is a refusal
        raise PolicyLoadError(f"{path}: malformed safetensors file ({err})") from None


def _spaces(env) -> tuple:
    """(observation space, action space) of one agent of a ParallelEnv, or of a Gymnasium env."""
    if hasattr(env, "possible_agents"):
        agent = env.possible_agents[0]
        return env.observation_space(agent), env.action_space(agent)
    return env.observation_space, env.action_space


class MLPPolicy:
    """A deterministic MLP policy with Box actions, built from a manifest and named arrays: for a
    PettingZoo env one network shared by all agents (parameter sharing; ``act`` maps the
    observation dict to an action dict), for a Gymnasium env ``act`` maps the observation array
    to an action array. The architecture's ``output`` is ``"clip"`` (default) or
    ``"tanh_scale"`` (``low + (tanh(x) + 1) / 2 * (high - low)``). ``env_id`` (for messages):
    the env's registered id, by default its ``metadata["name"]``."""

    privileged = False

    def __init__(self, env, manifest: dict, arrays: dict, name: str, env_id: str | None = None):
        env_id = env.metadata.get("name") if env_id is None else env_id
        arch = Architecture.model_validate(manifest["architecture"])
        self.name = name
        self.activation, self.output = ACTIVATIONS[arch.activation], OUTPUTS[arch.output]
        self.multi = hasattr(env, "possible_agents")
        obs_space, act_space = _spaces(env)
        if len(act_space.shape) != 1:
            raise PolicyLoadError(f"policy {name}: needs a 1-D Box action space")
        obs_dim, act_dim = int(np.prod(obs_space.shape)), int(act_space.shape[0])
        sizes = [obs_dim, *arch.hidden, act_dim]
        expected = {}
        for i in range(len(sizes) - 1):
            expected[f"pi.{i}.weight"] = (sizes[i + 1], sizes[i])
            expected[f"pi.{i}.bias"] = (sizes[i + 1],)
        optional = {"obs.mean": (obs_dim,), "obs.std": (obs_dim,)}
        unknown = sorted(set(arrays) - set(expected) - set(optional))
        if unknown:
            raise PolicyLoadError(f"policy {name}: unexpected arrays {unknown}")
        checked = {}
        for key, shape in {**expected, **optional}.items():
            if key not in arrays:
                if key in expected:
                    raise PolicyLoadError(f"policy {name}: array {key} is missing")
                continue
            a = np.asarray(arrays[key])
            if a.shape != shape:
                raise PolicyLoadError(
                    f"policy {name}: array {key} has shape {a.shape}, the manifest's hidden "
                    f"{arch.hidden} and env {env_id} ({obs_dim} -> {act_dim}) need {shape}"
                )
            if a.dtype.kind != "f":
                raise PolicyLoadError(f"policy {name}: array {key} is {a.dtype}, not floating")
            if not np.all(np.isfinite(a)):
                raise PolicyLoadError(f"policy {name}: array {key} holds NaN or inf")
            checked[key] = a.astype(np.float64)
        self.layers = [
            (checked[f"pi.{i}.weight"], checked[f"pi.{i}.bias"]) for i in range(len(sizes) - 1)
        ]
        self.low = np.asarray(act_space.low, np.float64)
        self.high = np.asarray(act_space.high, np.float64)
        if arch.output == "tanh_scale" and not np.all(np.isfinite(self.high - self.low)):
            raise PolicyLoadError(f"policy {name}: output 'tanh_scale' needs a bounded Box")
        self.obs_mean = checked.get("obs.mean", np.zeros(obs_dim))
        self.obs_std = checked.get("obs.std", np.ones(obs_dim))
        if not np.all(self.obs_std > 0):
            raise PolicyLoadError(f"policy {name}: array obs.std must be positive")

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


def shipped_policies_dir() -> pathlib.Path | None:
    """The folder of the policy directories this distribution ships:
    ``eval/leaderboard/shipped_policies`` of an installed wheel (``pyproject.toml`` maps
    ``policies/`` there), else ``policies/`` of the checkout this package runs from; None when
    neither exists."""
    here = pathlib.Path(__file__).resolve().parent
    for folder in (here / "shipped_policies", here.parents[1] / "policies"):
        if folder.is_dir():
            return folder
    return None


def shipped_policy_hint(path) -> str:
    """For a policy directory ``path`` that does not exist: where the shipped policy of the same
    name is, as a SPEC to pass (``policy:/.../td_ippo_bc``), or "" when none is."""
    folder = shipped_policies_dir()
    name = pathlib.PurePath(path).name
    if folder is None or not name or not (folder / name / "manifest.json").is_file():
        return ""
    return f"; the shipped policy {name} is policy:{folder / name}"


def read_manifest(root) -> Manifest:
    """The validated manifest of policy directory ``root``, a path resolved against the working
    directory (``PolicyLoadError`` naming the field that fails; for a missing directory whose
    name is a shipped policy's, the error names where that one is)."""
    root = pathlib.Path(root)
    if not root.is_dir():
        raise PolicyLoadError(
            f"{root.absolute()}: not a directory (a policy directory holds manifest.json)"
            + shipped_policy_hint(root)
        )
    raw = read_regular_file(root, "manifest.json", MAX_MANIFEST_BYTES)
    return parse_manifest(raw, root / "manifest.json")


def parse_manifest(raw: bytes, path) -> Manifest:
    """The validated manifest of the bytes ``raw`` read from ``path``."""
    try:
        data = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise PolicyLoadError(f"{path}: not JSON ({err})") from None
    except RecursionError:
        raise PolicyLoadError(f"{path}: nested too deeply") from None
    if not isinstance(data, dict):
        raise PolicyLoadError(f"{path}: must hold a JSON object, got {type(data).__name__}")
    if data.get("format") != MANIFEST_FORMAT or data.get("version") != MANIFEST_VERSION:
        raise PolicyLoadError(f"{path}: not a {MANIFEST_FORMAT} v{MANIFEST_VERSION} manifest")
    try:
        return Manifest.model_validate(data)
    except ValidationError as err:
        raise PolicyLoadError(validation_message(err, str(path))) from None
    except RecursionError:
        raise PolicyLoadError(f"{path}: nested too deeply") from None


def read_policy_files(root) -> tuple[Manifest, bytes, bytes]:
    """(manifest, its bytes, the weights' bytes) of policy directory ``root``, each file read
    once under ``read_regular_file``'s checks and the weights checked to be safetensors."""
    root = pathlib.Path(root)
    if not root.is_dir():
        raise PolicyLoadError(f"{root}: not a directory (a policy directory holds manifest.json)")
    raw = read_regular_file(root, "manifest.json", MAX_MANIFEST_BYTES)
    manifest = parse_manifest(raw, root / "manifest.json")
    weights = read_regular_file(root, manifest.weights, MAX_WEIGHTS_BYTES)
    _read_safetensors(weights, root / manifest.weights)
    return manifest, raw, weights


def policy_from_dir(path, env, env_id: str) -> MLPPolicy:
    """The policy of directory ``path`` for ``env``, whose registered id is ``env_id`` (the
    manifest's ``env_id`` must be it)."""
    root = pathlib.Path(path)
    manifest = read_manifest(root)
    if manifest.env_id != env_id:
        raise PolicyLoadError(f"policy {root} was trained on {manifest.env_id!r}, not {env_id!r}")
    raw = read_regular_file(root, manifest.weights, MAX_WEIGHTS_BYTES)
    arrays = _read_safetensors(raw, root / manifest.weights)
    return MLPPolicy(env, manifest.model_dump(), arrays, name=f"policy:{root}", env_id=env_id)


def policy_dir_of(spec: str) -> str | None:
    """The directory of a ``policy:DIR`` SPEC, else None."""
    return spec.removeprefix(SPEC_PREFIX) if spec.startswith(SPEC_PREFIX) else None
