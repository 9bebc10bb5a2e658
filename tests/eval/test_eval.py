"""The leaderboard pipeline: suites, runner (parallel, resume), safe policy loading, leaderboard."""

import json
import pickle
import subprocess
import sys

import numpy as np
import pytest

import marl_sampling
from eval.leaderboard import board as leaderboard
from eval.leaderboard import run, stats
from eval.leaderboard.policies import PolicyLoadError, load_policy_dir, make_policy
from eval.leaderboard.suites import all_scenarios, load_suite, read_seeds_file, suite_names
from marl_sampling import registry

SMOKE = "td-smoke"


def test_suites_load_and_name_the_published_scenarios():
    assert {"smoke", "dissertation", "windy", "hard"} <= set(suite_names())
    scenarios = all_scenarios()
    assert "td-fig4-4" in scenarios
    for sc in scenarios.values():
        assert sc.env in marl_sampling.registered_envs()
        assert len(sc.seeds) == sc.episodes
        marl_sampling.make(sc.env, **sc.config)  # every published config constructs
    smoke_envs = {sc.env for sc in load_suite("smoke")}
    # smoke covers every env, in its newest version (registry.current_envs)
    assert smoke_envs == set(registry.current_envs())


def test_runner_writes_a_versioned_file_and_resumes(tmp_path, monkeypatch):
    out = tmp_path / "r.json"
    res = run.run(SMOKE, "random", out, workers=1, progress=False)
    data = json.loads(out.read_text())
    assert data["schema_version"] == run.SCHEMA_VERSION
    assert data["scenario"] == SMOKE and data["policy"] == "random" and not data["privileged"]
    assert [e["seed"] for e in data["episodes"]] == [0, 1]
    for e in data["episodes"]:
        assert set(e["metrics"]) == {
            "captures_per_1000_steps",
            "false_declarations_per_1000_steps",
            "coverage_fraction",
        }
        assert len(e["curves"]["coverage"]) == len(e["curves"]["step"])
        assert e["curves"]["step"][-1] == e["steps"]
    assert res["summary"]["coverage_fraction"] == pytest.approx(
        np.mean([e["metrics"]["coverage_fraction"] for e in data["episodes"]])
    )
    calls = []
    monkeypatch.setattr(run, "run_episode", lambda *a: calls.append(a))
    again = run.run(SMOKE, "random", out, workers=1, progress=False)  # nothing left to run
    assert calls == [] and again["episodes"] == data["episodes"]


def test_parallel_and_serial_runs_agree(tmp_path):
    a = run.run(SMOKE, "physics_inspired", tmp_path / "a.json", workers=1, progress=False)
    b = run.run(SMOKE, "physics_inspired", tmp_path / "b.json", workers=2, progress=False)
    assert a["episodes"] == b["episodes"]


def test_seeds_file_and_bad_inputs_exit_2(tmp_path):
    seeds = tmp_path / "seeds.json"
    seeds.write_text(json.dumps({SMOKE: [7]}))
    assert read_seeds_file(seeds, SMOKE) == (7,)
    out = tmp_path / "s.json"
    assert (
        run.main(
            [
                "--scenario",
                SMOKE,
                "--policy",
                "random",
                "--out",
                str(out),
                "--seeds-file",
                str(seeds),
                "--quiet",
            ]
        )
        == 0
    )
    assert [e["seed"] for e in json.loads(out.read_text())["episodes"]] == [7]
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 'x']")
    cases = [
        ["--scenario", "no-such-scenario", "--policy", "random"],
        ["--scenario", SMOKE, "--policy", "no_such_policy"],
        ["--scenario", SMOKE, "--policy", "random", "--seeds-file", str(bad)],
        ["--scenario", SMOKE, "--policy", "lawnmower"],  # out holds another policy's results
    ]
    for argv in cases:
        before = out.read_text()
        assert run.main([*argv, "--out", str(out), "--quiet"]) == 2
        assert out.read_text() == before  # nothing half-written
    other = tmp_path / "old.json"
    other.write_text(json.dumps({"schema_version": 0, "scenario": SMOKE, "policy": "random"}))
    assert (
        run.main(["--scenario", SMOKE, "--policy", "random", "--out", str(other), "--quiet"]) == 2
    )


def write_mlp_dir(path, env, hidden=(8,), seed=0):
    from safetensors.numpy import save_file

    agent = env.possible_agents[0]
    obs_dim = env.observation_space(agent).shape[0]
    act_dim = env.action_space(agent).shape[0]
    rng = np.random.default_rng(seed)
    sizes = [obs_dim, *hidden, act_dim]
    arrays = {}
    for i in range(len(sizes) - 1):
        arrays[f"pi.{i}.weight"] = rng.normal(0, 0.3, (sizes[i + 1], sizes[i])).astype(np.float32)
        arrays[f"pi.{i}.bias"] = np.zeros(sizes[i + 1], np.float32)
    path.mkdir(parents=True, exist_ok=True)
    save_file(arrays, str(path / "weights.safetensors"))
    manifest = {
        "format": "marl_sampling-policy",
        "version": 1,
        "env_id": env.metadata["name"],
        "architecture": {"type": "mlp", "hidden": list(hidden), "activation": "tanh"},
        "weights": "weights.safetensors",
    }
    (path / "manifest.json").write_text(json.dumps(manifest))
    return arrays


def test_a_safetensors_policy_directory_runs(tmp_path):
    env = marl_sampling.make("target_detection_v0", n_vehicles=4, horizon=300)
    arrays = write_mlp_dir(tmp_path / "pol", env)
    policy = make_policy(f"policy:{tmp_path / 'pol'}", env)
    obs, _ = env.reset(seed=0)
    acts = policy.act(obs)
    x = obs["quad_0"].astype(np.float64)
    h = np.tanh(arrays["pi.0.weight"].astype(np.float64) @ x)
    expect = np.clip(arrays["pi.1.weight"].astype(np.float64) @ h, -1, 1)
    np.testing.assert_allclose(acts["quad_0"], expect, rtol=1e-5, atol=1e-6)
    res = run.run(
        SMOKE, f"policy:{tmp_path / 'pol'}", tmp_path / "p.json", workers=1, progress=False
    )
    assert len(res["episodes"]) == 2


class Payload:
    """Unpickling this creates a marker file: proof that code ran."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_a_pickle_payload_is_refused_and_runs_nothing(tmp_path):
    env = marl_sampling.make("target_detection_v0", n_vehicles=4)
    write_mlp_dir(tmp_path / "evil", env)
    marker = tmp_path / "pwned"
    (tmp_path / "evil" / "weights.safetensors").write_bytes(pickle.dumps(Payload(str(marker))))
    with pytest.raises(PolicyLoadError, match="not a safetensors file"):
        load_policy_dir(tmp_path / "evil", env)
    assert not marker.exists()
    manifest = json.loads((tmp_path / "evil" / "manifest.json").read_text())
    manifest["weights"] = "weights.pt"
    (tmp_path / "evil" / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(PolicyLoadError, match="only .safetensors"):
        load_policy_dir(tmp_path / "evil", env)
    cli = subprocess.run(
        [
            sys.executable,
            "-m",
            "eval.leaderboard.run",
            "--scenario",
            SMOKE,
            "--policy",
            f"policy:{tmp_path / 'evil'}",
            "--out",
            str(tmp_path / "x.json"),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert cli.returncode == 2 and "safetensors" in cli.stderr
    assert not marker.exists() and not (tmp_path / "x.json").exists()


def test_a_policy_for_another_env_is_refused(tmp_path):
    env = marl_sampling.make("target_detection_v0", n_vehicles=4)
    write_mlp_dir(tmp_path / "pol", env)
    small = marl_sampling.make("target_detection_v0", n_vehicles=4, crop=5)
    with pytest.raises(PolicyLoadError, match=r"pi.0.weight has shape \(8, 135\).*need \(8, 39\)"):
        load_policy_dir(tmp_path / "pol", small)


def test_leaderboard_is_deterministic_and_complete(tmp_path):
    policies = ["physics_inspired", "lawnmower", "random"]
    a = leaderboard.build("smoke", policies, tmp_path / "a", workers=1, progress=False)
    b = leaderboard.build("smoke", policies, tmp_path / "b", workers=1, progress=False)
    assert a["rows"] == b["rows"]
    for name in ("leaderboard.json", "leaderboard.csv", "LEADERBOARD.md", "marl_eval.json"):
        assert (tmp_path / "a" / name).exists()
    prim = [r for r in a["rows"] if r["primary"] and r["scenario"] == SMOKE]
    assert {r["policy"] for r in prim} == set(policies)
    for r in prim:
        assert r["ci_low"] <= r["iqm"] <= r["ci_high"]
    # td-smoke's reference is degenerate (random captures more than every analytic baseline):
    # no score rather than one that runs backwards (issue 17)
    assert all(r["normalised"] is None for r in prim)
    assert all("degenerate" in r["normalised_note"] for r in prim)
    gp = {
        r["policy"]: r["normalised"]
        for r in a["rows"]
        if r["primary"] and r["env"] == "gp_coverage_v1"
    }
    from eval.leaderboard.reference import load_references

    ref = load_references()["gp-smoke"]
    assert ref["best"]["policy"] == "stc_splay"  # not run here: the lawnmower scores below 1
    lawnmower = (ref["random"] - ref["baselines"]["lawnmower"]) / (
        ref["random"] - ref["best"]["iqm"]
    )
    assert gp["random"] == 0.0 and gp["lawnmower"] == pytest.approx(lawnmower)
    assert 0.9 < gp["lawnmower"] < 1.0
    md = (tmp_path / "a" / "LEADERBOARD.md").read_text()
    assert "| td-smoke | physics_inspired | captures_per_1000_steps |" in md
    exported = json.loads((tmp_path / "a" / "marl_eval.json").read_text())
    assert set(exported["target_detection_v0"][SMOKE]) == set(policies)
    assert a["header"]["plots"]


def test_team_reward_is_the_mean_per_agent_return():
    """rollout's team_reward sums to each agent's own return averaged over possible_agents, with
    agents that leave early (reached or crashed) counted for the steps they flew."""
    import baselines
    from eval.rollout import rollout

    env = marl_sampling.make("proximity_flight_v0", horizon=400)
    policy = baselines.make("potential_field", env)
    ep = rollout(env, policy, seed=3)
    returns = dict.fromkeys(env.possible_agents, 0.0)
    left = []
    obs, _ = env.reset(seed=3)
    policy.reset(3)
    while env.agents:
        before = list(env.agents)
        obs, rewards, *_ = env.step(policy.act(obs))
        for agent, r in rewards.items():
            returns[agent] += r
        left += [a for a in before if a not in env.agents]
    assert len(ep.curves["team_reward"]) == ep.steps
    assert ep.curves["team_reward"].sum() == pytest.approx(np.mean(list(returns.values())))
    assert len(set(returns.values())) == len(returns)  # each agent's own reward, not a copy
    assert left, "no agent finished early: the early-leaver case went untested"


def test_proximity_primary_metric_ranks_flying_to_the_goal_above_standing_still(tmp_path):
    """crash_rate, the old primary, ranked a policy that never moves first; the return does not."""
    from eval.metrics import primary

    assert primary("proximity_flight_v0") == "return"
    results = {
        p: run.run("proximity-smoke", p, tmp_path / f"{p}.json", workers=1, progress=False)
        for p in ("potential_field", "random")
    }

    class Still:
        def reset(self, seed):
            pass

        def act(self, obs):
            return {a: np.zeros(2, np.float32) for a in obs}

    from eval.rollout import rollout

    env = marl_sampling.make("proximity_flight_v0", horizon=150)
    still = rollout(env, Still(), seed=0)
    pf = [e["metrics"]["return"] for e in results["potential_field"]["episodes"]]
    rnd = [e["metrics"]["return"] for e in results["random"]["episodes"]]
    assert min(pf) > max(rnd)
    assert min(pf) > still.curves["team_reward"].sum()
    rows = [r for res in results.values() for r in leaderboard.rows_for(res)]
    leaderboard.normalise(rows)
    score = {r["policy"]: r["normalised"] for r in rows if r["primary"]}
    # the stored reference's ends (to rounding: the 6-DOF kernels' last bits move the returns)
    assert score == pytest.approx({"potential_field": 1.0, "random": 0.0}, abs=1e-9)


def test_resume_reruns_episodes_stored_without_the_primary_metric(tmp_path):
    out = tmp_path / "p.json"
    first = run.run("proximity-smoke", "random", out, workers=1, progress=False)
    data = json.loads(out.read_text())
    del data["episodes"][0]["metrics"]["return"]  # as an older runner wrote it
    out.write_text(json.dumps(data))
    again = run.run("proximity-smoke", "random", out, workers=1, progress=False)
    assert again["episodes"] == first["episodes"]


def test_bootstrap_intervals_ignore_the_global_rng_and_match_rliable_bootstrap():
    """rliable 1.2 resamples from NumPy's global generator whatever random_state it is given;
    the leaderboard's intervals must not depend on what the process drew before, and must be
    the intervals rliable's stratified bootstrap gives with the same draws."""
    import warnings

    from rliable import library as rly
    from rliable import metrics as rm

    class SeededStratifiedBootstrap(rly.StratifiedBootstrap):  # rliable's, own generator
        def update_indices(self):
            runs = self.generator.choice(self._num_items, self._args_shape, replace=True)
            return (runs, *self._strata_indices)

    for n in (1, 7, 10):
        values = np.random.default_rng(n).gamma(2.0, 1.0, size=n)
        saved = np.random.get_state()  # noqa: NPY002 - the legacy global state is what is tested
        try:
            np.random.seed(1)  # noqa: NPY002
            a = stats.interval_estimates(values)
            np.random.seed(2)  # noqa: NPY002
            np.random.rand(17)  # noqa: NPY002
            assert stats.interval_estimates(values) == a
        finally:
            np.random.set_state(saved)  # noqa: NPY002
        scores = values.reshape(-1, 1)

        def aggregate(x):
            return np.array([rm.aggregate_iqm(x), rm.aggregate_mean(x)])

        reference = SeededStratifiedBootstrap(
            scores, seed=np.random.default_rng(stats.BOOTSTRAP_SEED)
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ci = reference.conf_int(
                aggregate, reps=stats.BOOTSTRAP_REPS, size=0.95, method="percentile"
            )
        assert a["iqm"] == pytest.approx(rm.aggregate_iqm(scores))
        assert a["mean"] == pytest.approx(values.mean())
        assert (a["ci_low"], a["ci_high"]) == pytest.approx((ci[0, 0], ci[1, 0]), rel=1e-12)
        assert a["ci_low"] <= a["iqm"] <= a["ci_high"]
    with pytest.raises(ValueError, match="at least one"):
        stats.interval_estimates([])
