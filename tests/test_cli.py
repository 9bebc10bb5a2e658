"""``marl-sampling``: one console command for every tool, independent of the working directory."""

import contextlib
import io
import pathlib
import subprocess
import sys
import tomllib

import pytest

from marl_sampling import cli

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _run(argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = cli.main(argv)
    return code, out.getvalue()


def test_pyproject_declares_the_console_command():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["marl-sampling"] == "marl_sampling.cli:main"


def test_help_lists_every_command_and_unknown_ones_fail():
    code, text = _run(["--help"])
    assert code == 0
    for command, (module, _) in cli.COMMANDS.items():
        assert command in text and module.removesuffix(".__main__") in text
    assert cli.main(["no-such-command"]) == 2
    assert cli.main([]) == 2


@pytest.mark.parametrize("command", sorted(set(cli.COMMANDS) - {"demo", "train-rllib"}))
def test_every_command_answers_help(command):
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as done:
        cli.main([command, "--help"])
    assert done.value.code == 0
    assert "--" in out.getvalue()


def test_run_list_is_eval_run_list():
    from eval import run

    code, via_cli = _run(["run", "--list"])
    _, direct = (None, io.StringIO())
    with contextlib.redirect_stdout(direct):
        run.main(["--list"])
    assert code == 0 and "td-fig4-4" in via_cli and via_cli == direct.getvalue()


def _shadowing_folder(tmp_path):
    """A user's folder with its own ``eval/run.py`` (and a ``train.py``)."""
    (tmp_path / "eval").mkdir()
    (tmp_path / "eval" / "__init__.py").write_text("")
    (tmp_path / "eval" / "run.py").write_text("print('the user s own eval.run')\n")
    (tmp_path / "train.py").write_text("print('the user s own train')\n")
    return tmp_path


def test_the_command_runs_this_distribution_s_tools_from_a_shadowing_folder(tmp_path):
    folder = _shadowing_folder(tmp_path)
    env = {"PYTHONPATH": f"{folder}:{ROOT}", "PATH": "/usr/bin:/bin"}
    shadowed = subprocess.run(
        [sys.executable, "-m", "eval.run", "--list"], cwd=folder, env=env,
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert "the user s own eval.run" in shadowed.stdout  # the clash the command avoids
    done = subprocess.run(
        [sys.executable, "-c", "import sys; from marl_sampling.cli import main; "
         "sys.exit(main(['run', '--list']))"],
        cwd=folder, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "td-fig4-4" in done.stdout and "user" not in done.stdout


def test_a_shadow_already_imported_is_refused_naming_the_file(tmp_path):
    folder = _shadowing_folder(tmp_path)
    env = {"PYTHONPATH": f"{folder}:{ROOT}", "PATH": "/usr/bin:/bin"}
    done = subprocess.run(
        [sys.executable, "-c", "import sys, eval; from marl_sampling.cli import main; "
         "sys.exit(main(['run', '--list']))"],
        cwd=folder, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2
    assert str(folder / "eval" / "__init__.py") in done.stderr
