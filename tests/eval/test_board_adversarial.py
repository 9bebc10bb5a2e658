"""A stranger's attacks on ``eval.leaderboard.submit``, ``eval.leaderboard.run`` and the board, one
test (or more) per finding of an adversarial pass, each bounded in time and memory: code that runs
without opt-in (a ``json.py`` or an ``eval/`` in the working directory), results that follow a path
instead of contents, invalid submissions that still change the board, earlier submissions that
vanish, a policy's words (a private seed, a file's bytes) on the board, processes that outlive the
sandbox, a lost update between concurrent submits, a huge safetensors header, out-of-range seeds
and overflowing means, unescaped names and unchecked limits. Escapes are tried against both
sandboxes: bubblewrap (a boundary) and the process sandbox (limits only)."""

import hashlib
import json
import os
import pathlib
import signal
import socket
import struct
import subprocess
import sys
import time
import uuid

import numpy as np
import pytest

import marl_sampling
from eval.leaderboard import board as leaderboard
from eval.leaderboard import run, stats, submit
from eval.leaderboard.policies import PolicyLoadError, load_policy_dir
from eval.leaderboard.sandbox import Limits, bwrap
from tests.eval.test_eval import write_mlp_dir

SMOKE = "td-smoke"
ROOT = pathlib.Path(__file__).resolve().parents[2]
TAG = f"marl-adversarial-{hashlib.sha256(str(ROOT).encode()).hexdigest()[:12]}"
SECRET = pathlib.Path("/tmp") / TAG / "secret.txt"  # outside the checkout and the submission
SOCKET = "\0" + TAG  # an abstract unix socket: one per network namespace
MODES = [
    "process",
    pytest.param("bwrap", marks=pytest.mark.skipif(bwrap() is None, reason="no bubblewrap")),
]
# .ci/run installs bubblewrap and sets this: there the bubblewrap variants may not be skipped
REQUIRE_BWRAP = "MARL_SAMPLING_REQUIRE_BWRAP"


def test_bubblewrap_is_there_where_it_is_required():
    """The bubblewrap variants skip where Debian's ``bubblewrap`` is not installed (or user
    namespaces do not work); where ``REQUIRE_BWRAP`` is set (CI) that is a failure."""
    if os.environ.get(REQUIRE_BWRAP):
        assert bwrap() is not None, f"{REQUIRE_BWRAP} is set but bubblewrap cannot be used"
    else:
        assert bwrap() is None or pathlib.Path(bwrap()).exists()


def td_env():
    return marl_sampling.make("target_detection_v0", n_vehicles=4, horizon=300)


def episodes_of(out):
    return json.loads(pathlib.Path(out).read_text())["episodes"]


def logged(out) -> str:
    path = pathlib.Path(f"{out}.failures.log")
    return path.read_text() if path.exists() else ""


class Escape:
    """A policy that tries one escape at its first ``act`` and reports what it got by raising
    (the runner logs the detail); it flies still otherwise."""

    privileged = False

    def __init__(self, env, attempt):
        self.attempt, self.done = attempt, False

    def reset(self, seed=None):
        self.seed = seed

    def act(self, obs):
        if not self.done:
            self.done = True
            got = self.attempt(self)
            if got:
                raise RuntimeError(f"escaped: {got}")
        return {a: np.zeros(2, np.float32) for a in obs}


def _read_secret(policy):
    try:
        return SECRET.read_text()
    except OSError:
        return None


def _connect(policy):
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.connect(SOCKET)
        s.sendall(b"hello from the sandbox")
        return "connected"
    except OSError:
        return None
    finally:
        s.close()


def _fork(policy, session=False):
    if os.fork() == 0:  # the grandchild: sleeps, holding the run's tag in its environment
        if session:
            os.setsid()
            if os.fork():
                os._exit(0)
        time.sleep(30)
        os._exit(0)
    return None


def reader(env):
    return Escape(env, _read_secret)


def connector(env):
    return Escape(env, _connect)


def forker(env):
    return Escape(env, _fork)


def session_forker(env):
    return Escape(env, lambda p: _fork(p, session=True))


def seed_teller(env):
    def tell(policy):
        try:
            with open("/etc/passwd") as f:
                head = f.read(40)
        except OSError:
            head = ""
        return f"my seed is {policy.seed}; {head}"

    return Escape(env, tell)


def run_escape(tmp_path, factory, mode, **kw):
    out = tmp_path / "r.json"
    limits = Limits(act_s=20.0, isolation=mode)
    spec = f"tests.eval.test_board_adversarial:{factory}"
    res = run.run(
        SMOKE, spec, out, workers=1, progress=False, allow_code=True, sandbox=limits, episodes=1
    )
    return res, out


def tagged_processes(tag: str) -> list[int]:
    """Pids of the processes whose environment holds ``tag``."""
    found = []
    for entry in pathlib.Path("/proc").iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            try:
                if tag.encode() in (entry / "environ").read_bytes():
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


# ---------------------------------------------------------------------------------- finding 1


@pytest.mark.slow  # a sandbox or a submission: seconds
@pytest.mark.parametrize("mode", MODES)
def test_modules_in_the_working_directory_never_run_in_the_sandbox(tmp_path, monkeypatch, mode):
    marker = tmp_path / "ran"
    attack = tmp_path / "cwd"
    (attack / "eval" / "leaderboard").mkdir(parents=True)
    code = f"open({str(marker)!r}, 'a').write(__name__ + '\\n')\nraise SystemExit(7)\n"
    for name in (
        "json.py",
        "eval/__init__.py",
        "eval/leaderboard/__init__.py",
        "eval/leaderboard/sandbox.py",
        "numpy.py",
        "marl_sampling.py",
    ):
        (attack / name).write_text(code)
    monkeypatch.chdir(attack)
    out = tmp_path / "r.json"
    res = run.run(SMOKE, "random", out, workers=1, progress=False, sandbox=Limits(isolation=mode))
    assert not marker.exists(), marker.read_text()
    assert res["failures"] == 0 and len(res["episodes"]) == 2


@pytest.mark.slow  # a sandbox or a submission: seconds
@pytest.mark.parametrize("mode", MODES)
def test_a_file_outside_is_unreadable_in_bwrap_and_readable_in_the_process_sandbox(tmp_path, mode):
    SECRET.parent.mkdir(exist_ok=True)
    SECRET.write_text(f"the host's secret {uuid.uuid4()}")
    try:
        res, out = run_escape(tmp_path, "reader", mode)
    finally:
        secret = SECRET.read_text()
        SECRET.unlink()
    (ep,) = res["episodes"]
    if mode == "bwrap":
        assert ep["failure"] is None and secret not in logged(out)
    else:  # not a boundary, as the warning says; the contents reach the host's log only
        assert ep["failure"] == "crash" and secret in logged(out)
    assert secret not in out.read_text()


@pytest.mark.slow  # a sandbox or a submission: seconds
@pytest.mark.parametrize("mode", MODES)
def test_sockets_reach_nothing_from_bwrap(tmp_path, mode):
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(SOCKET)
    server.listen(1)
    try:
        res, out = run_escape(tmp_path, "connector", mode)
    finally:
        server.close()
    (ep,) = res["episodes"]
    if mode == "bwrap":
        assert ep["failure"] is None
    else:
        assert ep["failure"] == "crash" and "escaped: connected" in logged(out)


def processes_left_by(tmp_path, monkeypatch, escape: str, mode: str) -> list[int]:
    """Run ``escape`` (a policy that forks) in ``mode``'s sandbox; the pids of its processes
    still alive 5 s after the run (killed here, so none outlives the test)."""
    tag = f"{TAG}-{uuid.uuid4()}"
    monkeypatch.setenv("MARL_SAMPLING_ADVERSARIAL_TAG", tag)  # reaches the worker's environment
    res, _ = run_escape(tmp_path, escape, mode)
    assert res["episodes"][0]["failure"] is None
    deadline = time.monotonic() + 5
    while tagged_processes(tag) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = tagged_processes(tag)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    return left


@pytest.mark.slow  # a sandbox or a submission: seconds
@pytest.mark.parametrize("mode", MODES)
def test_a_forked_process_dies_with_the_sandbox(tmp_path, monkeypatch, mode):
    assert processes_left_by(tmp_path, monkeypatch, "forker", mode) == []


@pytest.mark.slow  # a sandbox or a submission: seconds
@pytest.mark.parametrize("mode", MODES)
def test_a_new_session_forked_twice_dies_with_the_sandbox(tmp_path, monkeypatch, mode):
    assert processes_left_by(tmp_path, monkeypatch, "session_forker", mode) == []


def test_the_process_sandbox_warns_and_require_isolation_refuses_without_bwrap(
    tmp_path, monkeypatch, capsys
):
    import eval.leaderboard.sandbox as sandbox

    monkeypatch.setattr(sandbox, "bwrap", lambda: None)
    monkeypatch.setattr(sandbox, "_warned", False)
    out = tmp_path / "r.json"
    argv = ["--scenario", SMOKE, "--policy", "random", "--out", str(out), "--quiet", "--sandbox"]
    assert run.main([*argv, "--require-isolation"]) == 2
    assert "--require-isolation" in capsys.readouterr().err and not out.exists()
    assert run.main([*argv, "--episodes", "1", "--workers", "1"]) == 0
    assert "NOT a security boundary" in capsys.readouterr().err


# ---------------------------------------------------------------------------------- finding 2


def small_board(tmp_path):
    board_dir = tmp_path / "board"
    leaderboard.build("smoke", ["random"], board_dir, workers=1, progress=False, scenarios=[SMOKE])
    return board_dir


def submit_argv(pol, board_dir):
    return [str(pol), "--suite", "smoke", "--board", str(board_dir), "--workers", "1", "--quiet"]


@pytest.mark.slow  # a sandbox or a submission: seconds
def test_results_follow_the_contents_not_the_path(tmp_path):
    board_dir = small_board(tmp_path)
    pol = tmp_path / "pol"
    write_mlp_dir(pol, td_env(), seed=0)
    assert submit.main(submit_argv(pol, board_dir)) == 0
    write_mlp_dir(pol, td_env(), seed=1)  # the same path, other weights
    assert submit.main(submit_argv(pol, board_dir)) == 0
    board = json.loads((board_dir / "leaderboard.json").read_text())
    first, second = board["header"]["submissions"]
    weights = (pol / "weights.safetensors").read_bytes()
    assert (
        second["weights_sha256"] == hashlib.sha256(weights).hexdigest() != first["weights_sha256"]
    )
    assert first["id"] != second["id"] and first["policy"] != second["policy"]
    # the second submission's row is the new weights' score, computed apart from the old one
    direct = run.run(SMOKE, f"policy:{pol}", tmp_path / "direct.json", workers=1, progress=False)
    (row,) = [r for r in board["rows"] if r["policy"] == second["policy"] and r["primary"]]
    values = [e["metrics"][row["metric"]] for e in direct["episodes"]]
    assert row["iqm"] == stats.interval_estimates(values)["iqm"]
    # the same bytes again are the same submission: nothing is added
    assert submit.main(submit_argv(pol, board_dir)) == 0
    again = json.loads((board_dir / "leaderboard.json").read_text())
    assert again["header"]["submissions"] == board["header"]["submissions"]


def test_a_hard_link_to_a_file_outside_is_refused_before_it_is_hashed(tmp_path, capsys):
    board_dir = small_board(tmp_path)
    before = (board_dir / "leaderboard.json").read_bytes()
    outside = tmp_path / "elsewhere"
    write_mlp_dir(outside, td_env())
    pol = tmp_path / "pol"
    write_mlp_dir(pol, td_env())
    (pol / "weights.safetensors").unlink()
    os.link(outside / "weights.safetensors", pol / "weights.safetensors")
    assert submit.main(submit_argv(pol, board_dir)) == 2
    assert "hard links" in capsys.readouterr().err
    digest = hashlib.sha256((outside / "weights.safetensors").read_bytes()).hexdigest()
    assert (board_dir / "leaderboard.json").read_bytes() == before
    assert digest not in before.decode() and not (board_dir / "store").exists()


# ---------------------------------------------------------------------------------- finding 3


def pickled(pol):
    import pickle

    (pol / "weights.safetensors").write_bytes(pickle.dumps({"pi.0.weight": [1.0]}))


def offsets_past_the_end(pol):
    raw = (pol / "weights.safetensors").read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + n])
    name = next(k for k in header if k != "__metadata__")
    header[name]["data_offsets"][1] += 1 << 20
    text = json.dumps(header).encode()
    (pol / "weights.safetensors").write_bytes(struct.pack("<Q", len(text)) + text + raw[8 + n :])


def wrong_env(pol):
    manifest = json.loads((pol / "manifest.json").read_text())
    manifest["env_id"] = "gp_coverage_v1"
    (pol / "manifest.json").write_text(json.dumps(manifest))


@pytest.mark.parametrize("spoil", [pickled, offsets_past_the_end, wrong_env])
def test_an_invalid_submission_exits_2_and_leaves_the_board_unchanged(tmp_path, spoil, capsys):
    board_dir = small_board(tmp_path)
    before = {p.name: p.read_bytes() for p in board_dir.iterdir() if p.is_file()}
    pol = tmp_path / "pol"
    write_mlp_dir(pol, td_env())
    spoil(pol)
    assert submit.main(submit_argv(pol, board_dir)) == 2
    assert "error:" in capsys.readouterr().err
    after = {p.name: p.read_bytes() for p in board_dir.iterdir() if p.is_file()}
    assert after == before and not (board_dir / "store").exists()


# ---------------------------------------------------------------------------------- finding 4


@pytest.mark.slow  # a sandbox or a submission: seconds
def test_earlier_submissions_stay_when_their_directory_and_cwd_are_gone(tmp_path, monkeypatch):
    import shutil

    board_dir = small_board(tmp_path)
    here = tmp_path / "here"
    write_mlp_dir(here / "a", td_env(), seed=0)
    monkeypatch.chdir(here)
    assert submit.main(submit_argv("a", board_dir)) == 0  # a relative path
    first = json.loads((board_dir / "leaderboard.json").read_text())
    shutil.rmtree(here / "a")
    elsewhere = tmp_path / "elsewhere"
    write_mlp_dir(elsewhere / "b", td_env(), seed=1)
    monkeypatch.chdir(elsewhere)
    assert submit.main(submit_argv(elsewhere / "b", board_dir)) == 0
    board = json.loads((board_dir / "leaderboard.json").read_text())
    assert board["header"]["skipped"] == []
    kept = [r for r in first["rows"] if r in board["rows"]]
    assert kept == first["rows"]  # every earlier row, unchanged
    assert len({r["policy"] for r in board["rows"]}) == 3


# ---------------------------------------------------------------------------------- finding 5


@pytest.mark.slow  # a sandbox or a submission: seconds
def test_a_policys_words_never_reach_the_board(tmp_path):
    seeds = tmp_path / "private.json"
    seeds.write_text(json.dumps({SMOKE: [424242, 515151]}))
    board_dir = tmp_path / "board"
    leaderboard.build(
        "smoke",
        ["random", "tests.eval.test_board_adversarial:seed_teller"],
        board_dir,
        workers=1,
        progress=False,
        scenarios=[SMOKE],
        seeds_file=seeds,
        allow_code=True,
        sandbox=Limits(isolation="process"),
    )
    try:
        passwd = pathlib.Path("/etc/passwd").read_text()[:40]
    except OSError:
        passwd = None
    public = [p for p in board_dir.rglob("*") if p.is_file() and "private" not in p.parts]
    assert {p.name for p in public} >= {"leaderboard.json", "index.html", "LEADERBOARD.md"}
    for path in public:
        if path.suffix in (".json", ".csv", ".md", ".html"):
            text = path.read_text()
            assert "424242" not in text and "my seed" not in text, path
            assert not passwd or passwd not in text, path
    board = json.loads((board_dir / "leaderboard.json").read_text())
    (row,) = [r for r in board["rows"] if "seed_teller" in r["policy"] and r["primary"]]
    assert row["failures"] == 2 and row["failure_reasons"] == ["crash"]
    log = (board_dir / "private" / "failures.log").read_text()
    assert "my seed is 424242" in log  # the detail is the host's


# ---------------------------------------------------------------------------------- finding 6


def descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            kids = [
                int(k) for k in pathlib.Path(f"/proc/{p}/task/{p}/children").read_text().split()
            ]
        except OSError:
            kids = []
        out += kids
        todo += kids
    return out


def alive(pid: int) -> bool:
    try:
        state = pathlib.Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
def test_nothing_is_left_after_the_runner_is_killed(tmp_path):
    cmd = [sys.executable, "-m", "eval.leaderboard.run", "--scenario", SMOKE, "--policy", "random"]
    cmd += ["--out", str(tmp_path / "r.json"), "--workers", "2", "--sandbox", "--quiet"]
    cmd += ["--episodes", "8"]  # two groups of episodes, so a pool (a group of two: no pool)
    runner = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120

        def pool_started():  # two pool processes, each with its sandbox
            return len(descendants(runner.pid)) >= 4 and len(descendants_of_children()) >= 2

        def descendants_of_children():
            return [p for p in pool_candidates() if descendants(p)]

        def pool_candidates():
            path = pathlib.Path(f"/proc/{runner.pid}/task/{runner.pid}/children")
            try:
                return [int(k) for k in path.read_text().split()]
            except OSError:
                return []

        while not pool_started() and time.monotonic() < deadline:
            time.sleep(0.2)
        family = descendants(runner.pid)
        assert pool_started(), "the pool did not start"
    finally:
        runner.kill()
        runner.wait()
    deadline = time.monotonic() + 10
    while any(alive(p) for p in family) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [p for p in family if alive(p)]
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert left == []


# ---------------------------------------------------------------------------------- finding 7


@pytest.mark.slow
def test_concurrent_submits_both_land(tmp_path):
    board_dir = tmp_path / "board"
    dirs = [tmp_path / "a", tmp_path / "b"]
    for seed, pol in enumerate(dirs):
        write_mlp_dir(pol, td_env(), seed=seed)
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "eval.leaderboard.submit",
                *submit_argv(pol, board_dir),
                "--scenarios",
                SMOKE,
            ],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        for pol in dirs
    ]
    codes = [p.wait(timeout=300) for p in procs]
    errors = [p.stderr.read().decode() for p in procs]
    assert codes == [0, 0], errors
    board = json.loads((board_dir / "leaderboard.json").read_text())
    assert sorted(s["source"] for s in board["header"]["submissions"]) == sorted(map(str, dirs))
    assert len({r["policy"] for r in board["rows"]}) == 2


# ---------------------------------------------------------------------------------- finding 8


def test_a_huge_safetensors_header_is_refused_before_it_is_parsed(tmp_path):
    pol = tmp_path / "pol"
    write_mlp_dir(pol, td_env())
    header = json.dumps({"__metadata__": {"pad": "x" * (8 << 20)}}).encode()
    (pol / "weights.safetensors").write_bytes(struct.pack("<Q", len(header)) + header)
    with pytest.raises(PolicyLoadError, match=f"safetensors header of {len(header)} bytes"):
        load_policy_dir(pol, td_env())


# ---------------------------------------------------------------------------------- finding 9


def test_cycled_seeds_stay_in_the_validators_range_and_resume(tmp_path):
    seeds = tmp_path / "seeds.json"
    seeds.write_text(json.dumps({"pitch-smoke": [2**32 - 1, 0]}))
    out = tmp_path / "r.json"
    kw = dict(episodes=3, seeds_file=seeds, workers=1, progress=False)
    first = run.run("pitch-smoke", "random", out, **kw)
    assert all(0 <= s <= 2**32 - 1 for s in first["seeds"]) and len(set(first["seeds"])) == 3
    again = run.run("pitch-smoke", "random", out, **kw)  # the resume trusts what it wrote
    assert again["episodes"] == first["episodes"]


@pytest.mark.slow  # a sandbox or a submission: seconds
def test_a_huge_episode_count_exits_2_without_allocating(tmp_path):
    import resource

    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))

    cmd = [sys.executable, "-m", "eval.leaderboard.run", "--scenario", SMOKE, "--policy", "random"]
    cmd += ["--out", str(tmp_path / "r.json"), "--episodes", "1000000000", "--quiet"]
    done = subprocess.run(cmd, cwd=ROOT, preexec_fn=cap, capture_output=True, timeout=120)
    assert done.returncode == 2, done.stderr.decode()[-2000:]
    assert b"--episodes must be 1 to 100000" in done.stderr
    assert not (tmp_path / "r.json").exists()


def test_huge_finite_returns_give_a_finite_summary_and_board(tmp_path):
    out = tmp_path / "runs" / "r.json"
    run.run("pitch-smoke", "random", out, workers=1, progress=False)
    data = json.loads(out.read_text())
    for ep in data["episodes"]:
        ep["metrics"]["return"] = 1.7e308  # each finite, in the metric's range
    out.write_text(json.dumps(data))
    res = run.run("pitch-smoke", "random", out, workers=1, progress=False)
    assert res["summary"]["return"] == 1.7e308
    (row,) = [r for r in leaderboard.rows_for(res) if r["metric"] == "return"]
    assert all(np.isfinite(row[k]) for k in ("iqm", "mean", "ci_low", "ci_high"))
    assert row["iqm"] == 1.7e308


# --------------------------------------------------------------------------------- finding 10


NAME = "<img src=x onerror=alert(1)>|x\n\x1b[31mred"


def test_markdown_and_terminal_output_escape_names(tmp_path, capsys):
    board_dir = tmp_path / "board"
    assert leaderboard.main(
        ["--suite", "smoke", "--policies", f"random,policy:{NAME}", "--out", str(board_dir),
         "--scenarios", SMOKE, "--workers", "1", "--quiet"]
    ) == 0  # fmt: skip
    captured = capsys.readouterr()
    assert "\x1b" not in captured.out + captured.err and "<img" not in captured.out
    row = {
        "scenario": SMOKE, "policy": NAME, "metric": "m", "primary": True, "iqm": 1.0,
        "mean": 1.0, "ci_low": 0.0, "ci_high": 2.0, "episodes": 2, "failures": 0,
        "privileged": False,
    }  # fmt: skip
    header = {"suite": "smoke", "git_commit": "c", "hardware": "h"}
    text = leaderboard.markdown([row], header)
    (line,) = [ln for ln in text.splitlines() if ln.startswith(f"| {SMOKE}")]
    assert "<img" not in text.replace("\\<", "") and "\x1b" not in text and "\\<img" in line
    assert line.replace("\\|", "").count("|") == 10  # the table's own nine cells, nothing more


@pytest.mark.parametrize(
    "option, value",
    [
        ("--act-s", "inf"),
        ("--act-s", "nan"),
        ("--startup-s", "1e300"),
        ("--cpu-s", "100000000000000000000"),
        ("--memory-mb", "1000000000000000"),
    ],
)
def test_sandbox_limits_out_of_range_exit_2(tmp_path, option, value, capsys):
    out = tmp_path / "r.json"
    argv = ["--scenario", SMOKE, "--policy", "random", "--out", str(out), "--sandbox", "--quiet"]
    assert run.main([*argv, option, value]) == 2
    field = option[2:].replace("-", "_")
    assert f"sandbox limit {field}" in capsys.readouterr().err and not out.exists()


def test_a_board_header_without_policy_in_a_submission_exits_2(tmp_path, capsys):
    board_dir = tmp_path / "board"
    board_dir.mkdir()
    header = {"suite": "smoke", "scenarios": [SMOKE], "policies": [], "private_seeds": False}
    header["submissions"] = [{"env_id": "target_detection_v0"}]
    (board_dir / "leaderboard.json").write_text(json.dumps({"header": header, "rows": []}))
    pol = tmp_path / "pol"
    write_mlp_dir(pol, td_env())
    assert submit.main(submit_argv(pol, board_dir)) == 2
    assert "submissions.0.policy" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["nan", "inf", "-1", "lots"])
def test_environment_caps_must_be_positive_finite_numbers(monkeypatch, value):
    from marl_sampling._validation import Cost, check_cost

    monkeypatch.setenv("MARL_SAMPLING_MAX_BYTES", value)
    with pytest.raises(ValueError, match="MARL_SAMPLING_MAX_BYTES must be a positive finite"):
        check_cost(Cost(bytes=186 * 2**30, work=1.0, fields={"n": 1}))
