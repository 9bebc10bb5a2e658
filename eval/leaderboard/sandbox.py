"""Evaluate a policy in a separate worker process with limits (``eval.leaderboard.run --sandbox``).

``sandboxed_policy(spec, env_id, config, limits)`` returns a ``SandboxedPolicy``: it has the
``Policy`` interface (``reset``, ``act``, ``privileged``) but builds and runs the policy in a
worker process, one per runner process and (spec, scenario, limits), reused from episode to
episode (each ``reset`` rebuilds the policy inside the worker, so an episode sees the same fresh
policy as an unsandboxed one) and retired after ``EPISODES_PER_WORKER`` episodes, a failure, or
the run's end. The worker's start is paid once per worker and kept short: a policy directory's
worker runs ``eval.leaderboard.sandbox_worker.serve``, which builds the policy on its env's
spaces alone (sent by the runner) and imports neither ``marl_sampling`` nor numba nor
``baselines`` (a baseline or ``module:callable`` policy gets the env itself, built in the worker:
``serve_with_env``); the runner does not wait for the worker's first answer until the episode's
first ``reset``, so the worker starts while the runner resets its env.

The worker is the interpreter in isolated mode (``python -I``: neither the working directory
nor ``PYTHON*`` variables reach its import path, so a ``json.py`` or an ``eval/`` beside the
caller is never imported) with this checkout first on its path, a minimal environment (no
variable of the caller's but the ``MARL_SAMPLING_*`` and ``NUMBA_*`` ones and the numerics
mode's ``NUMERICS_VARIABLES``), a scratch folder as
its working directory, and these limits (``Limits``):

* ``RLIMIT_AS`` = ``memory_mb`` (address space, MiB), one BLAS / OpenMP thread (numba keeps
  the runner's thread count, on which it keys its cached parallel kernels), and
  ``RLIMIT_CPU`` = ``cpu_s`` CPU seconds per episode (the runner raises the soft limit by
  ``cpu_s`` for each episode a reset starts; the kernel stops the worker past it);
* ``startup_s`` to build the policy (imports included) and ``act_s`` for each ``reset`` or
  ``act`` answer (times the lanes, below), measured by the runner, which kills the worker past
  it.

Lanes: ``reset_lanes(seeds)`` starts one episode per seed at once, each with its own freshly
built policy, and ``act_lanes({lane: observations})`` answers every lane still playing in one
round trip (``eval.rollout.rollout_lanes``; ``reset`` and ``act`` are the one-lane case), so a
run of many short episodes pays one round trip per step, not one per episode and step.

Isolation (``Limits.isolation``): where Debian's ``bubblewrap`` (``bwrap``) can make its
namespaces, the worker runs inside it (``"auto"``, the default; ``"bwrap"`` refuses to run
without it, the CLI's ``--require-isolation``): no network (its own network namespace), its own
PID namespace (every process the policy starts dies with the sandbox, ``--die-with-parent``),
no capabilities, a read-only view of the system libraries, the interpreter, this checkout and
the submission, and one writable scratch folder (``/tmp``, a tmpfs of ``SCRATCH_MB``); nothing
else of the machine's files is visible. Without it (``"process"``, or ``"auto"`` where bwrap is
missing, which prints ``NOT_A_BOUNDARY`` once) the worker is a plain process in its own process
group (killed as a group, and with the runner: ``PR_SET_PDEATHSIG``), and every process it
starts inherits a mark in its environment (``MARK_VARIABLE``, a random value per worker) by which
``close`` also kills those that left the group (a ``setsid`` daemon); limits, not a boundary: it
can read the user's files and use the network, and a process that drops the mark (an ``exec``
with another environment) outlives it.

Runner and worker speak one JSON object per line (strict JSON, no pickling in either direction:
unpickling what a worker sends would let it run code in the runner); the worker's own stdout is
sent to its stderr (discarded) so that prints cannot break the protocol; an answer longer than
``MAX_MESSAGE_BYTES`` is refused. Observations travel as their bytes (base64 with dtype and
shape, ``sandbox_worker.encode_array``), exact, so a sandboxed episode equals the same policy's
episode in the runner's process, bit for bit; actions come back as JSON numbers. The runner
checks every action (the agents asked for, the action space's shape, finite values) before the
env sees it.

A crash, a limit, a timeout or a bad action raises ``SandboxError``: its ``category`` (one of
``CATEGORIES``, the only words of a failure the runner stores and a board publishes) and its
``detail`` (what went wrong, possibly text the policy wrote: kept for the host's private log).
"""

from __future__ import annotations

import atexit
import ctypes
import functools
import json
import math
import os
import pathlib
import resource
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass
from multiprocessing.util import Finalize

import numba
import numpy as np
from gymnasium.spaces import Box

import marl_sampling
from eval.leaderboard.policies import env_id_of, make_policy, policy_dir_of
from eval.leaderboard.sandbox_worker import encode_array, serve

MAX_MESSAGE_BYTES = 16 << 20
ROOT = pathlib.Path(__file__).resolve().parents[2]  # the folder holding the eval package
#: what a failed sandboxed episode records (``failure``), never the policy's own words
CATEGORIES = ("timeout", "crash", "bad action", "memory", "cpu time")
ISOLATION = ("auto", "bwrap", "process")
MAX_MEMORY_MB = 1 << 20  # 1 TiB
MAX_CPU_S = 7 * 86400
MAX_WAIT_S = 86400.0
SCRATCH_MB = 64
MARK_VARIABLE = "MARL_SAMPLING_SANDBOX_MARK"
EPISODES_PER_WORKER = 64
NOT_A_BOUNDARY = (
    "warning: bubblewrap (bwrap) is not usable here: the policy runs in a process sandbox, which "
    "limits memory, CPU and time but is NOT a security boundary (the policy can read your files "
    "and use the network); install Debian's bubblewrap, or pass --require-isolation to refuse "
    "to run without it"
)
# the worker's program: a policy directory's (light: no env, numba or baselines) or the env's
_BOOT = (
    "import sys; sys.path.insert(0, sys.argv[1]); sys.path += sys.argv[2:]; from eval.leaderboard."
)
BOOT_SPACES = _BOOT + "sandbox_worker import serve; serve()"
BOOT_ENV = _BOOT + "sandbox import serve_with_env; serve_with_env()"


@dataclass(frozen=True)
class Limits:
    memory_mb: int = 4096
    cpu_s: int = 900
    startup_s: float = 180.0
    act_s: float = 10.0
    isolation: str = "auto"

    def __post_init__(self):
        for name, high, kinds in (
            ("memory_mb", MAX_MEMORY_MB, (int,)),
            ("cpu_s", MAX_CPU_S, (int,)),
            ("startup_s", MAX_WAIT_S, (int, float)),
            ("act_s", MAX_WAIT_S, (int, float)),
        ):
            value = getattr(self, name)
            number = isinstance(value, kinds) and not isinstance(value, bool)
            if not number or not math.isfinite(value) or not 0 < value <= high:
                kind = "an integer" if kinds == (int,) else "a finite number"
                raise ValueError(
                    f"sandbox limit {name} must be {kind} in (0, {high:g}], got {value!r}"
                )
        if self.isolation not in ISOLATION:
            raise ValueError(
                f"sandbox isolation must be one of {ISOLATION}, got {self.isolation!r}"
            )


class SandboxError(RuntimeError):
    """The sandboxed policy crashed, hit a limit, timed out or gave a bad action: ``category``
    (one of ``CATEGORIES``) and ``detail`` (for the host only)."""

    def __init__(self, category: str, detail: str):
        super().__init__(category, detail)
        self.category, self.detail = category, detail

    def __str__(self):
        return f"{self.category}: {self.detail}"


@functools.cache
def bwrap() -> str | None:
    """The path of a ``bwrap`` that can make the sandbox's namespaces here, else None."""
    path = shutil.which("bwrap")
    if path is None:
        return None
    try:
        probe = subprocess.run(
            [path, *_NAMESPACES, "--ro-bind", "/", "/", "--", "true"],
            capture_output=True,
            timeout=30,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return path if probe.returncode == 0 else None


_NAMESPACES = (
    "--unshare-all",
    "--unshare-user",
    "--disable-userns",
    "--die-with-parent",
    "--new-session",
    "--cap-drop",
    "ALL",
)
_warned = False


def isolation_mode(limits: Limits) -> str:
    """``"bwrap"`` or ``"process"`` for ``limits``; ``ValueError`` where bwrap is required and
    not usable; prints ``NOT_A_BOUNDARY`` (once per process) where ``"auto"`` falls back."""
    global _warned
    if limits.isolation == "process":
        return "process"
    if bwrap() is not None:
        return "bwrap"
    if limits.isolation == "bwrap":
        raise ValueError(
            "--require-isolation: bubblewrap (bwrap) is missing or cannot make namespaces here "
            "(install Debian's bubblewrap; user namespaces must be enabled)"
        )
    if not _warned:
        print(NOT_A_BOUNDARY, file=sys.stderr)
        _warned = True
    return "process"


def _encode_obs(obs):
    if isinstance(obs, dict):
        return {k: encode_array(v) for k, v in obs.items()}
    return encode_array(obs)


def _describe_box(space) -> dict | None:
    """A ``gymnasium.spaces.Box`` as JSON (``_box`` rebuilds it), else None."""
    if type(space) is not Box:
        return None
    return {"low": encode_array(space.low), "high": encode_array(space.high)}


def _describe_spaces(env, env_id: str) -> dict | None:
    """The agents and Box spaces of ``env`` as JSON, for the worker's stand-in env
    (``sandbox_worker._SpacesEnv``); None where a space is not a Box."""
    if hasattr(env, "possible_agents"):
        agents = list(env.possible_agents)
        obs = [_describe_box(env.observation_space(a)) for a in agents]
        act = [_describe_box(env.action_space(a)) for a in agents]
    else:
        agents = None
        obs, act = [_describe_box(env.observation_space)], [_describe_box(env.action_space)]
    if any(box is None for box in obs + act):
        return None
    return {"name": env_id, "agents": agents, "obs": obs, "act": act}


def die_with_parent(parent: int | None = None) -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux ``PR_SET_PDEATHSIG``;
    elsewhere nothing); exits at once if the parent ``parent`` is already gone."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)
    if parent is not None and os.getppid() != parent:
        os._exit(1)


def pool_process(parent: int) -> None:
    """Initializer of the runner's pool processes: die with the runner (``die_with_parent``)
    and close their sandbox workers when they exit."""

    die_with_parent(parent)
    Finalize(None, close_workers, exitpriority=100)


def _limit_child(limits: Limits, process_mode: bool):
    cpu_hard = limits.cpu_s * (EPISODES_PER_WORKER + 1) + 5
    mem = limits.memory_mb << 20

    def apply():
        resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
        resource.setrlimit(resource.RLIMIT_CPU, (limits.cpu_s, cpu_hard))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
        if process_mode:
            resource.setrlimit(resource.RLIMIT_FSIZE, (SCRATCH_MB << 20, SCRATCH_MB << 20))
        die_with_parent()

    return apply


NUMERICS_VARIABLES = ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE")


def _child_environment(home: str) -> dict:
    env = {"PATH": os.defpath, "HOME": home, "TMPDIR": home, "LANG": "C.UTF-8"}
    env.update((k, v) for k, v in os.environ.items() if k.startswith(("MARL_SAMPLING_", "NUMBA_")))
    # the numerics the caller computes in (marl_sampling._numerics), so the child's episodes
    # are the caller's
    env.update((k, os.environ[k]) for k in NUMERICS_VARIABLES if k in os.environ)
    for key in ("OMP", "OPENBLAS", "MKL"):
        env[f"{key}_NUM_THREADS"] = "1"
    # numba keys its cached parallel kernels on the thread count: the caller's, so that the
    # worker loads them from the cache (with one thread it would compile them, for seconds)
    numba = sys.modules.get("numba")
    if numba is not None and "NUMBA_NUM_THREADS" not in env:
        env["NUMBA_NUM_THREADS"] = str(numba.config.NUMBA_NUM_THREADS)
    env["MALLOC_ARENA_MAX"] = "2"
    env["MARL_SAMPLING_QUIET"] = "1"
    return env


def _numba_cache_parent() -> str | None:
    try:
        folder = numba.config.CACHE_DIR
    except (ImportError, AttributeError):
        return None
    return str(pathlib.Path(folder).parent) if folder else None


def _bwrap_command(read_only: list[str]) -> list[str]:
    """bwrap's options: the namespaces, the system's libraries, ``read_only`` folders, /tmp."""
    args = [bwrap(), *_NAMESPACES, "--proc", "/proc", "--dev", "/dev"]
    for top in ("/usr", "/bin", "/sbin", "/lib", "/lib32", "/lib64", "/libx32"):
        if os.path.islink(top):
            args += ["--symlink", os.readlink(top), top]
        elif os.path.isdir(top):
            args += ["--ro-bind", top, top]
    args += ["--size", str(SCRATCH_MB << 20), "--tmpfs", "/tmp"]
    for path in sorted(set(read_only), key=len):
        if os.path.isdir(path) and not path.startswith("/usr/"):
            args += ["--ro-bind", path, path]
    return [*args, "--chdir", "/tmp", "--setenv", "HOME", "/tmp", "--setenv", "TMPDIR", "/tmp"]


def _proc_children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(p) for p in f.read().split()]
    except OSError:
        return []


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class SandboxedPolicy:
    """A policy SPEC run in a limited worker process; see the module docstring."""

    def __init__(
        self, spec: str, env_id: str, config: dict, limits: Limits, allow_code=False, env=None
    ):
        self.spec, self.limits, self.owner = spec, limits, os.getpid()
        self.episodes, self.broken, self._python = 0, False, None
        mode = isolation_mode(limits)
        read_only = [str(ROOT), sys.prefix, sys.base_prefix]
        read_only.append(os.path.dirname(os.path.realpath(sys.executable)))
        extra = []
        if allow_code:  # the caller's modules, after the checkout and the installed packages
            paths = [os.getcwd(), *os.environ.get("PYTHONPATH", "").split(os.pathsep)]
            extra = [os.path.abspath(p) for p in paths if p]
            read_only += extra
        directory = policy_dir_of(spec)
        if directory is not None:  # the worker's working directory is not the caller's
            real = os.path.realpath(directory)
            spec = f"{spec[: len(spec) - len(directory)]}{real}"
            read_only.append(real)
        numba_cache = _numba_cache_parent()
        self.scratch = None
        if mode == "process":
            self.scratch = tempfile.mkdtemp(prefix="marl-sandbox-")
            child_env = _child_environment(self.scratch)
            prefix = []
        else:
            child_env = _child_environment("/tmp")
            prefix = _bwrap_command(read_only + ([numba_cache] if numba_cache else []))
        if numba_cache:
            child_env["NUMBA_CACHE_DIR"] = numba_cache
        self.mode = mode
        boot = BOOT_ENV if directory is None else BOOT_SPACES
        # every process of this worker inherits the mark; close() kills those that left its
        # process group (a new session) in the process sandbox
        self.mark = f"{MARK_VARIABLE}={uuid.uuid4().hex}"
        child_env[MARK_VARIABLE] = self.mark.partition("=")[2]
        self.proc = subprocess.Popen(
            [*prefix, sys.executable, "-I", "-c", boot, str(ROOT), *extra],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            preexec_fn=_limit_child(limits, mode == "process"),
            env=child_env,
            cwd=self.scratch or "/",
            start_new_session=True,
        )
        os.set_blocking(self.proc.stdin.fileno(), False)
        self._buf = b""
        try:  # while the worker starts: the env's spaces (the caller's env, or one built here)
            own = env is None
            if own:
                env = marl_sampling.make(env_id, **config)
            self.multi = hasattr(env, "possible_agents")
            if self.multi:
                self.act_space = {a: env.action_space(a) for a in env.possible_agents}
            else:
                self.act_space = env.action_space
            spaces = None
            if directory is not None:  # the worker builds the policy on the spaces alone
                spaces = _describe_spaces(env, env_id_of(env))
            if own:
                env.close()
        except BaseException:
            self.close()
            raise
        hello = {"spec": spec, "env": env_id, "config": config, "allow_code": bool(allow_code)}
        hello["spaces"] = spaces
        self._started = None  # the worker's first answer, awaited at the first use
        self._startup_deadline = time.monotonic() + limits.startup_s
        self._send(hello, self._startup_deadline, limits.startup_s, "building the policy")

    def _await_start(self) -> dict:
        """The worker's answer to the hello (its policy built): waited for at the first call,
        so that the worker's start overlaps the caller's own work (the env's first reset)."""
        if self._started is None:
            self._started = self._receive(self._startup_deadline, self.limits.startup_s,
                                          "building the policy")  # fmt: skip
        return self._started

    @property
    def privileged(self) -> bool:
        return bool(self._await_start().get("privileged", False))

    def usable(self, episodes: int = 1) -> bool:
        """Whether this worker can play ``episodes`` more (alive, no failure, episodes left)."""
        alive = self.proc.poll() is None and not self.broken
        return alive and self.episodes + episodes <= EPISODES_PER_WORKER

    def _fail(self, category: str, detail: str):
        self.close()
        raise SandboxError(category, detail)

    def _call(self, message: dict, timeout: float, what: str) -> dict:
        self._await_start()
        deadline = time.monotonic() + timeout
        self._send(message, deadline, timeout, what)
        return self._receive(deadline, timeout, what)

    def _send(self, message: dict, deadline: float, timeout: float, what: str) -> None:
        """Write ``message`` as one JSON line by ``deadline`` (``timeout`` s from the start)."""
        if self.proc.poll() is not None:
            self._fail(*self._exit_reason(f"before {what}"))
        data = memoryview(json.dumps(message, allow_nan=False).encode() + b"\n")
        out = self.proc.stdin.fileno()  # non-blocking: a child that stops reading cannot stall us
        while data:
            left = deadline - time.monotonic()
            if left <= 0:
                self._fail("timeout", f"policy took more than {timeout:g} s {what}")
            if not select.select([], [out], [], left)[1]:
                continue
            try:
                data = data[os.write(out, data) :]
            except BlockingIOError:
                continue
            except OSError:
                self._fail(*self._exit_reason(what))

    def _receive(self, deadline: float, timeout: float, what: str) -> dict:
        """The worker's next answer, read by ``deadline``, checked (``SandboxError`` if not ok)."""
        fd = self.proc.stdout.fileno()
        while b"\n" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                self._fail("timeout", f"policy took more than {timeout:g} s {what}")
            ready, _, _ = select.select([fd], [], [], left)
            if not ready:
                continue
            chunk = os.read(fd, 1 << 16)
            if not chunk:
                self._fail(*self._exit_reason(what))
            self._buf += chunk
            if len(self._buf) > MAX_MESSAGE_BYTES:
                self._fail("crash", f"policy sent more than {MAX_MESSAGE_BYTES} bytes {what}")
        line, _, self._buf = self._buf.partition(b"\n")
        try:
            answer = json.loads(line, parse_constant=lambda c: float(c))
        except (ValueError, RecursionError):
            self._fail("crash", f"policy process sent a malformed answer {what}")
        if not isinstance(answer, dict) or answer.get("ok") is not True:
            error = answer.get("error") if isinstance(answer, dict) else None
            kind = answer.get("type") if isinstance(answer, dict) else None
            category = "memory" if kind == "MemoryError" else "crash"
            self._fail(category, f"policy failed {what}: {error or 'malformed answer'}")
        return answer

    def _exit_reason(self, what: str) -> tuple[str, str]:
        try:
            code = self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            return "crash", f"policy process stopped answering {what}"
        if self.mode == "bwrap" and code > 128:  # bwrap exits 128 + the signal's number
            code = 128 - code
        if code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = str(-code)
            category = "cpu time" if name == "SIGXCPU" else "crash"
            return category, f"policy process died {what} (signal {name})"
        return "crash", f"policy process exited {what} (exit code {code})"

    def _python_pid(self) -> int | None:
        """The host pid of the worker's interpreter (inside bwrap: below its two processes)."""
        if self._python is None:
            pid = self.proc.pid
            for _ in range(3 if self.mode == "bwrap" else 0):
                children = _proc_children(pid)
                if not children:
                    return None
                pid = children[0]
                try:
                    with open(f"/proc/{pid}/comm") as f:
                        if f.read().strip() != "bwrap":
                            break
                except OSError:
                    return None
            self._python = pid
        return self._python

    def _start_episode_cpu_budget(self, episodes: int):
        pid = self._python_pid()
        if pid is None:
            return
        try:
            soft, hard = resource.prlimit(pid, resource.RLIMIT_CPU)
            used = math.ceil(_cpu_seconds(pid))
            budget = used + self.limits.cpu_s * episodes
            resource.prlimit(pid, resource.RLIMIT_CPU, (min(budget, hard), hard))
        except (OSError, ValueError):
            pass  # the worker is gone: the next call says how

    def reset(self, seed=None):
        self.reset_lanes([seed])

    def act(self, observations):
        return self.act_lanes({0: observations})[0]

    def reset_lanes(self, seeds: list) -> None:
        """Start ``len(seeds)`` episodes at once, each with a freshly built policy: lane ``i``
        plays ``seeds[i]`` (``cpu_s`` per episode, ``act_s`` per policy's answer)."""
        self._await_start()
        self._start_episode_cpu_budget(len(seeds))
        self.episodes += len(seeds)
        self.lanes = len(seeds)
        message = {"op": "reset", "seeds": list(seeds)}
        self._call(message, self.limits.act_s * len(seeds), "in reset")

    def act_lanes(self, observations: dict) -> dict:
        """``{lane: action}`` for ``{lane: observations}`` (the lanes still playing), in one
        round trip; every action checked (``SandboxError`` "bad action")."""
        lanes = sorted(observations)
        message = {"op": "act", "obs": [[i, _encode_obs(observations[i])] for i in lanes]}
        answer = self._call(message, self.limits.act_s * len(lanes), "in act")
        try:
            actions = answer.get("actions")
            if not isinstance(actions, list) or len(actions) != len(lanes):
                got = len(actions) if isinstance(actions, list) else type(actions).__name__
                raise SandboxError("bad action", f"needs {len(lanes)} lanes' actions, got {got}")
            return {i: self._check_action(a, observations[i]) for i, a in zip(lanes, actions)}
        except SandboxError:
            self.close()
            raise

    def _check_action(self, action, observations):
        if not self.multi:
            return _as_action(action, self.act_space, "action")
        if not isinstance(action, dict) or set(action) != set(observations):
            got = sorted(map(str, action)) if isinstance(action, dict) else type(action).__name__
            raise SandboxError(
                "bad action", f"needs one for each of {sorted(observations)}, got {got}"
            )
        return {a: _as_action(v, self.act_space[a], f"action of {a}") for a, v in action.items()}

    def close(self):
        """Kill the worker and every process it started (its process group; inside bwrap its
        PID namespace goes with it), and remove its scratch folder."""
        self.broken = True
        if os.getpid() != self.owner:
            return  # a forked copy: the worker is its parent's
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        self.proc.wait()
        if self.mode == "process":
            _kill_marked(self.mark)
        for stream in (self.proc.stdin, self.proc.stdout):
            try:
                stream.close()
            except OSError:
                pass
        if self.scratch:
            shutil.rmtree(self.scratch, ignore_errors=True)


def _marked_processes(mark: str) -> list[int]:
    """Pids of the processes whose environment holds ``mark`` (``NAME=value``)."""
    needle = mark.encode() + b"\0"
    found = []
    for entry in os.scandir("/proc"):
        if entry.name.isdigit():
            try:
                with open(f"/proc/{entry.name}/environ", "rb") as f:
                    if needle in f.read():
                        found.append(int(entry.name))
            except OSError:  # gone, or not ours
                continue
    return found


def _kill_marked(mark: str, rounds: int = 100) -> None:
    """SIGKILL every process that holds ``mark`` until none is left (a process forking while
    it is killed leaves children: another round), at most ``rounds`` rounds."""
    if not os.path.isdir("/proc"):
        return
    for _ in range(rounds):
        pids = _marked_processes(mark)
        if not pids:
            return
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        time.sleep(0.01)


_WORKERS: dict = {}


def sandboxed_policy(spec, env_id, config, limits, allow_code=False, env=None, episodes=1):
    """This process's worker (a ``SandboxedPolicy``) for (spec, env, config, limits), started if
    there is none that can play ``episodes`` more (see the module docstring); ``env``: the
    caller's env of (env_id, config), whose spaces a new worker takes (else it builds one)."""
    if not 1 <= episodes <= EPISODES_PER_WORKER:
        raise ValueError(f"episodes must be 1 to {EPISODES_PER_WORKER}, got {episodes}")
    key = (os.getpid(), spec, env_id, json.dumps(config, sort_keys=True), limits, bool(allow_code))
    worker = _WORKERS.pop(key, None)
    if worker is not None and not worker.usable(episodes):
        worker.close()
        worker = None
    if worker is None:
        worker = SandboxedPolicy(spec, env_id, config, limits, allow_code, env)
    _WORKERS[key] = worker
    return worker


def close_workers() -> None:
    """Close the workers this process started (a forked copy's inherited ones are left)."""
    for key in [k for k in _WORKERS if k[0] == os.getpid()]:
        _WORKERS.pop(key).close()


atexit.register(close_workers)


def _as_action(value, space, what):
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SandboxError("bad action", f"{what} is not an array of numbers") from None
    if a.shape != space.shape:
        raise SandboxError("bad action", f"{what} has shape {a.shape}, the env needs {space.shape}")
    if not np.all(np.isfinite(a)):
        raise SandboxError("bad action", f"{what} holds NaN or inf")
    return a.astype(space.dtype)


def serve_with_env() -> None:
    """The worker of a baseline or ``module:callable`` policy: ``sandbox_worker.serve`` with the
    env built in the worker (``marl_sampling.make``) and ``make_policy``."""
    serve(marl_sampling.make, make_policy)
