"""``marl-sampling``: one console command for every tool, independent of the working directory."""

import contextlib
import io
import pathlib
import subprocess
import sys
import tomllib

import pytest

from marl_sampling import cli

ROOT = pathlib.Path(__file__).resolve().parents[2]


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


def _help(argv) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as done:
        cli.main([*argv, "--help"])
    assert done.value.code == 0
    return out.getvalue()


@pytest.mark.parametrize("command", sorted(set(cli.COMMANDS) - {"train-rllib"}))
def test_every_command_answers_help_with_its_whole_first_paragraph(command):
    import importlib

    text = _help([command])
    assert "--" in text or command == "demo"
    doc = importlib.import_module(cli.COMMANDS[command][0]).__doc__
    first = " ".join(doc.strip().split("\n\n")[0].split())
    assert first in " ".join(text.split()), f"{command} --help cuts its description"


@pytest.mark.parametrize("trainer", sorted(set(cli.TRAINERS) - {"rllib"}))
def test_train_runs_each_trainer_with_its_own_flags(trainer):
    text = _help(["train", trainer])
    assert f"python -m {cli.TRAINERS[trainer]}" in text
    if trainer == "benchmarl":
        assert "--algorithm" in text and "gp_coverage_v1" in text


def test_train_without_a_trainer_is_ppo_and_lists_the_trainers():
    text = _help(["train"])
    assert "marl-sampling train [ppo|benchmarl|imitate|rllib]" in text
    assert "python -m train.ppo" in text and "--algo" in text


def test_run_list_is_eval_run_list():
    from eval.leaderboard import run

    code, via_cli = _run(["run", "--list"])
    _, direct = (None, io.StringIO())
    with contextlib.redirect_stdout(direct):
        run.main(["--list"])
    assert code == 0 and "td-fig4-4" in via_cli and via_cli == direct.getvalue()


def _shadowing_folder(tmp_path):
    """A user's folder with its own ``eval/leaderboard/run.py`` (and a ``train.py``)."""
    (tmp_path / "eval" / "leaderboard").mkdir(parents=True)
    (tmp_path / "eval" / "__init__.py").write_text("")
    (tmp_path / "eval" / "leaderboard" / "__init__.py").write_text("")
    (tmp_path / "eval" / "leaderboard" / "run.py").write_text(
        "print('the user s own eval.leaderboard.run')\n"
    )
    (tmp_path / "train.py").write_text("print('the user s own train')\n")
    return tmp_path


def test_the_command_runs_this_distribution_s_tools_from_a_shadowing_folder(tmp_path):
    folder = _shadowing_folder(tmp_path)
    env = {"PYTHONPATH": f"{folder}:{ROOT}", "PATH": "/usr/bin:/bin"}
    shadowed = subprocess.run(
        [sys.executable, "-m", "eval.leaderboard.run", "--list"], cwd=folder, env=env,
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert "the user s own eval.leaderboard.run" in shadowed.stdout  # the clash the command avoids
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


def test_warmup_compiles_the_named_envs_and_refuses_unknown_ones(capsys):
    assert cli.main(["warmup", "pitch_stand_v0"]) == 0
    out = capsys.readouterr().out
    assert "pitch_stand_v0: 2 episodes (2 policies) in" in out and "numba cache:" in out
    assert cli.main(["warmup", "no_such_env_v0"]) == 2
    assert "unknown env no_such_env_v0; known: gp_coverage_v0" in capsys.readouterr().err
