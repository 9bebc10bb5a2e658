"""``python -m eval.leaderboard.submit DIR --suite NAME [--seeds-file F] --board BOARD`` evaluates
a submitted policy directory in the sandbox and adds its rows to the board under its content
address; with private seeds the public part names no seed and anyone holding the seeds reproduces
it."""

import hashlib
import json

import marl_sampling
from eval.leaderboard import board as leaderboard
from eval.leaderboard import submit
from tests.eval.test_eval import write_mlp_dir

SMOKE = "td-smoke"


def policy_dir(tmp_path, seed=0):
    env = marl_sampling.make("target_detection_v0", n_vehicles=4, horizon=300)
    path = tmp_path / f"submission{seed}"
    write_mlp_dir(path, env, seed=seed)
    return path


def test_a_submission_is_added_to_a_board_in_the_sandbox(tmp_path, capsys):
    board_dir = tmp_path / "board"
    before = leaderboard.build(
        "smoke", ["random", "lawnmower"], board_dir, workers=1, progress=False, scenarios=[SMOKE]
    )
    pol = policy_dir(tmp_path)
    argv = [str(pol), "--suite", "smoke", "--board", str(board_dir), "--workers", "1", "--quiet"]
    assert submit.main(argv) == 0
    board = json.loads((board_dir / "leaderboard.json").read_text())
    (record,) = board["header"]["submissions"]
    weights = (pol / "weights.safetensors").read_bytes()
    manifest = (pol / "manifest.json").read_bytes()
    assert record["weights_sha256"] == hashlib.sha256(weights).hexdigest()
    assert record["id"] == submit.submission_id(
        hashlib.sha256(manifest).hexdigest(), record["weights_sha256"]
    )
    spec = f"policy:{board_dir.resolve() / 'store' / record['id']}"
    assert record["policy"] == spec and record["source"] == str(pol)
    assert f"added {pol} to {board_dir} as {spec}" in capsys.readouterr().out
    assert (board_dir / "store" / record["id"] / "weights.safetensors").read_bytes() == weights
    assert board["header"]["policies"] == ["random", "lawnmower", spec]
    assert board["header"]["scenarios"] == [SMOKE]
    old = [r for r in board["rows"] if r["policy"] != spec]
    assert old == before["rows"]  # the board's rows are kept
    mine = [r for r in board["rows"] if r["policy"] == spec and r["primary"]]
    assert len(mine) == 1 and mine[0]["episodes"] == 2 and mine[0]["failures"] == 0
    assert spec in (board_dir / "index.html").read_text()
    # a directory that fails validation changes nothing and exits 2
    manifest = json.loads((pol / "manifest.json").read_text())
    manifest["architecture"]["hidden"] = "8"
    (pol / "manifest.json").write_text(json.dumps(manifest))
    text = (board_dir / "leaderboard.json").read_text()
    assert submit.main(argv) == 2
    assert "field architecture.hidden" in capsys.readouterr().err
    assert (board_dir / "leaderboard.json").read_text() == text


def test_private_seeds_stay_out_of_the_public_part_and_reproduce(tmp_path):
    seeds = tmp_path / "private.json"
    seeds.write_text(json.dumps({SMOKE: [424242, 515151]}))
    pol = policy_dir(tmp_path, seed=1)
    boards = []
    for name in ("a", "b"):  # two holders of the seeds, two boards
        board_dir = tmp_path / name
        assert (
            submit.main(
                [
                    str(pol),
                    "--suite",
                    "smoke",
                    "--board",
                    str(board_dir),
                    "--seeds-file",
                    str(seeds),
                    "--scenarios",
                    SMOKE,
                    "--workers",
                    "1",
                    "--quiet",
                ]
            )  # fmt: skip
            == 0
        )
        boards.append(json.loads((board_dir / "leaderboard.json").read_text()))
        public = [p for p in board_dir.rglob("*") if p.is_file() and "private" not in p.parts]
        for path in public:
            if path.suffix in (".json", ".csv", ".md", ".html"):
                text = path.read_text()
                assert "424242" not in text and "515151" not in text, path
        assert not (board_dir / "runs").exists() and not (board_dir / "marl_eval.json").exists()
        (run_file,) = (board_dir / "private" / "runs").glob("*.json")
        assert json.loads(run_file.read_text())["seeds"] == [424242, 515151]
    a, b = boards
    assert a["header"]["seeds_sha256"] == hashlib.sha256(seeds.read_bytes()).hexdigest()
    assert a["header"]["private_seeds"] and all(r["runs_file"] is None for r in a["rows"])
    # reproduced by another holder of the seeds: the same rows under the same content address
    assert a["header"]["submissions"][0]["id"] == b["header"]["submissions"][0]["id"]

    def by_id(rows):
        return [{**r, "policy": r["policy"].rpartition("/")[2]} for r in rows]

    assert by_id(a["rows"]) == by_id(b["rows"])
