"""The sandbox's worker process: build the policy, then answer the runner's reset / act requests
(``eval.leaderboard.sandbox`` starts it and says how it is confined).

``serve()`` is what a policy directory's worker runs: it builds the policy on a stand-in env that
holds only the agents and the Box spaces the runner sends (``_SpacesEnv``), through
``eval.leaderboard.policy_dir``. This module and what it imports (numpy, pydantic,
safetensors) load in a fraction of a second; neither ``marl_sampling`` (its envs, numba) nor
``baselines`` nor gymnasium is imported, so the worker's start, paid once per worker, stays
short.
A baseline or ``module:callable`` policy needs the env itself: its worker runs
``eval.leaderboard.sandbox.serve_with_env``, which calls ``serve`` with ``marl_sampling.make``
and ``eval.leaderboard.policies.make_policy``.

The protocol is one JSON object per line each way (no pickling); arrays travel as
``[dtype, shape, base64 of the bytes]`` (``encode_array`` / ``decode_array``), exact, so a
sandboxed episode equals the same policy's episode in the runner's process, bit for bit.
"""

from __future__ import annotations

import base64
import json
import os
import sys

import numpy as np

from eval.leaderboard.policy_dir import policy_dir_of, policy_from_dir


def encode_array(value) -> list:
    """``[dtype, shape, base64 of the bytes]`` of an array: exact, and some 20x faster to
    write and read than a list of JSON numbers (``decode_array`` is its inverse)."""
    a = np.ascontiguousarray(value)
    return [a.dtype.str, list(a.shape), base64.b64encode(a.tobytes()).decode("ascii")]


def decode_array(encoded) -> np.ndarray:
    dtype, shape, data = encoded
    return np.frombuffer(base64.b64decode(data), dtype=np.dtype(dtype)).reshape(shape)


class _BoxSpace:
    """What a policy directory's policy and the worker read of a ``gymnasium.spaces.Box``:
    ``low``, ``high``, ``shape`` and ``dtype`` (gymnasium's import would be about a quarter of
    the worker's start)."""

    def __init__(self, low: np.ndarray, high: np.ndarray):
        self.low, self.high, self.shape, self.dtype = low, high, low.shape, low.dtype


class _SpacesEnv:
    """What a policy directory's policy reads of its env
    (``eval.leaderboard.policy_dir.policy_from_dir``): ``metadata["name"]``, the agents
    (``possible_agents`` of a ParallelEnv) and their Box spaces (``_BoxSpace``), from the runner's
    ``eval.leaderboard.sandbox._describe_spaces``. The worker builds such a policy on this rather
    than on the env itself, whose import and numba kernels take seconds to load."""

    def __init__(self, description: dict):
        def box(d):
            return _BoxSpace(decode_array(d["low"]), decode_array(d["high"]))

        self.metadata = {"name": description["name"]}
        obs, act = [box(d) for d in description["obs"]], [box(d) for d in description["act"]]
        agents = description["agents"]
        if agents is None:  # a Gymnasium env: spaces as attributes
            self.observation_space, self.action_space = obs[0], act[0]
        else:
            self.possible_agents = list(agents)
            self._spaces = {a: (o, s) for a, o, s in zip(agents, obs, act)}

    def observation_space(self, agent):
        return self._spaces[agent][0]

    def action_space(self, agent):
        return self._spaces[agent][1]

    def close(self):
        pass


def serve(make_env=None, make_policy=None) -> None:
    """The worker: build the policy, then answer reset / act requests until stdin closes (each
    reset after the first builds the policy afresh). A hello with ``spaces`` (a policy
    directory) needs neither argument; any other needs ``make_env(env_id, **config)`` and
    ``make_policy(spec, env, allow_code=...)``."""
    out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # the policy's prints go to stderr, not into the protocol
    sys.stdout = sys.stderr

    def send(message):
        out.write(json.dumps(message) + "\n")
        out.flush()

    try:
        hello = json.loads(sys.stdin.readline())
        if hello.get("spaces") is not None:  # a policy directory: its env's spaces suffice
            env = _SpacesEnv(hello["spaces"])
            path = policy_dir_of(hello["spec"])

            def build():
                return policy_from_dir(path, env, env.metadata["name"])

        elif make_env is None:
            raise ValueError(f"policy {hello['spec']!r} needs its env's spaces as Boxes")
        else:
            env = make_env(hello["env"], **hello["config"])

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
        lanes = [policy]  # the policy of each lane (one episode each) of the last reset
        for line in sys.stdin:
            msg = json.loads(line)
            if msg["op"] == "reset":
                lanes = []
                for seed in msg["seeds"]:
                    if not fresh:
                        policy = build()
                    fresh = False
                    policy.reset(seed)
                    lanes.append(policy)
                send({"ok": True})
                continue
            actions = []
            for lane, encoded in msg["obs"]:
                if multi:
                    obs = {a: decode_array(v).astype(spaces[a].dtype, copy=False)
                           for a, v in encoded.items()}  # fmt: skip
                    act = lanes[lane].act(obs)
                    actions.append({a: np.asarray(v).tolist() for a, v in act.items()})
                else:
                    obs = decode_array(encoded).astype(spaces.dtype, copy=False)
                    actions.append(np.asarray(lanes[lane].act(obs)).tolist())
            send({"ok": True, "actions": actions})
    except BaseException as err:  # noqa: BLE001 - every failure goes back as a reason
        send(
            {
                "ok": False,
                "type": type(err).__name__,
                "error": f"{type(err).__name__}: {err}"[:2000],
            }
        )


if __name__ == "__main__":
    serve()
