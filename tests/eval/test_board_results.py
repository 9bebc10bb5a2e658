"""Issue 17, result files, seeds, concurrency, reference scores, board options, metrics and
provenance: each test reproduces one finding of the issue and fails on the code before it."""

import json
import math
import os
import stat

import numpy as np
import pytest
from filelock import FileLock

from eval import provenance
from eval.leaderboard import board as leaderboard
from eval.leaderboard import reference, results, run
from eval.metrics import quadrotor_wind
from eval.rollout import Episode

SMOKE = "td-smoke"


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    """A valid result file of random on td-smoke (its text), run once for the module."""
    out = tmp_path_factory.mktemp("stored") / "r.json"
    run.run(SMOKE, "random", out, workers=1, progress=False)
    return out.read_text()


def forged(tmp_path, text, edit):
    data = json.loads(text)
    edit(data)
    path = tmp_path / "r.json"
    path.write_text(json.dumps(data))
    return path


FORGERIES = {
    "coverage above 1": (
        lambda d: d["episodes"][0]["metrics"].update(coverage_fraction=2.0),
        "coverage_fraction: 2.0 is outside",
    ),
    "a seed outside the seed set": (
        lambda d: d["episodes"].append({**d["episodes"][0], "seed": 170}),
        "seed 170 is not in the run's seed set",
    ),
    "a duplicated episode": (
        lambda d: d["episodes"].append(d["episodes"][0]),
        "appears twice",
    ),
    "a seed stored as a string": (
        lambda d: d["episodes"][0].update(seed="0"),
        "field episodes.0.seed",
    ),
    "a forged config": (
        lambda d: d.update(config={"horizon": 5, "n_vehicles": 4}),
        "differs from the scenario's",
    ),
    "an unknown metric": (
        lambda d: d["episodes"][0]["metrics"].update(bonus=1.0),
        "bonus: unknown metric",
    ),
    "no commit": (lambda d: d["episodes"][0].pop("git_commit"), "episodes.0.git_commit"),
    # at most four declarations a step (the tracker's MAX_DECLARATIONS): 4,000 per 1,000 steps
    "captures beyond what the tracker can declare": (
        lambda d: d["episodes"][0]["metrics"].update(captures_per_1000_steps=1e6),
        "captures_per_1000_steps: 1000000.0 is outside its range [0.0, 4000.0]",
    ),
}


@pytest.mark.parametrize("case", sorted(FORGERIES))
def test_a_forged_result_file_is_refused_with_the_reason(tmp_path, stored, case, capsys):
    edit, reason = FORGERIES[case]
    path = forged(tmp_path, stored, edit)
    before = path.read_text()
    argv = ["--scenario", SMOKE, "--policy", "random", "--out", str(path), "--quiet"]
    assert run.main(argv) == 2
    assert reason in capsys.readouterr().err
    assert path.read_text() == before  # refused, not rewritten
    assert run.main([*argv, "--rerun-invalid"]) == 0  # discarded and run again
    assert json.loads(path.read_text()) == json.loads(stored) | {
        k: json.loads(path.read_text())[k] for k in ("wall_time_s", "versions", "git_commit")
    }


@pytest.mark.parametrize("text", ["[]", "null", '{"schema_version": 2, "episodes": NaN}'])
def test_a_result_file_of_another_shape_is_refused_not_a_traceback(tmp_path, text, capsys):
    path = tmp_path / "r.json"
    path.write_text(text)
    argv = ["--scenario", SMOKE, "--policy", "random", "--out", str(path), "--quiet"]
    assert run.main(argv) == 2
    err = capsys.readouterr().err
    assert "error:" in err and "Traceback" not in err


def test_a_nan_metric_is_refused_and_a_forged_value_in_range_is_caught_by_verify(
    tmp_path, stored, capsys
):
    text = stored.replace('"coverage_fraction": ', '"coverage_fraction": NaN, "x": ', 1)
    path = tmp_path / "r.json"
    path.write_text(text)
    argv = ["--scenario", SMOKE, "--policy", "random", "--out", str(path), "--quiet"]
    assert run.main(argv) == 2 and "strict JSON" in capsys.readouterr().err
    path = forged(  # a plausible forged value: only a rerun can tell
        tmp_path,
        stored,
        lambda d: d["episodes"][0]["metrics"].update(
            captures_per_1000_steps=d["episodes"][0]["metrics"]["captures_per_1000_steps"] + 1.0
        ),
    )
    assert run.main([*argv, "--verify", "1"]) == 2
    assert "does not reproduce" in capsys.readouterr().err


def test_the_seed_set_is_part_of_the_identity(tmp_path, stored, capsys):
    path = tmp_path / "r.json"
    path.write_text(stored)
    seeds = tmp_path / "private.json"
    seeds.write_text("[100, 101]")
    argv = ["--scenario", SMOKE, "--policy", "random", "--out", str(path), "--quiet"]
    assert run.main([*argv, "--seeds-file", str(seeds)]) == 2
    assert "seed set [0, 1] differs from this run's [100, 101]" in capsys.readouterr().err


@pytest.mark.parametrize(
    "seeds, reason",
    [
        ("[0, 0, 1]", "seed 0 appears twice"),
        ("[-1, 2]", "entry 0 is -1, outside"),
        ("[true]", "entry 0 is True, not an integer"),
        ("[1.5]", "entry 0 is 1.5"),
        ("[]", "non-empty list"),
        ('{"td-smoke": [3, NaN]}', "strict JSON"),
    ],
)
def test_seeds_files_are_validated_naming_the_file(tmp_path, seeds, reason, capsys):
    path = tmp_path / "seeds.json"
    path.write_text(seeds)
    out = tmp_path / "r.json"
    argv = ["--scenario", "quadrotor-smoke", "--policy", "random", "--out", str(out)]
    assert run.main([*argv, "--seeds-file", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert reason in err and str(path) in err and "Traceback" not in err
    assert not out.exists()


def test_a_second_runner_on_the_same_out_refuses_and_stale_temporaries_go(tmp_path, capsys):
    out = tmp_path / "r.json"
    stale = tmp_path / "r.jsonab12cd.tmp"  # what a SIGKILL between write and rename leaves
    stale.write_text("{")
    argv = ["--scenario", SMOKE, "--policy", "random", "--out", str(out), "--quiet"]
    with FileLock(str(out) + ".lock"):
        assert run.main(argv) == 2
        assert "another runner holds" in capsys.readouterr().err
        assert not out.exists() and stale.exists()
    assert run.main(argv) == 0
    assert not stale.exists() and not list(tmp_path.glob("*.tmp"))


def test_a_killed_runner_leaves_no_temporary_file_behind_the_resume(tmp_path):
    import subprocess
    import sys
    import time

    out = tmp_path / "r.json"
    code = (
        "import os, signal, types, eval.provenance as r\n"
        "def die(*a):\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
        "r.os = types.SimpleNamespace(**{**vars(os), 'replace': die})\n"
        "from eval.leaderboard import run\n"
        f"run.run({SMOKE!r}, 'random', {str(out)!r}, workers=1, progress=False)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=run.pathlib.Path(__file__).parents[2])
    assert proc.returncode == -9 and list(tmp_path.glob("*.tmp"))  # killed mid-write
    time.sleep(0.1)
    res = run.run(SMOKE, "random", out, workers=1, progress=False)
    assert len(res["episodes"]) == 2 and not list(tmp_path.glob("*.tmp"))


def test_normalised_scores_come_from_the_stored_reference_whatever_the_policies(tmp_path):
    kw = dict(workers=1, progress=False, scenarios=["gp-smoke"])
    a = leaderboard.build("smoke", ["lawnmower", "random"], tmp_path / "a", **kw)
    b = leaderboard.build("smoke", ["lawnmower"], tmp_path / "b", **kw)
    c = leaderboard.build("smoke", ["lawnmower", "stc_splay"], tmp_path / "c", **kw)
    score = {
        name: {r["policy"]: r["normalised"] for r in board["rows"] if r["primary"]}
        for name, board in (("a", a), ("b", b), ("c", c))
    }
    ref = reference.load_references()["gp-smoke"]
    assert score["a"]["random"] == 0.0
    assert score["a"]["lawnmower"] == score["b"]["lawnmower"] == score["c"]["lawnmower"]
    expect = (ref["random"] - ref["baselines"]["lawnmower"]) / (ref["random"] - ref["best"]["iqm"])
    assert score["c"]["lawnmower"] == pytest.approx(expect)
    assert score["c"]["stc_splay"] == pytest.approx(
        (ref["random"] - ref["baselines"]["stc_splay"]) / (ref["random"] - ref["best"]["iqm"])
    )


def test_a_degenerate_reference_gives_no_score_instead_of_one_that_runs_backwards():
    from eval.leaderboard.suites import get_scenario

    sc = get_scenario(SMOKE)
    ref = reference.load_references()
    assert ref[SMOKE]["random"] > ref[SMOKE]["best"]["iqm"]  # random captures most here
    for value in (5.0, 3.333, 1.667):
        score, note = reference.normalised_score(value, sc, "captures_per_1000_steps", ref)
        assert score is None and "degenerate" in note
    score, note = reference.normalised_score(1.0, sc, "captures_per_1000_steps", {})
    assert score is None and "no reference" in note


def test_the_board_json_is_strict_and_files_have_one_mode(tmp_path):
    old = os.umask(0o022)
    try:
        leaderboard.build(
            "smoke",
            ["random", "lawnmower"],
            tmp_path,
            workers=1,
            progress=False,
            envs=["gp_coverage_v1"],
        )
    finally:
        os.umask(old)

    def strict(name):
        raise ValueError(name)

    board = json.loads((tmp_path / "leaderboard.json").read_text(), parse_constant=strict)
    assert board["header"]["scenarios"] == ["gp-smoke"]
    runs = sorted((tmp_path / "runs").glob("*.json"))
    assert len(runs) == 2
    modes = {
        stat.S_IMODE(p.stat().st_mode)
        for p in [*runs, tmp_path / "leaderboard.json", tmp_path / "leaderboard.csv"]
    }
    assert modes == {0o644}
    # one provenance: the run files and the board say the same
    data = json.loads(runs[0].read_text())
    assert data["hardware"] == board["header"]["hardware"] == provenance.hardware()
    assert data["git_commit"] == board["header"]["git_commit"] == provenance.git_commit()
    for row in board["rows"]:
        assert (tmp_path / row["runs_file"]).exists()


def test_write_atomic_refuses_nan_and_an_infinite_metric_is_a_failed_episode(tmp_path):
    from eval.provenance import write_atomic

    with pytest.raises(ValueError):
        write_atomic(tmp_path / "x.json", {"a": float("nan")})
    assert not list(tmp_path.iterdir())
    rows = leaderboard.rows_for(
        {
            "scenario": SMOKE,
            "env": "target_detection_v0",
            "policy": "p",
            "privileged": False,
            "episodes": [
                run.failed_episode(0, 3, "non-finite metrics ['captures_per_1000_steps']", "c"),
                {
                    "seed": 1,
                    "metrics": {"captures_per_1000_steps": 2.0},
                    "failure": None,
                    "git_commit": "c",
                },
            ],
        }
    )
    (row,) = rows
    assert row["failures"] == 1 and row["episodes"] == 1 and row["git_commits"] == ["c"]
    assert all(math.isfinite(row[k]) for k in ("iqm", "ci_low", "ci_high"))


def test_runs_file_names_do_not_collide():
    specs = ["policy:policies/a", "policy:policies_a", "policy:policies:a"]
    names = {results.runs_file_name(SMOKE, s, [0, 1]) for s in specs}
    assert len(names) == 3
    assert results.runs_file_name(SMOKE, "random", [0, 1]) != results.runs_file_name(
        SMOKE, "random", [100, 101]
    )


def test_list_names_every_suite_and_scenario(capsys):
    from eval.leaderboard.suites import all_scenarios, suite_names

    assert run.main(["--list"]) == 0
    text = capsys.readouterr().out
    for name in suite_names():
        assert f"suite {name}:" in text
    for sid in all_scenarios():
        assert f"  {sid}  " in text


def test_board_scenario_and_env_selection_refuses_unknown_names():
    assert [sc.id for sc in leaderboard.select_scenarios("smoke", ["td-smoke"])] == ["td-smoke"]
    assert [sc.id for sc in leaderboard.select_scenarios("smoke", envs=["pitch_stand_v0"])] == [
        "pitch-smoke"
    ]
    with pytest.raises(ValueError, match="no scenarios \\['nope'\\]"):
        leaderboard.select_scenarios("smoke", ["nope"])
    with pytest.raises(ValueError, match="matches both"):
        leaderboard.select_scenarios("smoke", ["td-smoke"], ["pitch_stand_v0"])


def quad_episode(success, crashed, dt=0.02):
    n = len(success)
    return Episode(
        0,
        n,
        {
            "is_success": np.asarray(success, float),
            "crashed": np.r_[np.zeros(n - 1), float(crashed)],
            "position_error": np.full(n, 0.1),
            "time": dt * np.arange(1, n + 1),
            "reward": -np.ones(n),
        },
    )


def test_quadrotor_success_is_the_criterion_held_not_touched_once():
    # a hover that passes the target and crashes at step 40: a success before (max of is_success)
    crash = quad_episode([0] * 10 + [1] * 20 + [0] * 10, crashed=True)
    assert quadrotor_wind(crash, {"task": "hover"})["success_rate"] == 0.0
    held = quad_episode([0] * 50 + [1] * 50, crashed=False)  # the last 1 s (50 steps) within
    assert quadrotor_wind(held, {"task": "hover"})["success_rate"] == 1.0
    short = quad_episode([0] * 51 + [1] * 49, crashed=False)  # 0.98 s: not held long enough
    assert quadrotor_wind(short, {"task": "waypoint"})["success_rate"] == 0.0
    hover = quadrotor_wind(held, {"task": "hover"})
    assert "landing_error_m" not in hover and hover["final_error_m"] == pytest.approx(0.1)
    landed = quad_episode([0] * 30 + [1], crashed=False)
    ship = quadrotor_wind(landed, {"task": "ship_landing"})
    assert ship["success_rate"] == 1.0 and "landing_error_m" in ship


def test_random_does_not_succeed_at_hover(tmp_path):
    res = run.run("quadrotor-smoke", "random", tmp_path / "q.json", workers=1, progress=False)
    assert res["summary"]["success_rate"] == 0.0  # it was 1.0 (touching the target once)
    assert "landing_error_m" not in res["summary"]


def test_the_board_skips_a_forged_runs_file_that_does_not_reproduce(tmp_path):
    kw = dict(workers=1, progress=False, scenarios=["gp-smoke"])
    first = leaderboard.build("smoke", ["random"], tmp_path, **kw)
    assert first["rows"][0]["git_commits"] == [provenance.git_commit()]
    (path,) = (tmp_path / "runs").glob("*.json")
    data = json.loads(path.read_text())
    data["episodes"][0]["metrics"]["mean_mapping_error"] = 0.01  # in range, better than any
    path.write_text(json.dumps(data))
    board = leaderboard.build("smoke", ["random"], tmp_path, verify=1, **kw)
    assert board["rows"] == []
    (reason,) = board["header"]["skipped"]
    assert "random on gp-smoke" in reason and "does not reproduce" in reason


def test_every_suite_has_a_current_reference():
    """A suite whose scenarios change needs `python -m eval.leaderboard.reference --suite NAME`
    again."""
    from eval.leaderboard.suites import load_suite, suite_names
    from eval.metrics import primary

    refs = reference.load_references()
    for suite in suite_names():
        for sc in load_suite(suite):
            ref = refs[sc.id]
            assert ref["config"] == sc.config and ref["seeds"] == list(sc.seeds), sc.id
            assert ref["metric"] == primary(sc.env) and ref["random"] is not None, sc.id
            assert "+dirty" not in ref["git_commit"], sc.id


def test_a_partial_reference_replaces_only_its_scenarios_and_stamps_them():
    """``python -m eval.leaderboard.reference --suite NAME --scenarios ID``: the other scenarios
    keep the stored file's entries (and commit), the recomputed one records its own commit."""
    from eval.leaderboard.results import read_json
    from eval.leaderboard.suites import load_suite

    stored = read_json(reference.reference_path("smoke"), "reference file")
    ids = [sc.id for sc in load_suite("smoke")]
    redo = ids[1]
    new = {
        "format": reference.REFERENCE_FORMAT,
        "suite": "smoke",
        "git_commit": "abc1234",
        "hardware": "test",
        "versions": {"numpy": "0"},
        "command": "python -m eval.leaderboard.reference --suite smoke",
        "scenarios": {redo: {**stored["scenarios"][redo], "random": -1.0}},
    }
    out = reference.merged(stored, new)
    assert list(out["scenarios"]) == ids and out["git_commit"] == stored["git_commit"]
    assert out["scenarios"][redo]["random"] == -1.0
    assert out["scenarios"][redo]["git_commit"] == "abc1234"
    assert out["scenarios"][redo]["command"].endswith(f"--scenarios {redo}")
    for sid in ids:
        if sid != redo:
            assert out["scenarios"][sid] == stored["scenarios"][sid]
    with pytest.raises(ValueError, match="smoke"):
        reference.merged({**stored, "suite": "hard"}, new)
    with pytest.raises(ValueError, match="not in suite"):
        reference.compute("smoke", "/nonexistent", only=["td-fig4-4"])
