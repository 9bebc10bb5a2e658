"""``marl-sampling``: one console command for the project's tools, from any working directory.

    marl-sampling run --scenario td-fig4-4 --policy physics_inspired --out runs/pi.json
    marl-sampling leaderboard --suite smoke --policies random --out board/
    marl-sampling record --scenario td-fig4-4 --policy physics_inspired --seed 0 --out td.mp4
    marl-sampling --help

``marl-sampling COMMAND ARGS`` runs ``python -m MODULE ARGS`` for the module of ``COMMANDS``.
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
    "run": ("eval.run", "run a policy on a scenario's episodes (resumable JSON results)"),
    "leaderboard": ("eval.leaderboard", "run a suite for several policies and write the board"),
    "submit": ("eval.submit", "evaluate a submitted policy directory and add it to a board"),
    "reference": ("eval.reference", "compute a suite's reference scores"),
    "train": ("train.ppo", "train an SB3 PPO (parameter sharing) or SAC policy"),
    "train-rllib": ("train.rllib", "train an RLlib PPO policy, locally or on a Ray cluster"),
    "benchmark": ("train.benchmark", "BenchMARL's algorithms x tasks x seeds from scratch"),
    "soak": ("eval.soak", "long randomised runs checking every step's outputs"),
    "perf": ("eval.perf", "speed benchmarks"),
    "figures": ("eval.figures.__main__", "the dissertation's figures"),
    "record": ("eval.record", "record an episode as MP4 or GIF"),
    "demo": ("eval.demo", "the smoke leaderboard and the flight demos (make demo)"),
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


def load(command: str):
    """The module of ``command``, checked to be this distribution's own."""
    module_name = COMMANDS[command][0]
    top = module_name.split(".")[0]
    # this distribution's folder first, so that a same-named module elsewhere on sys.path (the
    # working directory under `python -c`, PYTHONPATH) does not win
    if sys.path[:1] != [str(ROOT)]:
        sys.path.insert(0, str(ROOT))
    module = importlib.import_module(module_name)
    where = pathlib.Path(sys.modules[top].__file__).resolve()
    if ROOT not in where.parents:
        raise ImportError(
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
    try:
        module = load(command)
    except ImportError as err:
        print(f"marl-sampling {command}: {err}", file=sys.stderr)
        return 2
    if command == "demo":
        if rest:
            print("marl-sampling demo takes no arguments", file=sys.stderr)
            return 2
        return module.main()
    result = module.main(rest)
    return 0 if result is None else int(result)


if __name__ == "__main__":
    sys.exit(main())
