"""What the training scripts share: their command lines and the policy-directory format.

A policy directory is ``manifest.json`` (format, version, env id, architecture) beside
``weights.safetensors`` (arrays ``pi.i.weight`` / ``pi.i.bias``, layer ``i`` of the actor), the
format ``eval.policies`` loads without torch and without unpickling anything.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import json
import pathlib

import numpy as np


def field_docs(cls) -> dict:
    """The string literal under each field of dataclass ``cls`` (its ``--help`` text)."""
    tree = ast.parse(inspect.getsource(cls))
    docs, body = {}, tree.body[0].body
    for a, b in zip(body, body[1:]):
        if (
            isinstance(a, ast.AnnAssign)
            and isinstance(b, ast.Expr)
            and isinstance(b.value, ast.Constant)
        ):
            docs[a.target.id] = str(b.value.value)
    return docs


def dataclass_parser(cls, prog: str, description: str) -> argparse.ArgumentParser:
    """An argparse parser with one ``--flag`` per field of dataclass ``cls`` (CleanRL style):
    booleans as ``--x/--no-x``, lists as ``nargs="*"`` (of ints for ``hidden``)."""
    parser = argparse.ArgumentParser(
        prog=prog, description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    docs = field_docs(cls)
    defaults = cls()
    for f in dataclasses.fields(cls):
        default = getattr(defaults, f.name)
        flag = "--" + f.name.replace("_", "-")
        help_text = docs.get(f.name, "") + f" (default {default!r})"
        if isinstance(default, bool):
            parser.add_argument(
                flag, action=argparse.BooleanOptionalAction, default=default, help=help_text
            )
        elif isinstance(default, list):
            kind = int if f.name == "hidden" else str
            parser.add_argument(flag, nargs="*", type=kind, default=default, help=help_text)
        else:
            parser.add_argument(flag, type=type(default), default=default, help=help_text)
    return parser


def parse_args(cls, prog: str, description: str, argv=None):
    """An instance of dataclass ``cls`` from the command line ``argv``."""
    ns = dataclass_parser(cls, prog, description).parse_args(argv)
    return cls(**{f.name: getattr(ns, f.name) for f in dataclasses.fields(cls)})


def parse_overrides(items) -> dict:
    """``["key=value", ...]`` -> dict, values parsed as JSON when they can be."""
    out = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"config override {item!r} must look like key=value")
        key, value = item.split("=", 1)
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def write_policy_dir(
    path,
    arrays: dict,
    env_id: str,
    hidden,
    extra: dict | None = None,
    activation: str = "tanh",
) -> None:
    """Write ``arrays`` (``pi.i.weight`` / ``pi.i.bias``) and their manifest to ``path``."""
    from safetensors.numpy import save_file

    path = pathlib.Path(path)
    path.mkdir(parents=True, exist_ok=True)
    save_file(
        {k: np.ascontiguousarray(v, np.float32) for k, v in arrays.items()},
        str(path / "weights.safetensors"),
    )
    manifest = {
        "format": "marl_sampling-policy",
        "version": 1,
        "env_id": env_id,
        "architecture": {"type": "mlp", "hidden": list(hidden), "activation": activation},
        "weights": "weights.safetensors",
        "privileged": False,
        **(extra or {}),
    }
    (path / "manifest.json").write_text(json.dumps(manifest, indent=1))
