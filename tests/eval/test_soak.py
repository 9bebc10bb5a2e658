"""A short soak (``eval.perf.soak``) under ``make test``: tens of thousands of checked steps in
total, every soak setting, random actions and the analytic baselines, no problem allowed.

``python -m eval.perf.soak`` runs the long version (see its docstring and the README's Reliability
section).
"""

from __future__ import annotations

import json

import pytest

from eval.perf import soak

# steps per (setting, policy), sized for about 40 s on one core of the development machine
STEPS = {
    "td-quadrotor-airwake": 2_500,
    "proximity-gusts": 4_000,
    "pitch-strong-wind": 4_000,
    "qw-ship-airwake": 5_000,
    "qw-proximity-downwash": 5_000,
    "qw-vrs-descent": 5_000,
}
# gp_coverage_v0 runs at 25-50 steps/s in these settings once the window is full: random actions
# only, 110 steps (the window fills in 98; gp-quadrotor-airwake ends an episode at 96)
GP_STEPS = {"gp-largest-window": 110, "gp-quadrotor-airwake": 110}
# the baselines of this test (a new baseline joins the long soak, not this budget)
POLICIES = [
    "random",
    "lawnmower",
    "physics_inspired",
    "potential_field",
    "pitch_fl",
    "fl_nominal",
    "fl_true_wind",
    "fl_estimated_wind",
    "attitude_pid",
    "descent",
]


def _describe(report):
    return "\n".join(
        [soak.format_table(report)]
        + [
            f"{r['setting']} / {r['policy']}: {ex}"
            for r in report["runs"]
            for ex in r.get("problem_examples", [])
        ]
    )


@pytest.fixture(scope="module")
def report():
    main = soak.run_soak(STEPS, policies=POLICIES, seed=0, progress=False)
    gp = soak.run_soak(GP_STEPS, policies=["random"], seed=0, progress=False)
    main["runs"] += gp["runs"]
    main["problems"] += gp["problems"]
    return main


@pytest.mark.slow
def test_short_soak_has_no_problems(report):
    assert report["problems"] == 0, _describe(report)
    ran = [r for r in report["runs"] if "skipped" not in r]
    assert sum(r["steps"] for r in ran) >= 30_000
    assert {r["setting"] for r in ran} == set(soak.SETTINGS)
    assert {r["env"] for r in ran} == {e for e, _, _ in soak.SETTINGS.values()}
    for r in ran:
        assert r["steps"] == {**STEPS, **GP_STEPS}[r["setting"]], r
        assert r["rss_end_mb"] >= r["rss_start_mb"] > 0
    # every setting also ran under at least one analytic baseline (the GP ones excepted here)
    for name in STEPS:
        assert any(r["setting"] == name and r["policy"] != "random" for r in ran), name
    # episodes did end and restart
    assert all(r["episodes"] >= 1 for r in ran if not r["env"].startswith("gp_coverage")), (
        _describe(report)
    )
    json.dumps(report)  # the report is JSON-ready


def test_the_checks_catch_bad_values():
    """The per-step checks flag non-finite and out-of-space values and memory growth."""
    import numpy as np

    import marl_sampling

    env = marl_sampling.make("quadrotor_wind_v0")
    check = soak._Checker(env, parallel=False)
    env.reset(seed=0)
    check.observations(np.full(22, np.nan, np.float32))
    check.observations(np.full(22, 11.0, np.float32))
    check.rewards(float("inf"))
    check.infos({"a": {"b": np.array([1.0, np.nan])}})
    check.flags(np.float64(1.0), False)
    assert check.kinds == {
        "non_finite_observation": 1,
        "observation_outside_space": 1,
        "non_finite_reward": 1,
        "non_finite_info": 1,
        "non_bool_termination": 1,
    }
    assert soak.memory_grew(100.0, 100.0 + soak.RSS_TOLERANCE_MB + 11.0)
    assert not soak.memory_grew(100.0, 150.0)


def test_cli_writes_a_report(tmp_path, capsys):
    out = tmp_path / "soak.json"
    rc = soak.main(
        ["--steps", "50", "--envs", "pitch_stand_v0", "--out", str(out), "--no-progress"]
    )
    assert rc == 0
    data = json.loads(out.read_text())
    assert [r["policy"] for r in data["runs"]] == ["random", "pitch_fl"]
    assert "pitch-strong-wind" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        soak.main(["--envs", "nope_v0", "--out", str(out)])


def test_steps_per_env_shares_the_budget():
    plan = soak.plan_runs(envs=["quadrotor_wind_v0", "pitch_stand_v0"], steps_per_env=1001)
    per_env = {}
    for name, _, n in plan:
        per_env.setdefault(soak.SETTINGS[name][0], []).append(n)
    assert len(per_env["quadrotor_wind_v0"]) > 3
    # only runs that run share it (attitude_pid declines the rotor-action settings)
    assert ("qw-ship-airwake", "attitude_pid") not in [(n, p) for n, p, _ in plan]
    assert ("qw-vrs-descent", "attitude_pid") in [(n, p) for n, p, _ in plan]
    for env_id, counts in per_env.items():
        assert len(set(counts)) == 1, (env_id, counts)  # shared evenly
        assert 1001 <= sum(counts) < 1001 + len(counts), (env_id, counts)  # rounded up


@pytest.mark.slow
def test_parallel_workers_give_the_serial_report(tmp_path):
    """Two worker processes run the same steps and find the same (no) problems as one."""
    kw = dict(envs=["pitch_stand_v0"], steps=60, seed=3, progress=False)
    serial = soak.run_soak(**kw)
    parallel = soak.run_soak(**kw, workers=2)
    assert parallel["workers"] == 2
    for a, b in zip(serial["runs"], parallel["runs"], strict=True):
        assert (a["setting"], a["policy"], a["steps"], a["episodes"], a["problems"]) == (
            b["setting"],
            b["policy"],
            b["steps"],
            b["episodes"],
            b["problems"],
        )
    with pytest.raises(SystemExit):
        soak.main(["--workers", "0", "--out", str(tmp_path / "x.json")])


@pytest.mark.slow
def test_resume_keeps_finished_runs(tmp_path):
    """The report is written after every run; --resume reruns only what is missing."""
    out = tmp_path / "soak.json"
    args = ["--steps", "40", "--envs", "pitch_stand_v0", "--out", str(out), "--no-progress"]
    assert soak.main([*args, "--policies", "random"]) == 0
    first = json.loads(out.read_text())
    assert [r["policy"] for r in first["runs"]] == ["random"]
    assert soak.main([*args, "--resume"]) == 0
    second = json.loads(out.read_text())
    assert second["resumed_runs"] == 1
    assert [r["policy"] for r in second["runs"]] == ["random", "pitch_fl"]
    assert second["runs"][0] == first["runs"][0]  # kept, not rerun
    assert soak.main([*args, "--resume", "--seed", "1"]) == 0  # another seed: all rerun
    assert json.loads(out.read_text())["resumed_runs"] == 0


@pytest.mark.slow
def test_chunks_split_a_run_and_resume_one_by_one(tmp_path):
    """--chunk-steps: each run becomes chunks of fresh envs with their own episode seeds, each
    saved as it finishes; --resume reruns only the missing chunks; the table merges them."""
    plan = [("pitch-strong-wind", "random", 25)]
    jobs = soak.split_chunks(plan, 10)
    assert [(j[3], j[4], j[5]) for j in jobs] == [(0, 3, 10), (1, 3, 10), (2, 3, 5)]
    assert soak.split_chunks(plan) == [("pitch-strong-wind", "random", 25, 0, 1, 25)]

    out = tmp_path / "soak.json"
    args = ["--steps", "25", "--settings", "pitch-strong-wind", "--policies", "random"]
    args += ["--out", str(out), "--no-progress", "--chunk-steps", "10"]
    assert soak.main(args) == 0
    first = json.loads(out.read_text())
    assert [(r["chunk"], r["steps"]) for r in first["runs"]] == [(0, 10), (1, 10), (2, 5)]
    assert all(r["planned_steps"] == 25 and r["chunks"] == 3 for r in first["runs"])
    assert first["runs"][0]["git_commit"] and first["chunk_steps"] == 10
    # chunk 0 is the start of the unchunked run: same episodes, same seeds
    whole = soak.soak_run("pitch-strong-wind", "random", 10, seed=0)
    assert whole["episodes"] == first["runs"][0]["episodes"]
    merged = soak.merged_runs(first)
    assert len(merged) == 1 and merged[0]["steps"] == 25 and merged[0]["chunks_done"] == 3

    # a stop after the first chunk: --resume runs only chunks 1 and 2
    partial = dict(first, runs=first["runs"][:1])
    out.write_text(json.dumps(partial))
    assert soak.main([*args, "--resume"]) == 0
    again = json.loads(out.read_text())
    assert again["resumed_runs"] == 1
    assert again["runs"][0] == first["runs"][0]
    assert [r["chunk"] for r in again["runs"]] == [0, 1, 2]
    # chunks are keyed by their chunking: another chunk size reruns everything
    assert soak.main([*args[:-1], "5", "--resume"]) == 0
    assert json.loads(out.read_text())["resumed_runs"] == 0
    with pytest.raises(SystemExit):
        soak.main([*args[:-1], "0"])


def test_table_merges_chunks_and_marks_them():
    run = {
        "setting": "s",
        "env": "e",
        "policy": "p",
        "steps": 10,
        "episodes": 1,
        "seconds": 2.0,
        "rss_start_mb": 100.0,
        "rss_end_mb": 101.0,
        "problems": 0,
        "problem_kinds": {},
        "chunks": 4,
    }
    other = dict(run, rss_start_mb=90.0, rss_end_mb=120.0, problems=1, problem_kinds={"x": 1})
    table = soak.format_table({"runs": [run, other]})
    row = table.splitlines()[2].split(" | ")
    assert [c.strip() for c in row] == ["s", "e", "p", "20", "5", "90", "120", "2/4", "1 (x x1)"]
    unchunked = soak.format_table({"runs": [dict(run, chunks=1)]})
    assert "chunks" not in unchunked.splitlines()[0]


def test_summary_prints_the_readme_table(tmp_path, capsys):
    base = {
        "env": "pitch_stand_v0",
        "episodes": 2,
        "seconds": 1.0,
        "rss_start_mb": 100.0,
        "rss_end_mb": 100.5,
        "rss_now_start_mb": 90.0,
        "rss_now_end_mb": 91.0,
        "problems": 0,
        "problem_kinds": {},
        "commit": "abc1234",  # the key of reports written before eval.provenance was shared
    }
    a = {"runs": [dict(base, setting="s1", policy="random", steps=10, chunk=0, chunks=2)]}
    b = {
        "runs": [
            dict(base, setting="s1", policy="random", steps=30, chunk=1, chunks=2, seconds=3.0),
            dict(
                base, setting="s1", policy="pitch_fl", steps=5, rss_end_mb=103.0, git_commit="f00"
            ),
            {"setting": "s1", "env": "pitch_stand_v0", "policy": "x", "skipped": "declines"},
        ]
    }
    for name, rep in (("a.json", a), ("b.json", b)):
        (tmp_path / name).write_text(json.dumps(rep))
    assert soak.main(["--summary", str(tmp_path / "a.json"), str(tmp_path / "b.json")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[2] == "| s1 | pitch_stand_v0 | 45 (6) | 0 | random 10, pitch_fl 5 |"
    assert "pitch_stand_v0 45" in out[4] and "peak 3.0 MB" in out[4] and "current 1.0" in out[4]
    assert "Commits: abc1234, f00." in out[4]
    with pytest.raises(SystemExit):
        soak.main(["--summary", str(tmp_path / "missing.json")])


def test_an_env_that_is_kept_alive_is_a_problem(monkeypatch):
    """``env_not_freed``: a reference kept after the run (here a module-level list standing in
    for a class-level cache) is reported; without it the same run is clean."""
    import marl_sampling

    kept = []
    make = marl_sampling.make

    def make_and_keep(env_id, **config):
        env = make(env_id, **config)
        kept.append(env)
        return env

    clean = soak.soak_run("pitch-strong-wind", "random", 20)
    assert clean["problems"] == 0
    monkeypatch.setattr(marl_sampling, "make", make_and_keep)
    leaky = soak.soak_run("pitch-strong-wind", "random", 20)
    assert leaky["problem_kinds"] == {"env_not_freed": 1}
    assert leaky["problems"] == 1 and leaky["problem_examples"][0]["kind"] == "env_not_freed"
