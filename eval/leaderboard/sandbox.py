"""Evaluate a policy in a separate worker process with limits (``eval.leaderboard.run --sandbox``).

``sandboxed_policy(spec, env_id, config, limits)`` returns a ``SandboxedPolicy``: it has the
``Policy`` interface (``reset``, ``act``, ``privileged``) but builds and runs the policy in a
worker process, one per runner process and (spec, scenario, limits), reused from episode to
episode (each ``reset`` rebuilds the policy inside the worker, so an episode sees the same fresh
policy as an unsandboxed one; the worker's start, about 2 s of imports, is paid once, not per
episode) and retired after ``EPISODES_PER_WORKER`` episodes, a failure, or the run's end.

The worker is the interpreter in isolated mode (``python -I``: neither the working directory
nor ``PYTHON*`` variables reach its import path, so a ``json.py`` or an ``eval/`` beside the
caller is never imported) with this checkout first on its path, a minimal environment (no
variable of the caller's but the ``MARL_SAMPLING_*`` and ``NUMBA_*`` ones and the numerics
mode's ``NUMERICS_VARIABLES``), a scratch folder as
its working directory, and these limits (``Limits``):

* ``RLIMIT_AS`` = ``memory_mb`` (address space, MiB), one BLAS / OpenMP thread, and
  ``RLIMIT_CPU`` = ``cpu_s`` CPU seconds per episode (the runner raises the soft limit by
  ``cpu_s`` at each episode's start; the kernel stops the worker past it);
* ``startup_s`` to build the policy (imports included) and ``act_s`` for each ``reset`` or
  ``act`` answer, measured by the runner, which kills the worker past it.

Isolation (``Limits.isolation``): where Debian's ``bubblewrap`` (``bwrap``) can make its
namespaces, the worker runs inside it (``"auto"``, the default; ``"bwrap"`` refuses to run
without it, the CLI's ``--require-isolation``): no network (its own network namespace), its own
PID namespace (every process the policy starts dies with the sandbox, ``--die-with-parent``),
no capabilities, a read-only view of the system libraries, the interpreter, this checkout and
the submission, and one writable scratch folder (``/tmp``, a tmpfs of ``SCRATCH_MB``); nothing
else of the machine's files is visible. Without it (``"process"``, or ``"auto"`` where bwrap is
missing, which prints ``NOT_A_BOUNDARY`` once) the worker is a plain process in its own process
group (killed as a group, and with the runner: ``PR_SET_PDEATHSIG``): limits, not a boundary;
it can read the user's files and use the network.

Runner and worker speak one JSON object per line (strict JSON, no pickling in either direction:
unpickling what a worker sends would let it run code in the runner); the worker's own stdout is
sent to its stderr (discarded) so that prints cannot break the protocol; an answer longer than
``MAX_MESSAGE_BYTES`` is refused. Observations travel as JSON numbers, which hold float32 values
exactly, so a sandboxed episode equals the same policy's episode in the runner's process, bit
for bit. The runner checks every action (the agents asked for, the action space's shape, finite
values) before the env sees it.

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
from dataclasses import dataclass
from multiprocessing.util import Finalize

import numba
import numpy as np

import marl_sampling
from eval.leaderboard.policies import make_policy, policy_dir_of

MAX_MESSAGE_BYTES = 16 << 20
ROOT = pathlib.Path(__file__).resolve().parents[2]  # the folder holding the eval package
#: what a failed sandboxed episode records (``failure``), never the policy's own words
CATEGORIES = ("timeout", "crash", "bad action", "memory", "cpu time")
ISOLATION = ("auto", "bwrap", "process")
MAX_MEMORY_MB = 1 << 20  # 1 TiB
MAX_CPU_S = 7 * 86400
MAX_WAIT_S = 86400.0
SCRATCH_MB = 64
EPISODES_PER_WORKER = 64
NOT_A_BOUNDARY = (
    "warning: bubblewrap (bwrap) is not usable here: the policy runs in a process sandbox, which "
    "limits memory, CPU and time but is NOT a security boundary (the policy can read your files "
    "and use the network); install Debian's bubblewrap, or pass --require-isolation to refuse "
    "to run without it"
)
_BOOT = (
    "import sys; sys.path.insert(0, sys.argv[1]); sys.path += sys.argv[2:]; "
    "from eval.leaderboard.sandbox import _worker; _worker()"
)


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
        return {k: np.asarray(v).tolist() for k, v in obs.items()}
    return np.asarray(obs).tolist()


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
    for key in ("OMP", "OPENBLAS", "MKL", "NUMBA"):
        env[f"{key}_NUM_THREADS"] = "1"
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

    def __init__(self, spec: str, env_id: str, config: dict, limits: Limits, allow_code=False):
        self.spec, self.limits, self.owner = spec, limits, os.getpid()
        self.episodes, self.broken, self._python = 0, False, None
        mode = isolation_mode(limits)
        env = marl_sampling.make(env_id, **config)
        self.multi = hasattr(env, "possible_agents")
        if self.multi:
            self.act_space = {a: env.action_space(a) for a in env.possible_agents}
        else:
            self.act_space = env.action_space
        env.close()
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
        self.proc = subprocess.Popen(
            [*prefix, sys.executable, "-I", "-c", _BOOT, str(ROOT), *extra],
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
        hello = {"spec": spec, "env": env_id, "config": config, "allow_code": bool(allow_code)}
        answer = self._call(hello, limits.startup_s, "building the policy")
        self.privileged = bool(answer.get("privileged", False))

    def usable(self) -> bool:
        """Whether this worker can play another episode (alive, no failure, episodes left)."""
        alive = self.proc.poll() is None and not self.broken
        return alive and self.episodes < EPISODES_PER_WORKER

    def _fail(self, category: str, detail: str):
        self.close()
        raise SandboxError(category, detail)

    def _call(self, message: dict, timeout: float, what: str) -> dict:
        if self.proc.poll() is not None:
            self._fail(*self._exit_reason(f"before {what}"))
        deadline = time.monotonic() + timeout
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

    def _start_episode_cpu_budget(self):
        pid = self._python_pid()
        if pid is None:
            return
        try:
            soft, hard = resource.prlimit(pid, resource.RLIMIT_CPU)
            used = math.ceil(_cpu_seconds(pid))
            resource.prlimit(pid, resource.RLIMIT_CPU, (min(used + self.limits.cpu_s, hard), hard))
        except (OSError, ValueError):
            pass  # the worker is gone: the next call says how

    def reset(self, seed=None):
        self._start_episode_cpu_budget()
        self.episodes += 1
        self._call({"op": "reset", "seed": seed}, self.limits.act_s, "in reset")

    def act(self, observations):
        answer = self._call(
            {"op": "act", "obs": _encode_obs(observations)}, self.limits.act_s, "in act"
        )
        try:
            return self._check_action(answer.get("action"), observations)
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
        for stream in (self.proc.stdin, self.proc.stdout):
            try:
                stream.close()
            except OSError:
                pass
        if self.scratch:
            shutil.rmtree(self.scratch, ignore_errors=True)


_WORKERS: dict = {}


def sandboxed_policy(spec, env_id, config, limits, allow_code=False) -> SandboxedPolicy:
    """This process's worker for (spec, env, config, limits), started if there is none that can
    play another episode (see the module docstring)."""
    key = (os.getpid(), spec, env_id, json.dumps(config, sort_keys=True), limits, bool(allow_code))
    worker = _WORKERS.pop(key, None)
    if worker is not None and not worker.usable():
        worker.close()
        worker = None
    if worker is None:
        worker = SandboxedPolicy(spec, env_id, config, limits, allow_code)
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


def _worker() -> None:
    """The worker: build the policy, then answer reset / act requests until stdin closes (each
    reset after the first builds the policy afresh)."""
    out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # the policy's prints go to stderr, not into the protocol
    sys.stdout = sys.stderr

    def send(message):
        out.write(json.dumps(message) + "\n")
        out.flush()

    try:
        hello = json.loads(sys.stdin.readline())
        env = marl_sampling.make(hello["env"], **hello["config"])

        def build():
            return make_policy(hello["spec"], env, allow_code=hello["allow_code"])

        policy, fresh = build(), True
        multi = hasattr(env, "possible_agents")
        spaces = (
            {a: env.observation_space(a) for a in env.possible_agents}
            if multi
            else env.observation_space
        )
        send({"ok": True, "privileged": bool(getattr(policy, "privileged", False))})
        for line in sys.stdin:
            msg = json.loads(line)
            if msg["op"] == "reset":
                if not fresh:
                    policy = build()
                fresh = False
                policy.reset(msg["seed"])
                send({"ok": True})
                continue
            if multi:
                obs = {a: np.asarray(v, spaces[a].dtype) for a, v in msg["obs"].items()}
                action = {a: np.asarray(v).tolist() for a, v in policy.act(obs).items()}
            else:
                action = np.asarray(policy.act(np.asarray(msg["obs"], spaces.dtype))).tolist()
            send({"ok": True, "action": action})
    except BaseException as err:  # noqa: BLE001 - every failure goes back as a reason
        send(
            {
                "ok": False,
                "type": type(err).__name__,
                "error": f"{type(err).__name__}: {err}"[:2000],
            }
        )


if __name__ == "__main__":
    _worker()
