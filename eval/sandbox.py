"""Evaluate a policy in a separate worker process with limits (``eval.run --sandbox``).

``SandboxedPolicy(spec, env_id, config, limits)`` has the ``Policy`` interface (``reset``,
``act``, ``privileged``) but builds and runs the policy in a child process
(``python -m eval.sandbox``) started with

* ``RLIMIT_AS`` = ``limits.memory_mb`` (address space, MiB) and ``RLIMIT_CPU`` =
  ``limits.cpu_s`` (CPU seconds; the kernel kills the child past it), one BLAS / OpenMP thread;
* ``limits.startup_s`` to build the policy (imports included) and ``limits.act_s`` for each
  ``reset`` or ``act`` answer, measured by the parent, which kills the child past it.

Parent and child speak one JSON object per line (strict JSON, no pickling in either direction:
unpickling what a child sends would let it run code in the runner); the child's own stdout is
sent to its stderr (discarded) so that prints cannot break the protocol; an answer longer than
``MAX_MESSAGE_BYTES`` is refused. Observations travel as JSON numbers, which hold float32 values
exactly, so a sandboxed episode equals the same policy's episode in the runner's process, bit
for bit. The parent checks every action (the agents asked for, the action space's shape, finite
values) before the env sees it.

A crash, a limit, a timeout or a bad action raises ``SandboxError`` with the reason; the runner
records the episode as failed with that reason (``eval.run``) and goes on.

The sandbox bounds resources and keeps a policy's failures out of the runner; it is not an
isolation boundary against malicious code (the child can read files and use the network as the
user can): run untrusted ``module:callable`` code only inside a container or a VM.
"""

from __future__ import annotations

import json
import os
import pathlib
import select
import subprocess
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np

MAX_MESSAGE_BYTES = 16 << 20
ROOT = pathlib.Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Limits:
    memory_mb: int = 4096
    cpu_s: int = 900
    startup_s: float = 180.0
    act_s: float = 10.0

    def __post_init__(self):
        for name, value in asdict(self).items():
            if not value > 0:
                raise ValueError(f"sandbox limit {name} must be positive, got {value}")


class SandboxError(RuntimeError):
    """The sandboxed policy crashed, hit a limit, timed out or gave a bad action."""


def _encode_obs(obs):
    if isinstance(obs, dict):
        return {k: np.asarray(v).tolist() for k, v in obs.items()}
    return np.asarray(obs).tolist()


def _limit_child(limits: Limits):
    def apply():
        import resource

        mem = limits.memory_mb << 20
        resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
        resource.setrlimit(resource.RLIMIT_CPU, (limits.cpu_s, limits.cpu_s + 5))

    return apply


class SandboxedPolicy:
    """A policy SPEC run in a limited child process; see the module docstring."""

    def __init__(self, spec: str, env_id: str, config: dict, limits: Limits, allow_code=False):
        import marl_sampling

        self.spec, self.limits = spec, limits
        env = marl_sampling.make(env_id, **config)
        self.multi = hasattr(env, "possible_agents")
        if self.multi:
            self.act_space = {a: env.action_space(a) for a in env.possible_agents}
        else:
            self.act_space = env.action_space
        env.close()
        child_env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
        child_env.update(MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1", MALLOC_ARENA_MAX="2")
        path = [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
        child_env["PYTHONPATH"] = os.pathsep.join(path)  # this checkout's eval, in any cwd
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "eval.sandbox"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            preexec_fn=_limit_child(limits),
            env=child_env,
            cwd=os.getcwd(),
        )
        os.set_blocking(self.proc.stdin.fileno(), False)
        self._buf = b""
        hello = {"spec": spec, "env": env_id, "config": config, "allow_code": bool(allow_code)}
        answer = self._call(hello, limits.startup_s, "building the policy")
        self.privileged = bool(answer.get("privileged", False))

    def _call(self, message: dict, timeout: float, what: str) -> dict:
        if self.proc.poll() is not None:
            raise SandboxError(f"policy process exited ({self._exit_reason()}) before {what}")
        deadline = time.monotonic() + timeout
        data = memoryview(json.dumps(message, allow_nan=False).encode() + b"\n")
        out = self.proc.stdin.fileno()  # non-blocking: a child that stops reading cannot stall us
        while data:
            left = deadline - time.monotonic()
            if left <= 0:
                self.close()
                raise SandboxError(f"policy took more than {timeout:g} s {what}")
            if not select.select([], [out], [], left)[1]:
                continue
            try:
                data = data[os.write(out, data) :]
            except BlockingIOError:
                continue
            except OSError:
                raise SandboxError(f"policy process died ({self._exit_reason()}) {what}") from None
        fd = self.proc.stdout.fileno()
        while b"\n" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                self.close()
                raise SandboxError(f"policy took more than {timeout:g} s {what}")
            ready, _, _ = select.select([fd], [], [], left)
            if not ready:
                continue
            chunk = os.read(fd, 1 << 16)
            if not chunk:
                raise SandboxError(f"policy process died ({self._exit_reason()}) {what}")
            self._buf += chunk
            if len(self._buf) > MAX_MESSAGE_BYTES:
                self.close()
                raise SandboxError(f"policy sent more than {MAX_MESSAGE_BYTES} bytes {what}")
        line, _, self._buf = self._buf.partition(b"\n")
        try:
            answer = json.loads(line, parse_constant=lambda c: float(c))
        except (ValueError, RecursionError):
            raise SandboxError(f"policy process sent a malformed answer {what}") from None
        if not isinstance(answer, dict) or not answer.get("ok"):
            error = answer.get("error") if isinstance(answer, dict) else None
            raise SandboxError(f"policy failed {what}: {error or 'malformed answer'}")
        return answer

    def _exit_reason(self) -> str:
        try:
            code = self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            return "still running"
        if code < 0:
            import signal

            name = signal.Signals(-code).name
            hint = {"SIGXCPU": ": CPU time limit", "SIGKILL": ": killed"}.get(name, "")
            return f"signal {name}{hint}"
        return f"exit code {code}; a memory limit shows as a MemoryError or a crash"

    def reset(self, seed=None):
        self._call({"op": "reset", "seed": seed}, self.limits.act_s, "in reset")

    def act(self, observations):
        answer = self._call(
            {"op": "act", "obs": _encode_obs(observations)}, self.limits.act_s, "in act"
        )
        return self._check_action(answer.get("action"), observations)

    def _check_action(self, action, observations):
        if not self.multi:
            return _as_action(action, self.act_space, "action")
        if not isinstance(action, dict) or set(action) != set(observations):
            got = sorted(action) if isinstance(action, dict) else type(action).__name__
            raise SandboxError(f"bad action: needs one for each of {sorted(observations)}, {got}")
        return {a: _as_action(v, self.act_space[a], f"action of {a}") for a, v in action.items()}

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        for stream in (self.proc.stdin, self.proc.stdout):
            try:
                stream.close()
            except OSError:
                pass


def _as_action(value, space, what):
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SandboxError(f"bad action: {what} is not an array of numbers") from None
    if a.shape != space.shape:
        raise SandboxError(f"bad action: {what} has shape {a.shape}, the env needs {space.shape}")
    if not np.all(np.isfinite(a)):
        raise SandboxError(f"bad action: {what} holds NaN or inf")
    return a.astype(space.dtype)


def _worker() -> None:
    """The child: build the policy, then answer reset / act requests until stdin closes."""
    out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # the policy's prints go to stderr, not into the protocol
    sys.stdout = sys.stderr

    def send(message):
        out.write(json.dumps(message) + "\n")
        out.flush()

    try:
        import marl_sampling
        from eval.policies import make_policy

        hello = json.loads(sys.stdin.readline())
        env = marl_sampling.make(hello["env"], **hello["config"])
        policy = make_policy(hello["spec"], env, allow_code=hello["allow_code"])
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
        send({"ok": False, "error": f"{type(err).__name__}: {err}"[:2000]})


if __name__ == "__main__":
    _worker()
