"""Boards and the tools' output name policies shortly and print estimates with their interval."""

import json
import shutil
from html.parser import HTMLParser

from eval.leaderboard.board import markdown
from eval.leaderboard.policies import (
    policy_label,
    policy_labels,
    read_manifest,
    shipped_policies_dir,
    training_origin,
)
from eval.leaderboard.text import estimate_text


def test_estimates_print_at_three_significant_digits_with_their_interval():
    assert estimate_text(0.10416666666666666, 0.0625, 0.14583333) == "0.104 [0.0625, 0.146]"
    assert estimate_text(-13.5812, -14.25, -13.0) == "-13.6 [-14.2, -13]"
    assert estimate_text(None, None, None) == "-"


def test_a_policy_directory_is_labelled_by_its_name_and_algorithm(tmp_path):
    shipped = shipped_policies_dir()
    assert policy_label(f"policy:{shipped / 'td_ippo_bc'}") == "td_ippo_bc (ippo, from a clone)"
    # not "ppo"
    assert policy_label(f"policy:{shipped / 'gp_mappo_v1'}") == "gp_mappo_v1 (mappo, from a clone)"
    assert policy_label("physics_inspired") == "physics_inspired"
    own = tmp_path / "run_17"
    shutil.copytree(shipped / "td_ippo_bc", own)
    manifest = json.loads((own / "manifest.json").read_text())
    (own / "manifest.json").write_text(json.dumps({**manifest, "name": "my td policy"}))
    assert policy_label(f"policy:{own}") == "my td policy (ippo, from a clone)"
    assert policy_label(f"policy:{tmp_path / 'missing'}") == "missing"


def test_a_label_says_whether_the_policy_learned_from_scratch_or_from_a_clone(tmp_path):
    """``training_origin`` from the manifest: behaviour cloning is "cloned", a learner started
    from a clone "from a clone", a learner with neither "from scratch", no record ""."""
    shipped = shipped_policies_dir()
    assert training_origin(read_manifest(shipped / "pf_bc")) == "cloned"
    assert training_origin(read_manifest(shipped / "td_ippo_bc")) == "from a clone"
    assert training_origin(read_manifest(shipped / "td_ppo_small")) == ""
    own = tmp_path / "scratch"
    shutil.copytree(shipped / "td_ippo_bc", own)
    manifest = json.loads((own / "manifest.json").read_text())
    manifest["training"]["args"]["init_policy"] = ""
    (own / "manifest.json").write_text(json.dumps(manifest))
    assert training_origin(read_manifest(own)) == "from scratch"
    assert policy_label(f"policy:{own}") == "scratch (ippo, from scratch)"


def test_labels_two_policies_share_fall_back_to_their_specs(tmp_path):
    shipped = shipped_policies_dir() / "td_ippo_bc"
    other = tmp_path / "td_ippo_bc"
    shutil.copytree(shipped, other)
    specs = [f"policy:{shipped}", f"policy:{other}", "random"]
    assert policy_labels(specs) == {specs[0]: specs[0], specs[1]: specs[1], "random": "random"}


def test_the_markdown_board_shows_the_label():
    row = dict(scenario="td-smoke", policy="policy:/very/long/path/td_ippo_bc", metric="m",
               primary=True, iqm=0.5, mean=0.5, ci_low=0.4, ci_high=0.6, episodes=2,
               failures=0, privileged=False, label="td_ippo_bc (ippo)")  # fmt: skip
    header = {"suite": "smoke", "git_commit": "abc", "hardware": "here"}
    text = markdown([row], header)
    assert "| td-smoke | td_ippo_bc (ippo) | m |" in text and "/very/long" not in text


def _board(policy, label):
    row = dict(scenario="s", env="target_detection_v0", policy=policy, label=label,
               metric="captures_per_1000_steps", primary=True, higher_is_better=True,
               unit="captures / 1000 steps", iqm=0.10416, mean=0.2, ci_low=0.0625,
               ci_high=0.146, episodes=3, failures=1, privileged=False, normalised=0.5,
               normalised_note=None, runs_file="runs/s__x.json")  # fmt: skip
    header = dict(suite="smoke", scenarios=["s"], git_commit="abc123", hardware="2 cores",
                  versions={}, skipped=[], plots=[])  # fmt: skip
    return {"header": header, "rows": [row]}


class _Cells(HTMLParser):
    """The text of each cell of the static tables, the tags seen, outside the script."""

    def __init__(self):
        super().__init__()
        self.cells, self.tags, self._in, self._script = [], [], False, False

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self._script = self._script or tag == "script"
        if tag == "td" and not self._script:
            self._in = True
            self.cells.append("")

    def handle_endtag(self, tag):
        self._in = self._in and tag != "td"
        self._script = self._script and tag != "script"

    def handle_data(self, data):
        if self._in:
            self.cells[-1] += data


def test_the_board_reads_without_javascript():
    from eval.leaderboard.html import page

    text = page(_board("policy:/a/long/path/td_ippo_bc", "td_ippo_bc (ippo)"))
    cells = _Cells()
    cells.feed(text)
    want = ["td_ippo_bc (ippo)", "captures_per_1000_steps", "0.104", "[0.062, 0.146]",
            "0.200", "0.50", "3", "1", "no", "episodes"]  # fmt: skip
    assert cells.cells == want
    assert "captures_per_1000_steps: higher is better (captures / 1000 steps)" in text
    assert 'title="policy:/a/long/path/td_ippo_bc"' in text


def test_a_static_cell_is_escaped_text():
    from eval.leaderboard.html import page

    evil = '<img src=x onerror="alert(1)">__DATA__'
    text = page(_board(evil, evil))
    cells = _Cells()
    cells.feed(text)
    assert cells.cells[0] == evil  # shown as text, once
    assert "img" not in cells.tags
    # the cell, its tooltip, and the JSON's policy and label: no JSON put in for the name
    assert text.count('id="board-data"') == 1 and text.count("__DATA__") == 4


def test_baselines_make_points_a_policy_spec_to_make_policy():
    import pytest

    import baselines
    import marl_sampling

    env = marl_sampling.make("pitch_stand_v0")
    with pytest.raises(ValueError, match=r"eval\.leaderboard\.policies\.make_policy\(spec, env\)"):
        baselines.make("policy:policies/td_ippo_bc", env)
