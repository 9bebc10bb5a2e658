"""``marl-sampling``: one console command for the project's tools, from any working directory.

    marl-sampling run --scenario td-fig4-4 --policy physics_inspired --out runs/pi.json
    marl-sampling leaderboard --suite smoke --policies random --out board/
    marl-sampling record --scenario td-fig4-4 --policy physics_inspired --seed 0 --out td.mp4
    marl-sampling train benchmarl --algorithm mappo --task target_detection_v0 --out runs/td
    marl-sampling warmup target_detection_v0
    marl-sampling --help

``marl-sampling COMMAND ARGS`` runs ``python -m MODULE ARGS`` for the module of ``COMMANDS``;
``marl-sampling train TRAINER ARGS`` the module of ``TRAINERS`` (SB3 PPO or SAC, BenchMARL,
imitation, RLlib: the flags are the module's own), ``train ppo`` without a TRAINER word.
The tools live in the top-level packages ``eval`` and ``train`` of this distribution; those
names are common, so a folder on ``sys.path`` holding its own ``eval/`` or ``train.py`` would
shadow them under ``python -m``. This command imports the tool and refuses, exit 2 with the
file named, to run a module that is not this distribution's (``docs/ARCHITECTURE.md``,
"Top-level names"). It is the top of the layers: it imports ``eval`` and ``train`` lazily.
"""

from __future__ import annotations

import importlib
import pathlib
import sys

# command -> (module with main(argv), what it does)
COMMANDS = {
    "run": ("eval.leaderboard.run", "run a policy on a scenario's episodes (resumable results)"),
    "leaderboard": ("eval.leaderboard.board", "run a suite for several policies, write the board"),
    "submit": (
        "eval.leaderboard.submit",
        "evaluate a submitted policy directory, add it to a board",
    ),
    "reference": ("eval.leaderboard.reference", "compute a suite's reference scores"),
    "train": ("train.ppo", "train a policy: train [ppo|benchmarl|imitate|rllib] (SB3 default)"),
    "train-rllib": ("train.rllib", "train an RLlib PPO policy, locally or on a Ray cluster"),
    "benchmark": ("train.benchmark", "BenchMARL's algorithms x tasks x seeds from scratch"),
    "soak": ("eval.perf.soak", "long randomised runs checking every step's outputs"),
    "perf": ("eval.perf.__main__", "speed benchmarks"),
    "figures": ("eval.reproduce.figures.__main__", "the dissertation's figures"),
    "numerics": ("marl_sampling._numerics", "the shell lines of the portable numerics mode"),
    "record": ("eval.leaderboard.record", "record an episode as MP4 or GIF"),
    "demo": ("eval.demo", "the smoke leaderboard and the flight demos (make demo)"),
    "warmup": ("eval.warmup", "compile the numba kernels of envs ahead of their first use"),
    "readme-tables": ("eval.readme_tables", "rewrite README.md's board and speed tables"),
}

# `marl-sampling train TRAINER ARGS` runs `python -m MODULE ARGS`; without a TRAINER word, ppo
TRAINERS = {
    "ppo": "train.ppo",
    "benchmarl": "train.benchmarl",
    "imitate": "train.imitate",
    "rllib": "train.rllib",
}

ROOT = pathlib.Path(__file__).resolve().parents[1]  # where this distribution's packages are


def usage() -> str:
    width = max(map(len, COMMANDS))
    lines = [f"  {name:<{width}}  {what} (python -m {mod.removesuffix('.__main__')})"
             for name, (mod, what) in COMMANDS.items()]  # fmt: skip
    return (
        "usage: marl-sampling COMMAND [ARGS...]   (marl-sampling COMMAND --help for its flags)\n\n"
        "commands:\n" + "\n".join(lines)
    )


class ShadowedModuleError(ImportError):
    """A tool's top-level package resolves to a module that is not this distribution's."""


def load(command: str, module_name: str | None = None):
    """The module of ``command`` (or ``module_name``), checked to be this distribution's own."""
    module_name = module_name or COMMANDS[command][0]
    top = module_name.split(".")[0]
    # this distribution's folder first, so that a same-named module elsewhere on sys.path (the
    # working directory under `python -c`, PYTHONPATH) does not win
    if sys.path[:1] != [str(ROOT)]:
        sys.path.insert(0, str(ROOT))
    module = importlib.import_module(module_name)
    where = pathlib.Path(sys.modules[top].__file__).resolve()
    if ROOT not in where.parents:
        raise ShadowedModuleError(
            f"`{top}` resolves to {where}, not to marl_sampling's installation ({ROOT}): a "
            f"module of that name elsewhere on sys.path shadows it; rename it or run from "
            f"another folder"
        )
    return module


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0 if argv else 2
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        print(f"marl-sampling: unknown command {command!r}\n\n{usage()}", file=sys.stderr)
        return 2
    module_name = None
    if command == "train":
        module_name, rest = train_module(rest)
    try:
        module = load(command, module_name)
        result = module.main(rest)
    except ImportError as err:
        message = missing_dependency(err)
        if message is None:
            raise
        print(f"marl-sampling {command}: {message}", file=sys.stderr)
        return 2
    return 0 if result is None else int(result)


def train_module(rest: list) -> tuple[str, list]:
    """The trainer module of ``marl-sampling train [TRAINER] ARGS`` and the arguments it gets;
    ``train --help`` (no TRAINER) first lists the trainers."""
    if rest and rest[0] in TRAINERS:
        return TRAINERS[rest[0]], rest[1:]
    if rest[:1] in (["-h"], ["--help"]):
        names = "|".join(TRAINERS)
        print(
            f"marl-sampling train [{names}] ARGS: "
            + ", ".join(f"{name} runs python -m {mod}" for name, mod in TRAINERS.items())
            + "; without a trainer, ppo. `marl-sampling train benchmarl --help` and so on give "
            "each one's flags; train ppo's follow.\n"
        )
    return TRAINERS["ppo"], rest


def missing_dependency(err: ImportError) -> str | None:
    """What to print for ``err``: a missing optional dependency with the extra that provides it
    (``marl_sampling._extras``), a shadowed module (``load``) as it is; None for an import
    error of this distribution's own code (a bug: its traceback is kept)."""
    from marl_sampling._extras import OWN_PACKAGES, install_hint

    text = str(err)
    name = getattr(err, "name", None)
    if isinstance(err, ShadowedModuleError):
        return text
    if not isinstance(err, ModuleNotFoundError):
        return None
    if not name or name.split(".")[0] in OWN_PACKAGES:
        return None
    return text if "extra" in text else f"{text}; {install_hint(name)}"


if __name__ == "__main__":
    sys.exit(main())
