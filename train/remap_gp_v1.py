"""Start a ``gp_coverage_v1`` actor from a ``gp_coverage_v0`` policy directory.

v1's observation differs from v0's in one part (``marl_sampling/envs/gp_coverage.py``,
"Versions"): v0's ``teammates`` holds every teammate's (dx, dy) in agent order (2 (N - 1)
columns), v1's the K nearest, nearest first, then K masks (3 K columns). The first layer's
columns of every other part (crop, position, local, time) are copied one to one, by the layouts'
names (``env.observation_layout``). A teammate slot of v1 holds whichever teammate is k-th
nearest, which in v0's agent order is any of them: each slot's (dx, dy) columns are the mean of
v0's N - 1 teammates' (dx, dy) columns (the expected weight over who is nearest); the mask
columns are 0 (the v0 policy never saw them). The other layers are copied unchanged. The
result is a starting point for ``python -m train.benchmarl --init-policy`` (docs/training-gp.md),
not a shipped policy.

    python -m train.remap_gp_v1 policies/gp_mappo runs/gp/v1_init_mappo
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

import marl_sampling
from eval.leaderboard.policies import read_manifest
from train.common import write_policy_dir

V0, V1 = "gp_coverage_v0", "gp_coverage_v1"


def remap_first_layer(w0: np.ndarray, lay0: dict, lay1: dict) -> np.ndarray:
    """The first layer's weights (hidden, D1) for v1's layout ``lay1`` from v0's (hidden, D0)
    under ``lay0``; ``ValueError`` if a part other than ``teammates`` changed size."""
    d1 = max(s.stop for s in lay1.values())
    if w0.shape[1] != max(s.stop for s in lay0.values()):
        raise ValueError(f"first layer has {w0.shape[1]} inputs, v0's layout {lay0}")
    w1 = np.zeros((w0.shape[0], d1), dtype=w0.dtype)
    for name, s1 in lay1.items():
        s0 = lay0[name]
        if name == "teammates":
            t0 = w0[:, s0]
            if t0.shape[1] % 2:
                raise ValueError("v0's teammates part must be (dx, dy) pairs")
            pair = t0.reshape(w0.shape[0], -1, 2).mean(axis=1) if t0.shape[1] else 0.0
            k = (s1.stop - s1.start) // 3
            for j in range(k):
                w1[:, s1.start + 2 * j : s1.start + 2 * j + 2] = pair  # masks stay 0
        elif s1.stop - s1.start != s0.stop - s0.start:
            raise ValueError(f"part {name!r}: {s0} in v0, {s1} in v1")
        else:
            w1[:, s1] = w0[:, s0]
    return w1


def remap(src, out, config: dict | None = None) -> dict:
    """Write the v1 policy directory ``out`` from the v0 one ``src`` (see the module
    docstring); the layouts are those of the v0 manifest's training config (or ``config``)."""
    from safetensors.numpy import load_file

    src = pathlib.Path(src)
    manifest = read_manifest(src)
    if manifest.env_id != V0:
        raise ValueError(f"{src} was trained on {manifest.env_id!r}, not {V0!r}")
    config = dict(manifest.config if config is None else config)
    envs = [marl_sampling.make(e, **config) for e in (V0, V1)]
    lay0, lay1 = (e.observation_layout for e in envs)
    for e in envs:
        e.close()
    arrays = dict(load_file(str(src / manifest.weights)))
    arrays["pi.0.weight"] = remap_first_layer(arrays["pi.0.weight"], lay0, lay1)
    arch = manifest.architecture
    write_policy_dir(
        out,
        arrays,
        V1,
        arch.hidden,
        extra={"config": config, "remapped_from": str(src), "algo": manifest.algo},
        activation=arch.activation,
        output=arch.output,
    )
    return {"src": str(src), "out": str(out), "v0": str(lay0), "v1": str(lay1)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("src", help="a gp_coverage_v0 policy directory")
    p.add_argument("out", help="the gp_coverage_v1 policy directory to write")
    args = p.parse_args(argv)
    print(json.dumps(remap(args.src, args.out), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
