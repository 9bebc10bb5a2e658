"""The repository's front matter stays true: LICENSE and CITATION.cff agree with pyproject and
the dissertation; docs/ARCHITECTURE.md names only modules that exist; the README's env table,
links and ``marl-sampling`` commands match the code."""

import contextlib
import io
import pathlib
import re
import tomllib

import pytest
import yaml

import marl_sampling
from marl_sampling import cli

ROOT = pathlib.Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()
ARCHITECTURE = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
TITLE = (
    "Rotorcraft Flight Dynamics and Control in Wind for Autonomous Sampling of Spatiotemporal "
    "Processes"
)


def test_license_is_the_mit_licence_pyproject_declares():
    assert PYPROJECT["project"]["license"] == "MIT"
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License")
    assert "Permission is hereby granted, free of charge" in text


def test_citation_cites_the_software_and_the_dissertation():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    for key in ("cff-version", "message", "title", "authors"):
        assert cff[key], key
    assert cff["license"] == PYPROJECT["project"]["license"]
    assert cff["version"] == PYPROJECT["project"]["version"] == marl_sampling.__version__
    (thesis,) = [r for r in cff["references"] if r["type"] == "thesis"]
    assert thesis["title"] == TITLE
    assert " ".join(TITLE.split()) in " ".join(README.split())
    # no DOI is invented: the dissertation's text gives none
    assert "doi" not in {k.lower() for k in cff} | {k.lower() for k in thesis}


def _module_paths(text: str) -> set[str]:
    """Backquoted repository paths: ``pkg/.../name.py`` or ``pkg/.../`` folders."""
    found = set()
    for span in re.findall(r"`([^`\s]+)`", text):
        span = span.split("::")[0]
        if re.fullmatch(r"[a-z_]+(/[a-z_0-9.]+)*(\.py|/)", span) and "/" in span:
            found.add(span)
    return found


def missing_paths(text: str) -> list[str]:
    return sorted(p for p in _module_paths(text) if not (ROOT / p).exists())


def test_architecture_names_only_modules_that_exist():
    paths = _module_paths(ARCHITECTURE)
    assert len(paths) > 40, sorted(paths)
    assert missing_paths(ARCHITECTURE) == []


def test_architecture_check_catches_a_stale_module():
    assert missing_paths(ARCHITECTURE + "\n`marl_sampling/wind/no_such_field.py`\n") == [
        "marl_sampling/wind/no_such_field.py"
    ]


def test_architecture_covers_every_env_and_kernel_module():
    """Each env module and each module of the physics / estimation / coverage layers has a row."""
    named = _module_paths(ARCHITECTURE)
    for folder in ("wind", "dynamics", "control", "estimation", "fields", "coverage", "envs"):
        for path in (ROOT / "marl_sampling" / folder).glob("*.py"):
            rel = path.relative_to(ROOT).as_posix()
            if path.name.startswith("_") or path.stem.endswith("_v0") or path.stem == "vector":
                continue
            assert rel in named, f"docs/ARCHITECTURE.md does not say what {rel} holds"


def test_readme_links_point_to_files_that_exist():
    links = re.findall(r"\]\(([^)#]+)\)", README)
    assert links
    for link in links:
        if not link.startswith("http"):
            assert (ROOT / link).exists(), link


def test_readme_names_no_file_outside_the_repository():
    assert "DESIGN.md" not in README
    assert "shared folder" not in README


def _table_rows() -> dict[str, list[str]]:
    section = README[README.index("## Environments") : README.index("### Batched envs")]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells and re.fullmatch(r"`[a-z_0-9]+_v\d+`", cells[0]):
            rows[cells[0].strip("`")] = cells
    return rows


def test_readme_env_table_gives_the_defaults_of_the_code():
    rows = _table_rows()
    assert set(rows) == set(marl_sampling.registered_envs())
    for env_id, (_, _, agents, action, observation, _, episode, _) in rows.items():
        env = marl_sampling.make(env_id)
        if hasattr(env, "possible_agents"):
            n = len(env.possible_agents)
            act = env.action_space(env.possible_agents[0])
            obs = env.observation_space(env.possible_agents[0])
        else:
            n, act, obs = 1, env.action_space, env.observation_space
        assert int(agents.split()[0]) == n, env_id
        assert f"({act.shape[0]},)" in action, env_id
        assert int(observation) == obs.shape[0], env_id
        cfg = env.cfg
        steps = getattr(cfg, "horizon", None) or round(cfg.duration / cfg.dt)
        assert int(episode.split()[0]) == steps, env_id
        env.close()


def _cli_help(*command: str) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as done:
        cli.main([*command, "--help"])
    assert done.value.code == 0
    return out.getvalue()


def test_readme_console_commands_exist_with_their_flags():
    shown = re.findall(r"marl-sampling ([a-z][a-z-]*)((?: [^`\n|]*)?)", README)
    commands = {c for c, _ in shown if c in cli.COMMANDS}
    assert {"record", "run"} <= commands
    for command, args in shown:
        if command not in cli.COMMANDS:
            continue
        flags = re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", args)
        if not flags:
            continue
        trainer = args.split()[0] if command == "train" and args.split() else None
        help_text = _cli_help(command, trainer) if trainer in cli.TRAINERS else _cli_help(command)
        for flag in flags:
            assert re.search(rf"{flag}(?![\w-])", help_text), f"marl-sampling {command} {flag}"
