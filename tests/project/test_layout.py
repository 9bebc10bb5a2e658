"""The import structure of ``eval/`` and ``train/``, read from the source with ``ast``: no import
cycle among their modules, and no import inside a function but of an optional dependency.

An import inside a function is kept only where the module may be missing: a library of one of
``pyproject.toml``'s extras (matplotlib, torch, rliable, ...), the framework adapters of
``marl_sampling.integrations`` that import those, or ``tests`` (the NumPy twins, present only in
a checkout); ``OPTIONAL`` lists their top-level import names. Everything else is imported at the
top of its module, so that a module's imports say what it depends on and a cycle cannot hide in
a function body.
"""

from __future__ import annotations

import ast
import pathlib
import re
import tomllib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
PACKAGES = ("eval", "train")
OWN = ("eval", "train", "baselines", "marl_sampling")

# import names of the extras' distributions where they differ from the normalised name, and the
# libraries the extras bring in as dependencies that the tools import directly
IMPORT_NAMES = {"ray[rllib]": "ray", "Pillow": "PIL", "imageio-ffmpeg": "imageio_ffmpeg"}
BROUGHT_IN = {"tensordict", "torchrl", "PIL", "hydra", "omegaconf"}
# modules of this distribution that need an extra (they import it at their top) or a checkout
OPTIONAL_OWN = (
    "marl_sampling.integrations.torchrl",
    "marl_sampling.integrations.benchmarl",
    "marl_sampling.integrations.sb3",
    "tests",
)


def _extras_import_names() -> set[str]:
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    names = set()
    for requirements in extras.values():
        for line in requirements:
            dist = re.match(r"[A-Za-z0-9][A-Za-z0-9._\-\[\]]*", line).group()
            if dist.startswith("marl_sampling"):
                continue
            names.add(IMPORT_NAMES.get(dist, re.sub(r"[-.]", "_", dist.split("[")[0]).lower()))
    return names | BROUGHT_IN


OPTIONAL = _extras_import_names()


def modules() -> dict[str, pathlib.Path]:
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def imported_names(node: ast.Import | ast.ImportFrom, module: str, is_package: bool) -> list[str]:
    """The dotted names an import statement loads (``from a import b`` gives ``a.b`` as well as
    ``a``: ``b`` may be a submodule)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    base = node.module or ""
    if node.level:  # relative: from the module's package
        package = module.split(".") if is_package else module.split(".")[:-1]
        package = package[: len(package) - (node.level - 1)]
        base = ".".join([*package, base] if base else package)
    return [base] + [f"{base}.{alias.name}" for alias in node.names]


def loaded_modules(node: ast.Import | ast.ImportFrom, module: str, is_package: bool) -> list:
    """The modules a statement must find: each of ``import a, b``; ``a`` of ``from a import b``."""
    names = imported_names(node, module, is_package)
    return names if isinstance(node, ast.Import) else names[:1]


def is_optional(name: str) -> bool:
    return name.split(".")[0] in OPTIONAL or any(
        name == own or name.startswith(own + ".") for own in OPTIONAL_OWN
    )


def function_local_imports(tree: ast.Module):
    """Every import statement inside a function body (nested functions included), once each."""
    seen = set()
    for fn in ast.walk(tree):
        if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            for node in ast.walk(fn):
                if isinstance(node, ast.Import | ast.ImportFrom) and id(node) not in seen:
                    seen.add(id(node))
                    yield node


def import_graph() -> dict[str, set[str]]:
    """``{module: the modules of eval/ and train/ it imports}``, function bodies included."""
    known = modules()
    graph = {}
    for name, path in known.items():
        tree = ast.parse(path.read_text(), str(path))
        edges = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                for target in imported_names(node, name, path.name == "__init__.py"):
                    if target in known and target != name and target not in PACKAGES:
                        edges.add(target)
        graph[name] = edges
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle through each strongly connected component of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_checks_find_a_cycle_and_a_local_import():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
    tree = ast.parse(
        "import os\ndef f():\n    import json\n    def g():\n        from torch import nn\n"
    )
    local = [imported_names(n, "m", False) for n in function_local_imports(tree)]
    assert local == [["json"], ["torch", "torch.nn"]]
    assert not is_optional("json") and is_optional("torch.nn") and is_optional("tests.twins")
    assert is_optional("matplotlib.pyplot") and not is_optional("eval.leaderboard.board")


def test_the_allow_list_holds_the_extras():
    assert {"matplotlib", "torch", "rliable", "stable_baselines3", "ray", "benchmarl"} <= OPTIONAL
    assert not OPTIONAL & {"numpy", "scipy", "numba", "gymnasium", "pettingzoo", "tqdm", *OWN}


def test_eval_and_train_have_no_import_cycle():
    graph = import_graph()
    assert "eval.leaderboard.board" in graph and "train.common" in graph
    assert cycles(graph) == []


# what each room of eval/ (and train/) may import of eval/ and train/ (eval/__init__.py)
HALL = ("eval.metrics", "eval.rollout", "eval.provenance")
MAY_IMPORT = {
    "hall": {"hall"},
    "eval.leaderboard": {"eval.leaderboard", "hall"},
    "eval.perf": {"eval.perf", "eval.leaderboard", "hall", "train"},
    "eval.reproduce": {"eval.reproduce", "eval.leaderboard", "hall", "train"},
    "train": {"train", "eval.leaderboard", "hall"},
}


def room(module: str) -> str | None:
    """The room of a module of eval/ or train/; None for the commands over the rooms."""
    if module in HALL:
        return "hall"
    if module in ("eval.demo", "eval.warmup", "eval.readme_tables", "eval"):
        return None
    parts = module.split(".")
    return "train" if parts[0] == "train" else ".".join(parts[:2])


def test_every_module_has_a_room():
    assert {room(name) for name in modules()} == {None, *MAY_IMPORT}


def test_the_rooms_import_only_what_they_may():
    bad = [
        f"{a} -> {b}"
        for a, targets in sorted(import_graph().items())
        for b in sorted(targets)
        if room(a) is not None and room(b) not in MAY_IMPORT[room(a)]
    ]
    assert bad == []


@pytest.mark.parametrize("name", sorted(modules()))
def test_no_function_local_import_but_of_an_optional_dependency(name):
    path = modules()[name]
    tree = ast.parse(path.read_text(), str(path))
    bad = [
        f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}"
        for node in function_local_imports(tree)
        if not all(is_optional(n) for n in loaded_modules(node, name, path.name == "__init__.py"))
    ]
    assert bad == []
