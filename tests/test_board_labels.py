"""Boards and the tools' output name policies shortly and print estimates with their interval."""

import json
import shutil

from eval.leaderboard import estimate_text, markdown
from eval.policies import policy_label, policy_labels, shipped_policies_dir


def test_estimates_print_at_three_significant_digits_with_their_interval():
    assert estimate_text(0.10416666666666666, 0.0625, 0.14583333) == "0.104 [0.0625, 0.146]"
    assert estimate_text(-13.5812, -14.25, -13.0) == "-13.6 [-14.2, -13]"
    assert estimate_text(None, None, None) == "-"


def test_a_policy_directory_is_labelled_by_its_name_and_algorithm(tmp_path):
    shipped = shipped_policies_dir()
    assert policy_label(f"policy:{shipped / 'td_ippo_bc'}") == "td_ippo_bc (ippo)"
    assert policy_label(f"ppo:{shipped / 'gp_mappo_v1'}") == "gp_mappo_v1 (mappo)"  # not "ppo"
    assert policy_label("physics_inspired") == "physics_inspired"
    own = tmp_path / "run_17"
    shutil.copytree(shipped / "td_ippo_bc", own)
    manifest = json.loads((own / "manifest.json").read_text())
    (own / "manifest.json").write_text(json.dumps({**manifest, "name": "my td policy"}))
    assert policy_label(f"policy:{own}") == "my td policy (ippo)"
    assert policy_label(f"policy:{tmp_path / 'missing'}") == "missing"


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
