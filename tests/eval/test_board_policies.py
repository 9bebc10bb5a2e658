"""Issue 17, policy loading and code policies: each test reproduces one finding of the issue and
fails on the code before it (a FIFO blocked, /dev/zero was read until memory ran out, paths out of
the directory were loaded, malformed manifests gave tracebacks, shapes broadcast silently,
``module:callable`` ran without asking, a crash in a policy stopped the runner)."""

import json
import os
import pathlib
import signal

import numba
import numpy as np
import pytest

import marl_sampling
from eval.leaderboard import board as leaderboard
from eval.leaderboard import run
from eval.leaderboard.policies import (
    MAX_MANIFEST_BYTES,
    PolicyLoadError,
    load_policy_dir,
    make_policy,
)
from eval.leaderboard.sandbox import (
    Limits,
    SandboxedPolicy,
    SandboxError,
    _child_environment,
    _describe_spaces,
    bwrap,
)
from eval.leaderboard.sandbox_worker import _SpacesEnv
from tests.eval.test_eval import write_mlp_dir

SMOKE = "td-smoke"
ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture
def env():
    return marl_sampling.make("target_detection_v0", n_vehicles=4, horizon=300)


@pytest.fixture
def alarm():
    """Fail (instead of hanging the suite) if a load blocks for 30 s."""

    def hang(*_):
        raise AssertionError("policy loading blocked")

    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(30)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


def manifest_of(path):
    return json.loads((path / "manifest.json").read_text())


def set_manifest(path, manifest):
    (path / "manifest.json").write_text(json.dumps(manifest))


def test_weights_as_a_fifo_is_refused_without_blocking(tmp_path, env, alarm):
    pol = tmp_path / "pol"
    write_mlp_dir(pol, env)
    (pol / "weights.safetensors").unlink()
    os.mkfifo(pol / "weights.safetensors")
    with pytest.raises(PolicyLoadError, match="not a regular file"):
        load_policy_dir(pol, env)


def test_weights_as_a_symlink_to_dev_zero_or_out_of_the_directory_is_refused(tmp_path, env):
    pol = tmp_path / "pol"
    write_mlp_dir(pol, env)
    outside = tmp_path / "outside.safetensors"
    (pol / "weights.safetensors").rename(outside)
    for target in ("/dev/zero", str(outside)):
        link = pol / "weights.safetensors"
        link.unlink(missing_ok=True)
        link.symlink_to(target)
        with pytest.raises(PolicyLoadError, match="symlink"):
            load_policy_dir(pol, env)


@pytest.mark.parametrize("weights", ["../outside.safetensors", "/tmp/outside.safetensors"])
def test_weights_outside_the_directory_are_refused(tmp_path, env, weights):
    pol = tmp_path / "pol"
    write_mlp_dir(pol, env)
    (pol / "weights.safetensors").rename(tmp_path / "outside.safetensors")
    manifest = manifest_of(pol)
    manifest["weights"] = weights.replace("/tmp", str(tmp_path))
    set_manifest(pol, manifest)
    with pytest.raises(PolicyLoadError, match="field weights: .*file name inside"):
        load_policy_dir(pol, env)


MALFORMED = {
    "no architecture": (lambda m: m.pop("architecture"), "field architecture"),
    "hidden an int": (lambda m: m["architecture"].update(hidden=8), "field architecture.hidden"),
    "hidden of 10^5 widths": (
        lambda m: m["architecture"].update(hidden=[8] * 10**5),
        "field architecture.hidden",
    ),
    "activation a list": (
        lambda m: m["architecture"].update(activation=["tanh"]),
        "field architecture.activation",
    ),
    "weights null": (lambda m: m.update(weights=None), "field weights"),
    "env_id an int": (lambda m: m.update(env_id=3), "field env_id"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_manifests_are_a_policy_load_error_naming_the_field(tmp_path, env, case):
    pol = tmp_path / "pol"
    write_mlp_dir(pol, env)
    manifest = manifest_of(pol)
    edit, field = MALFORMED[case]
    edit(manifest)
    set_manifest(pol, manifest)
    with pytest.raises(PolicyLoadError, match=field.replace(".", r"\.")):
        load_policy_dir(pol, env)


def test_weights_a_directory_deep_nesting_and_a_huge_manifest_are_refused(tmp_path, env):
    pol = tmp_path / "pol"
    write_mlp_dir(pol, env)
    manifest = manifest_of(pol)
    manifest["weights"] = "sub.safetensors"
    (pol / "sub.safetensors").mkdir()
    set_manifest(pol, manifest)
    with pytest.raises(PolicyLoadError, match="not a regular file"):
        load_policy_dir(pol, env)
    (pol / "manifest.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(PolicyLoadError, match="nested too deeply|must hold a JSON object"):
        load_policy_dir(pol, env)
    with open(pol / "manifest.json", "wb") as f:  # 200 MB, sparse: nothing is written
        f.truncate(200 << 20)
    with pytest.raises(PolicyLoadError, match=f"more than the cap of {MAX_MANIFEST_BYTES}"):
        load_policy_dir(pol, env)


def test_a_malformed_manifest_exits_2_from_the_cli(tmp_path, env, capsys):
    pol = tmp_path / "pol"
    write_mlp_dir(pol, env)
    manifest = manifest_of(pol)
    del manifest["architecture"]
    set_manifest(pol, manifest)
    argv = ["--scenario", SMOKE, "--policy", f"policy:{pol}", "--out", str(tmp_path / "r.json")]
    assert run.main([*argv, "--quiet"]) == 2
    assert "field architecture" in capsys.readouterr().err
    assert not (tmp_path / "r.json").exists()


def rewrite_arrays(pol, edit):
    from safetensors.numpy import load_file, save_file

    arrays = load_file(str(pol / "weights.safetensors"))
    edit(arrays)
    save_file(arrays, str(pol / "weights.safetensors"))


SHAPES = {
    "1-D weight": (lambda a: a.update({"pi.0.weight": a["pi.0.weight"].ravel()}), "pi.0.weight"),
    "3-D weight": (lambda a: a.update({"pi.1.weight": a["pi.1.weight"][None]}), "pi.1.weight"),
    "bias of shape (1,)": (lambda a: a.update({"pi.0.bias": np.zeros(1, np.float32)}), "pi.0.bias"),
    "obs.std (1,) = -1": (lambda a: a.update({"obs.std": -np.ones(1, np.float32)}), "obs.std"),
    "obs.std negative": (lambda a: a.update({"obs.std": -np.ones(135, np.float32)}), "obs.std"),
    "integer weight": (
        lambda a: a.update({"pi.1.bias": np.zeros(2, np.int32)}),
        "pi.1.bias is int32",
    ),
    "an extra array": (lambda a: a.update({"payload": np.zeros(3, np.float32)}), "payload"),
}


@pytest.mark.parametrize("case", sorted(SHAPES))
def test_array_shapes_are_checked_exactly(tmp_path, env, case):
    pol = tmp_path / "pol"
    write_mlp_dir(pol, env)
    edit, name = SHAPES[case]
    rewrite_arrays(pol, edit)
    with pytest.raises(PolicyLoadError, match=name.replace(".", r"\.")):
        load_policy_dir(pol, env)


# --------------------------------------------------------------------------- code policies


def test_code_policies_are_refused_without_allow_code(tmp_path, monkeypatch, capsys):
    marker = tmp_path / "ran"
    (tmp_path / "planted.py").write_text(f"open({str(marker)!r}, 'w').close()\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "r.json"
    assert run.main(["--scenario", SMOKE, "--policy", "planted:make", "--out", str(out)]) == 2
    assert "--allow-code" in capsys.readouterr().err
    assert not marker.exists()  # the module was never imported
    env = marl_sampling.make("target_detection_v0", n_vehicles=4)
    with pytest.raises(PolicyLoadError, match="arbitrary code"):
        make_policy("planted:make", env)
    assert not marker.exists()
    # with the opt-in, a callable that is no policy factory is a load error, not a traceback
    argv = ["--scenario", SMOKE, "--policy", "os:system", "--out", str(out), "--allow-code"]
    assert run.main(argv) == 2
    assert "raised TypeError" in capsys.readouterr().err


def test_help_says_allow_code_runs_arbitrary_code():
    import contextlib
    import io

    text = io.StringIO()
    with contextlib.redirect_stdout(text), pytest.raises(SystemExit):
        run.main(["--help"])
    assert "ARBITRARY CODE" in text.getvalue() and "--allow-code" in text.getvalue()


class Flaky:
    """A policy that misbehaves at step ``at``: ``mode`` crash, hang, nan, exit."""

    privileged = False

    def __init__(self, env, mode, at=5):
        self.env, self.mode, self.at, self.k = env, mode, at, 0

    def reset(self, seed=None):
        self.k = 0

    def act(self, obs):
        self.k += 1
        if self.k >= self.at:
            if self.mode == "crash":
                raise RuntimeError("policy bug at step 5")
            if self.mode == "hang":
                import time

                time.sleep(60)
            if self.mode == "exit":
                os._exit(3)
            if self.mode == "hog":
                np.empty(8 << 30, np.uint8)  # 8 GiB of address space, never touched
            if self.mode == "spin":
                while True:
                    pass
            if self.mode == "nan":
                return {a: np.full(2, np.nan, np.float32) for a in obs}
        return {a: np.zeros(2, np.float32) for a in obs}


def crashing(env):
    return Flaky(env, "crash")


def hanging(env):
    return Flaky(env, "hang")


def nan_actions(env):
    return Flaky(env, "nan")


def exiting(env):
    return Flaky(env, "exit")


def hogging(env):
    return Flaky(env, "hog")


def spinning(env):
    return Flaky(env, "spin")


def crashing_at_once(env):
    return Flaky(env, "crash", at=1)


def target_detection_only(env):
    if not hasattr(env, "possible_agents") or env.metadata["name"] != "target_detection_v0":
        raise ValueError("this policy flies target_detection_v0 only")
    return Flaky(env, "none")


def failure_details(out):
    """The details that the runner logged beside result file ``out``, one per failure."""
    lines = (out.parent / f"{out.name}.failures.log").read_text().splitlines()
    return [json.loads(line)["detail"] for line in lines]


@pytest.mark.parametrize(
    "factory, category, reason",
    [
        ("crashing", "crash", "RuntimeError: policy bug at step 5"),
        ("hanging", "timeout", "more than 2 s in act"),
        ("nan_actions", "bad action", "action of quad_0 holds NaN"),
        ("exiting", "crash", "exit code 3"),
    ],
)
def test_a_sandboxed_policy_failure_fails_its_episodes_not_the_runner(
    tmp_path, factory, category, reason
):
    out = tmp_path / "r.json"
    limits = Limits(act_s=2.0)
    spec = f"tests.eval.test_board_policies:{factory}"
    # the check (one action) passes; the failure comes at step 5 of each episode
    res = run.run(SMOKE, spec, out, workers=1, progress=False, allow_code=True, sandbox=limits)
    assert res["failures"] == 2 and res["summary"] == {}
    for ep in json.loads(out.read_text())["episodes"]:
        assert ep["failure"] == category and ep["metrics"] == {} and ep["steps"] == 4
    details = failure_details(out)
    assert len(details) == 2 and all(reason in d for d in details)


@pytest.mark.parametrize(
    "factory, limits, category, reason",
    [
        ("hogging", Limits(memory_mb=3072), "memory", "MemoryError"),
        ("spinning", Limits(cpu_s=6, act_s=120), "cpu time", "signal SIGXCPU"),
        ("crashing_at_once", Limits(), "crash", "RuntimeError: policy bug"),
    ],
)
def test_the_sandbox_limits_memory_and_cpu_time(tmp_path, factory, limits, category, reason):
    out = tmp_path / "r.json"
    spec = f"tests.eval.test_board_policies:{factory}"
    res = run.run(
        SMOKE, spec, out, workers=1, progress=False, allow_code=True, sandbox=limits, episodes=1
    )
    (ep,) = res["episodes"]
    assert ep["failure"] == category and res["failures"] == 1
    assert reason in failure_details(out)[0]


def test_a_sandboxed_episode_equals_the_unsandboxed_one(tmp_path):
    a = run.run(SMOKE, "random", tmp_path / "a.json", workers=1, progress=False, sandbox=Limits())
    b = run.run(SMOKE, "random", tmp_path / "b.json", workers=1, progress=False)
    assert a["episodes"] == b["episodes"] and a["failures"] == 0


SHIPPED = f"policy:{ROOT / 'policies' / 'td_ippo_bc'}"


@pytest.mark.slow  # a sandbox: seconds
@pytest.mark.parametrize(
    "mode",
    [
        "process",
        pytest.param("bwrap", marks=pytest.mark.skipif(bwrap() is None, reason="no bwrap")),
    ],
)
def test_a_policy_directorys_episodes_played_at_once_equal_the_unsandboxed_ones(tmp_path, mode):
    limits = Limits(isolation=mode)
    kw = {"workers": 1, "progress": False, "episodes": 3}
    a = run.run(SMOKE, SHIPPED, tmp_path / "a.json", sandbox=limits, **kw)
    b = run.run(SMOKE, SHIPPED, tmp_path / "b.json", **kw)
    assert a["failures"] == 0 and len(a["episodes"]) == 3
    assert a["episodes"] == b["episodes"]


def test_lanes_that_fail_are_played_again_one_episode_each(tmp_path, monkeypatch):
    played = []

    def failing(envs, policy, seeds):
        played.append(list(seeds))
        raise SandboxError("crash", "a lane failed")

    monkeypatch.setattr(run, "rollout_lanes", failing)
    kw = {"workers": 1, "progress": False, "episodes": 2}
    a = run.run(SMOKE, SHIPPED, tmp_path / "a.json", sandbox=Limits(isolation="process"), **kw)
    b = run.run(SMOKE, SHIPPED, tmp_path / "b.json", **kw)
    assert played == [[0, 1]] and a["failures"] == 0 and a["episodes"] == b["episodes"]


def test_the_workers_stand_in_env_has_the_envs_spaces_and_the_same_policy(env):
    spec = SHIPPED.partition(":")[2]
    stand_in = _SpacesEnv(_describe_spaces(env, "target_detection_v0"))
    assert stand_in.possible_agents == env.possible_agents
    for a in env.possible_agents:
        pairs = [(stand_in.observation_space(a), env.observation_space(a)),
                 (stand_in.action_space(a), env.action_space(a))]  # fmt: skip
        for got, want in pairs:
            assert (got.shape, got.dtype) == (want.shape, want.dtype)
            assert np.array_equal(got.low, want.low) and np.array_equal(got.high, want.high)
    obs, _ = env.reset(seed=3)
    here, there = load_policy_dir(spec, env), load_policy_dir(spec, stand_in)
    here.reset(3)
    there.reset(3)
    got, want = there.act(obs), here.act(obs)
    assert all(np.array_equal(got[a], want[a]) for a in env.possible_agents)


def _mapped_files(pid: int) -> set[str]:
    with open(f"/proc/{pid}/maps") as f:
        return {line.split()[-1] for line in f if len(line.split()) > 5}


@pytest.mark.parametrize("spec", [SHIPPED, "lawnmower"])
def test_a_policy_directorys_worker_loads_no_env_numba_or_baselines(spec, env):
    """A policy directory's worker (``sandbox_worker.serve``) maps none of numba's, llvmlite's or
    scipy's libraries (the envs and the baselines import them), so its start stays short; a
    baseline's worker builds the env and loads them (the check can see them)."""
    config = {"n_vehicles": 4, "horizon": 300}
    worker = SandboxedPolicy(
        spec, "target_detection_v0", config, Limits(isolation="process"), env=env
    )
    try:
        worker.reset(0)
        heavy = {p for p in _mapped_files(worker._python_pid())
                 if any(f"/{lib}/" in p for lib in ("numba", "llvmlite", "scipy"))}  # fmt: skip
    finally:
        worker.close()
    assert (heavy == set()) == (spec == SHIPPED), sorted(heavy)[:3]


def test_the_worker_keeps_numbas_thread_count_so_its_cache_hits():
    child = _child_environment("/tmp")
    assert child["NUMBA_NUM_THREADS"] == str(numba.config.NUMBA_NUM_THREADS)
    assert child["OMP_NUM_THREADS"] == child["OPENBLAS_NUM_THREADS"] == "1"


def test_a_bad_submission_or_a_partial_code_policy_does_not_abort_the_board(tmp_path, env):
    bad = tmp_path / "bad"
    write_mlp_dir(bad, env)
    manifest = manifest_of(bad)
    del manifest["architecture"]  # a KeyError that stopped the board before
    set_manifest(bad, manifest)
    policies = ["random", f"policy:{bad}", "tests.eval.test_board_policies:target_detection_only"]
    board = leaderboard.build(
        "smoke",
        policies,
        tmp_path / "board",
        workers=1,
        progress=False,
        scenarios=["td-smoke", "gp-smoke"],
        allow_code=True,
    )
    assert (tmp_path / "board" / "leaderboard.json").exists()
    got = {(r["scenario"], r["policy"]) for r in board["rows"] if r["primary"]}
    assert got == {
        ("td-smoke", "random"),
        ("gp-smoke", "random"),
        ("td-smoke", "tests.eval.test_board_policies:target_detection_only"),
    }
    skipped = "\n".join(board["header"]["skipped"])
    assert f"policy:{bad} on td-smoke" in skipped and "field architecture" in skipped
    # the words of code are kept out of the board, for the host only
    assert "target_detection_only on gp-smoke: PolicyLoadError (see private/)" in skipped
    assert "flies target_detection_v0" not in skipped
    private = "\n".join(json.loads((tmp_path / "board/private/skipped.json").read_text()))
    assert "target_detection_only on gp-smoke" in private and "flies target_detection_v0" in private
