"""A missing optional dependency names the extra that installs it; the README names every extra."""

import importlib
import pathlib
import sys
import tomllib

import pytest

from marl_sampling import _extras, cli

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_an_integration_without_its_framework_names_the_marl_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", None)  # `import torch` now fails
    monkeypatch.delitem(sys.modules, "marl_sampling.integrations.torchrl", raising=False)
    with pytest.raises(ModuleNotFoundError) as err:
        importlib.import_module("marl_sampling.integrations.torchrl")
    assert err.value.name == "torch"
    assert "marl_sampling.integrations.torchrl needs 'torch'" in str(err.value)
    assert "install the 'marl' extra: pip install 'marl_sampling[marl]'" in str(err.value)


def test_rendering_without_matplotlib_names_the_render_extra(monkeypatch):
    from marl_sampling.envs._common import offscreen_figure

    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    with pytest.raises(ModuleNotFoundError, match=r"rendering needs .*'render' extra"):
        offscreen_figure()


def test_the_hint_reads_the_distribution_metadata(monkeypatch):
    monkeypatch.setattr(
        _extras, "extras_by_module", lambda: {"matplotlib": ("render", "eval", "all")}
    )
    assert _extras.install_hint("matplotlib.pyplot") == (
        "install the 'render' extra: pip install 'marl_sampling[render]' (also in eval, all)"
    )
    assert "'eval' extra" in _extras.install_hint("matplotlib", "eval")
    assert "marl_sampling[all]" in _extras.install_hint("unknown_module")


def test_extras_come_smallest_first_and_umbrellas_last(monkeypatch):
    from importlib import metadata

    lines = [
        'a>=1; extra == "big"',
        'b; extra == "big"',
        'a; extra == "small"',
        'marl_sampling[big,small]; extra == "all"',
        'a; extra == "dev"',
        "numpy>=1",
    ]
    monkeypatch.setattr(metadata, "requires", lambda name: lines)
    _extras.extras_by_module.cache_clear()
    try:
        assert _extras.extras_by_module() == {"a": ("small", "big", "dev"), "b": ("big",)}
    finally:
        _extras.extras_by_module.cache_clear()


class _Tool:
    def __init__(self, name):
        self.name = name

    def main(self, argv):
        raise ModuleNotFoundError(f"No module named {self.name!r}", name=self.name)


def test_the_command_names_the_extra_and_exits_2(monkeypatch, capsys):
    monkeypatch.setattr(cli, "load", lambda *args: _Tool("rliable"))
    assert cli.main(["leaderboard", "--suite", "smoke"]) == 2
    err = capsys.readouterr().err
    assert "marl-sampling leaderboard: No module named 'rliable'" in err
    assert "marl_sampling[eval]" in err


def test_the_command_keeps_the_traceback_of_its_own_missing_module(monkeypatch):
    monkeypatch.setattr(cli, "load", lambda *args: _Tool("eval.no_such_module"))
    with pytest.raises(ModuleNotFoundError, match="eval.no_such_module"):
        cli.main(["leaderboard"])


def test_the_readme_names_every_extra_and_what_needs_it():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    readme = (ROOT / "README.md").read_text()
    assert {"all", "marl", "video"} <= set(extras)
    missing = [name for name in extras if f"\n| `{name}` | " not in readme]
    assert not missing, f"README's extras table lacks {missing}"
    assert extras["all"] == [
        f"marl_sampling[{','.join(e for e in extras if e not in ('all', 'dev'))}]"
    ]
