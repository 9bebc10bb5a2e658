"""The README's board and speed tables are drawn by ``marl-sampling readme-tables`` from the stored
board (``docs/leaderboard.json``) and speed record (``docs/speed.json``): the README holds exactly
what the command writes, a hand edit fails, a new board's rows and a new ``eval.perf --record``
run replace the stored ones, and the stored board agrees with the suite's stored references."""

import json
import math

import pytest

from eval import readme_tables
from eval.leaderboard.reference import load_references, normalised_score
from eval.leaderboard.suites import get_scenario
from eval.perf import __main__ as perf
from eval.perf import timing


def test_the_readme_tables_are_what_the_command_writes(capsys):
    text = readme_tables.README.read_text()
    assert readme_tables.render(text, readme_tables.tables()) == text
    assert readme_tables.main(["--check"]) == 0
    for name in ("board", "speed"):
        assert f"<!-- readme-tables: {name} -->\n| " in text


@pytest.mark.parametrize("table, column", [("board", 3), ("speed", 2)])  # an IQM, a figure
def test_a_hand_edit_of_a_table_fails_the_check(table, column, tmp_path, capsys):
    text = readme_tables.README.read_text()
    head, body = text.split(f"<!-- readme-tables: {table} -->\n", 1)
    row = body.splitlines()[2]  # the first row below the header and the rule
    cells = row.strip("|").split("|")
    cells[column] = " 9" + cells[column].lstrip()  # one figure changed by hand
    edit = (row, "|" + "|".join(cells) + "|")
    text_edited = head + f"<!-- readme-tables: {table} -->\n" + body.replace(*edit, 1)
    assert text_edited != text
    edited = tmp_path / "README.md"
    edited.write_text(text_edited)
    assert readme_tables.main(["--check", "--readme", str(edited)]) == 1
    assert edit[1] in capsys.readouterr().out  # the diff shows the edited line
    assert readme_tables.main(["--readme", str(edited)]) == 0  # and rewriting restores it
    assert edited.read_text() == text


def test_render_needs_both_markers():
    with pytest.raises(ValueError, match="readme-tables: board"):
        readme_tables.render("no markers\n", {"board": "| x |"})
    with pytest.raises(ValueError, match="readme-tables: end"):
        readme_tables.render("<!-- readme-tables: board -->\n", {"board": "| x |"})


def _row(scenario, policy, iqm):
    return {"scenario": scenario, "policy": policy, "primary": True, "iqm": iqm}


def test_a_boards_rows_replace_the_stored_ones_and_new_ones_join_their_scenario():
    store = {
        "header": {"suite": "dissertation"},
        "rows": [_row("a", "p", 1.0), _row("a", "q", 2.0), _row("b", "p", 3.0)],
    }
    board = {
        "header": {"suite": "dissertation", "git_commit": "abc", "hardware": "cpu"},
        "rows": [
            _row("a", "q", 2.5),
            _row("a", "r", 4.0),
            _row("c", "p", 5.0),
            {**_row("a", "p", 9.0), "primary": False},  # not a primary-metric row: left out
        ],
    }
    merged = readme_tables.merge_board(store, board, "out/board/leaderboard.json")
    assert [(r["scenario"], r["policy"], r["iqm"]) for r in merged["rows"]] == [
        ("a", "p", 1.0),
        ("a", "q", 2.5),
        ("a", "r", 4.0),
        ("b", "p", 3.0),
        ("c", "p", 5.0),
    ]
    assert merged["rows"][1]["source"] == {
        "git_commit": "abc",
        "hardware": "cpu",
        "board": "out/board/leaderboard.json",
    }
    assert "source" not in merged["rows"][0] and store["rows"][1]["iqm"] == 2.0
    with pytest.raises(ValueError, match="suite 'smoke'"):
        readme_tables.merge_board(store, {"header": {"suite": "smoke"}, "rows": []}, "x")


def test_readme_tables_board_merges_a_board_folder(tmp_path):
    """``--board DIR`` rewrites the store with the board's rows and the README's table with them."""
    store = json.loads(readme_tables.BOARD_STORE.read_text())
    row = next(r for r in store["rows"] if r["scenario"] == "td-fig4-4")
    board = {"header": {**store["header"], "git_commit": "abc"}, "rows": [{**row, "iqm": 0.123}]}
    (tmp_path / "board").mkdir()
    (tmp_path / "board" / "leaderboard.json").write_text(json.dumps(board))
    (tmp_path / "store.json").write_text(json.dumps(store))
    (tmp_path / "README.md").write_text(readme_tables.README.read_text())
    argv = ["--readme", str(tmp_path / "README.md"), "--board-store", str(tmp_path / "store.json")]
    assert readme_tables.main([*argv, "--board", str(tmp_path / "board")]) == 0
    merged = json.loads((tmp_path / "store.json").read_text())
    assert len(merged["rows"]) == len(store["rows"])
    assert [r["iqm"] for r in merged["rows"] if r["policy"] == row["policy"]][0] == 0.123
    assert f"| {row['policy']} | {row['metric']} | 0.123 |" in (tmp_path / "README.md").read_text()


def test_perf_record_writes_what_the_speed_table_reads(tmp_path, monkeypatch, capsys):
    values = {"a (env-steps/s)": 1234.5, "ratio a / b": 2.0}
    monkeypatch.setitem(perf.BENCHMARKS, "fake", lambda seconds: list(values.items()))
    path = tmp_path / "speed.json"
    assert perf.main(["fake", "--seconds", "0", "--record", str(path)]) == 0
    values = {"a (env-steps/s)": 2000.0}  # a second run measures one of the two figures
    assert perf.main(["fake", "--seconds", "0.5", "--record", str(path)]) == 0
    data = json.loads(path.read_text())
    assert data["format"] == timing.SPEED_FORMAT
    rows = data["benchmarks"]["fake"]
    assert {k: v["value"] for k, v in rows.items()} == {
        "a (env-steps/s)": 2000.0,
        "ratio a / b": 2.0,
    }
    assert rows["a (env-steps/s)"]["command"] == "python -m eval.perf fake --seconds 0.5"
    assert rows["ratio a / b"]["seconds"] == 0
    assert {"git_commit", "hardware", "versions"} <= set(rows["ratio a / b"])
    rows_shown = [
        ("fake", "a (env-steps/s)", "the a figure"),
        ("fake", "ratio a / b", "a against b"),
    ]
    monkeypatch.setattr(readme_tables, "SPEED_ROWS", rows_shown)
    table = readme_tables.speed_table(data)
    assert "| `fake` | the a figure | 2,000 env-steps/s |" in table
    assert "| `fake` | a against b | 2x |" in table
    monkeypatch.setattr(readme_tables, "SPEED_ROWS", [("fake", "b (calls/s)", "b")])
    with pytest.raises(ValueError, match="'b \\(calls/s\\)' of benchmark 'fake'"):
        readme_tables.speed_table(data)
    (tmp_path / "other.json").write_text(json.dumps({"format": "something else"}))
    with pytest.raises(ValueError, match="not a speed record"):
        timing.record(tmp_path / "other.json", "fake", [], 1.0, "cmd")


def test_every_speed_row_is_in_the_stored_record():
    record = readme_tables.read_json(readme_tables.SPEED_RECORD, timing.SPEED_FORMAT)
    for benchmark, label, _ in readme_tables.SPEED_ROWS:
        assert label in record["benchmarks"][benchmark], (benchmark, label)
        assert benchmark in perf.BENCHMARKS or benchmark == "quadrotor_wind_v0"


@pytest.mark.parametrize(
    "value, text",
    [(21300.0, "21,300"), (572_345.0, "572,000"), (3.5, "3.5"), (10.46, "10.5"), (289.4, "289")],
)
def test_figure_text_gives_three_significant_digits(value, text):
    assert readme_tables.figure_text(value) == text


def test_the_stored_board_agrees_with_the_stored_references():
    """Each analytic baseline's stored IQM is its reference score (to the printed digits), and
    each normalised score is what the references give for the stored IQM."""
    references = load_references()
    store = readme_tables.read_json(readme_tables.BOARD_STORE)
    checked = 0
    for row in store["rows"]:
        reference = references[row["scenario"]]
        assert reference["metric"] == row["metric"], row["scenario"]
        if row["policy"] in reference["baselines"]:
            printed = f"{reference['baselines'][row['policy']]:.3f}"
            assert f"{row['iqm']:.3f}" == printed, (row["scenario"], row["policy"])
            checked += 1
        score, _ = normalised_score(
            row["iqm"], get_scenario(row["scenario"]), row["metric"], references
        )
        # the stored IQM is rounded to 3 decimals: the score moves by that over the span
        span = abs(reference["best"]["iqm"] - reference["random"])
        assert math.isclose(score, row["normalised"], abs_tol=0.005 + 5e-4 / span), row
    assert checked >= 25
