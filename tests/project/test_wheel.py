"""The wheel carries every module and every data file the installed tools read.

A non-editable install holds only what the wheel holds; an editable one (what ``make`` and the
other tests use) reads the checkout, so only a built wheel shows a missing suite file. The full
install-and-run check from another folder is ``.ci/wheel-smoke`` (CI).
"""

import pathlib
import shutil
import subprocess
import sys
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
PACKAGES = ("marl_sampling", "baselines", "train", "eval")


def tracked(*patterns) -> list[str]:
    """The checkout's files matching git pathspecs ``patterns`` (tracked or not ignored)."""
    out = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "--", *patterns],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return sorted(p for p in out.splitlines() if (ROOT / p).is_file())


@pytest.fixture(scope="module")
def wheel_names(tmp_path_factory):
    """The file names in a wheel built from a copy of the checkout's files."""
    if shutil.which("git") is None:
        pytest.fail("git is needed to list the checkout's files")
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    for name in tracked("."):
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, src / name)
    done = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         str(src), "-w", str(tmp / "dist")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    (wheel,) = (tmp / "dist").glob("marl_sampling-*.whl")
    return set(zipfile.ZipFile(wheel).namelist())


@pytest.mark.slow
def test_the_wheel_holds_every_suite_file_and_the_soak_settings(wheel_names):
    data = tracked(
        "eval/leaderboard/suites/*.toml",
        "eval/leaderboard/suites/*.reference.json",
        "eval/perf/soak.toml",
    )
    assert (
        "eval/leaderboard/suites/smoke.toml" in data
        and "eval/leaderboard/suites/smoke.reference.json" in data
    )
    missing = [name for name in data if name not in wheel_names]
    assert not missing, f"the wheel lacks {missing}"


@pytest.mark.slow
def test_the_wheel_holds_every_module(wheel_names):
    modules = tracked(*(f"{pkg}/*.py" for pkg in PACKAGES))  # a pathspec's * spans folders
    assert (
        "eval/leaderboard/suites/__init__.py" in modules
        and "marl_sampling/envs/gp_coverage.py" in modules
    )
    missing = [name for name in modules if name not in wheel_names]
    assert not missing, f"the wheel lacks {missing} (add the package to pyproject.toml)"


@pytest.mark.slow
def test_the_wheel_ships_the_policies_under_eval(wheel_names):
    policies = tracked("policies")
    assert any(p.endswith("td_ippo_bc/manifest.json") for p in policies)
    expected = {
        "eval/leaderboard/shipped_policies/" + p.removeprefix("policies/") for p in policies
    }
    assert expected - wheel_names == set()
    assert not any(name.startswith("policies/") for name in wheel_names)


def test_an_empty_or_missing_suite_folder_names_where_it_looked(tmp_path, monkeypatch):
    import eval.leaderboard.suites as suites

    monkeypatch.setattr(suites, "SUITE_DIR", tmp_path)
    with pytest.raises(suites.SuiteFolderError, match=f"{tmp_path} holds no suite"):
        suites.suite_names()
    monkeypatch.setattr(suites, "SUITE_DIR", tmp_path / "gone")
    with pytest.raises(ValueError, match=f"{tmp_path / 'gone'} does not exist"):
        suites.get_scenario("td-smoke")


def test_missing_soak_settings_name_the_file(tmp_path):
    from eval.perf.soak import load_settings

    with pytest.raises(FileNotFoundError, match=f"{tmp_path / 'soak.toml'} do not exist"):
        load_settings(tmp_path / "soak.toml")


def test_a_missing_policy_directory_points_to_the_shipped_one(tmp_path, monkeypatch):
    from eval.leaderboard.policies import PolicyLoadError, read_manifest, shipped_policies_dir

    monkeypatch.chdir(tmp_path)  # outside the checkout: policies/td_ippo_bc is not here
    shipped = shipped_policies_dir() / "td_ippo_bc"
    with pytest.raises(PolicyLoadError, match=f"shipped policy td_ippo_bc is policy:{shipped}"):
        read_manifest("policies/td_ippo_bc")
    with pytest.raises(PolicyLoadError, match="not a directory") as err:
        read_manifest("policies/no_such_policy")
    assert "shipped" not in str(err.value)
    assert read_manifest(shipped).env_id == "target_detection_v0"
