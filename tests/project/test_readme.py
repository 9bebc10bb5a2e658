"""The README's examples and commands are the first code a user runs: they must keep working.

Checked: the Python example runs a whole episode; every ``python -m MODULE ...`` and every
``marl-sampling COMMAND ...`` the README and the pages it moved its details to (``GUIDES``) show
names a module whose ``--help`` works and lists every ``--flag`` used with it; the names the
commands and tables use (env ids, baselines, suites, scenarios, figures, benchmarks) exist.
"""

import pathlib
import re
import subprocess
import sys

import pytest

import baselines
import marl_sampling
from eval.leaderboard.suites import all_scenarios, suite_names
from eval.perf.__main__ import BENCHMARKS
from eval.reproduce.figures import FIGURES
from marl_sampling import cli

ROOT = pathlib.Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()
# the pages that hold the README's details (not the dated logs, whose commands are history)
GUIDES = {
    name: (ROOT / "docs" / name).read_text()
    for name in (
        "environments.md",
        "evaluation.md",
        "training.md",
        "policies.md",
        "reproduction.md",
    )
}

# `python -m module args` or `marl-sampling command args` in a code block or in inline code, up
# to the end of the line or of the inline code span (a table cell's end for the console form)
COMMAND = re.compile(r"python -m ([a-z_][a-z0-9_.]*)([^`\n]*)")
CONSOLE = re.compile(r"marl-sampling ([a-z][a-z-]*)((?: [^`\n|]*)?)")


def commands(text: str | None = None) -> dict[str, list[str]]:
    """Module -> the argument strings ``text`` (the README and ``GUIDES``) shows with it, the
    console commands under their modules (``marl-sampling train benchmarl`` under
    ``train.benchmarl``)."""
    texts = [README, *GUIDES.values()] if text is None else [text]
    found: dict[str, list[str]] = {}
    for text in texts:
        for module, args in COMMAND.findall(text):
            found.setdefault(module, []).append(args)
        for command, args in CONSOLE.findall(text):
            if command not in cli.COMMANDS:
                continue
            module = cli.COMMANDS[command][0].removesuffix(".__main__")
            words = args.split()
            if command == "train" and words and words[0] in cli.TRAINERS:
                module, args = cli.TRAINERS[words[0]], args.split(words[0], 1)[1]
            found.setdefault(module, []).append(args)
    return found


def test_readme_python_example_runs_an_episode():
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert blocks, "the README has no Python example"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)  # noqa: S102 - our own README
    env = namespace["env"]
    assert env.agents == [], "the example's loop should run the episode to its end"
    assert namespace["rewards"], "the loop never stepped the env"
    assert any(namespace["truncations"].values()) or any(namespace["terminations"].values())


def test_readme_commands_name_modules_and_flags_that_exist():
    shown = set(commands(README))
    assert {"eval.leaderboard.run", "eval.leaderboard.board", "eval.leaderboard.submit",
            "train.ppo", "eval.perf"} <= shown  # fmt: skip
    found = commands()
    assert {"eval.perf.soak", "train.benchmarl", "train.imitate", "eval.reproduce.figures"} <= set(
        found
    )
    for module, arg_lists in sorted(found.items()):
        done = subprocess.run(
            [sys.executable, "-m", module, "--help"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert done.returncode == 0, f"python -m {module} --help failed:\n{done.stderr}"
        help_text = done.stdout
        for args in arg_lists:
            for flag in re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", args):
                assert re.search(rf"{flag}(?![\w-])", help_text), (
                    f"README shows `python -m {module}` with {flag}, which its --help lacks"
                )


def _values_of(flag: str) -> set[str]:
    """Values the README passes to ``--flag`` (comma lists split)."""
    values = set()
    for args in sum(commands().values(), []):
        for value in re.findall(rf"{flag} ([^\s`]+)", args):
            # placeholders of usage lines (`<every baseline>`, `...]`) are not names
            values.update(v for v in value.split(",") if not v.startswith(("<", "...")))
    return values


def _subset(shown: set, known, what: str) -> None:
    assert shown, f"the README shows no {what}"
    assert shown <= set(known), f"README {what} unknown to the code: {sorted(shown - set(known))}"


def test_readme_names_exist():
    _subset(_values_of("--scenario"), all_scenarios(), "scenarios")
    _subset(_values_of("--suite"), suite_names(), "suites")
    _subset(_values_of("--env") | _values_of("--envs"), marl_sampling.registered_envs(), "envs")
    policies = {p for p in _values_of("--policy") | _values_of("--policies") if ":" not in p}
    _subset(policies, baselines.available(), "policies")
    # the tables: env ids and baseline names (both ways), figure and benchmark names
    rows = re.findall(r"^\| `([a-z0-9_]+)`", README, re.M)
    envs = {r for r in rows if re.fullmatch(r"[a-z_0-9]+_v\d+", r)}
    assert envs == set(marl_sampling.registered_envs()), "the Environments table is out of date"
    table = README[README.index("## Baselines") : README.index("## Training")]
    names = set()
    for cell in re.findall(r"^\| ([^|]+) \|", table, re.M):
        names.update(re.findall(r"`([a-z_]+)`", cell))
    assert names == set(baselines.available()), "the Baselines table is out of date"
    figures = set()
    for line in commands().get("eval.reproduce.figures", []):
        figures.update(re.findall(r"\b(fig\d+_\d+|training)\b", line))
    _subset(figures, FIGURES, "figures")
    speed = README[README.index("## Speed") : README.index("## Documentation")]
    benchmarks = set(re.findall(r"^\| `([a-z_0-9]+)`", speed, re.M))
    _subset(benchmarks, set(BENCHMARKS) | set(marl_sampling.registered_envs()), "benchmarks")


@pytest.mark.parametrize("mutated", ["--no-such-flag", "--scenario no-such-scenario"])
def test_readme_check_catches_a_stale_command(mutated, monkeypatch):
    """The checks above fail on a README that shows a flag or a name that does not exist."""
    monkeypatch.setattr(
        sys.modules[__name__],
        "README",
        README.replace("--scenario td-fig4-4", mutated, 1),
    )
    with pytest.raises(AssertionError):
        test_readme_commands_name_modules_and_flags_that_exist()
        test_readme_names_exist()
