"""``eval.reproduce.fig5_7_regime``: the search over Fig. 5.7's free settings, on a tiny grid."""

from __future__ import annotations

import json
import math

import pytest

import marl_sampling
from eval.reproduce import fig5_7_regime as regime

TINY = ["--duration", "3", "--grid-n", "5", "--dt", "0.5", "--tau", "4", "--depth", "0.5"]


def test_the_search_ranks_writes_and_resumes(tmp_path, capsys):
    out, results = tmp_path / "regime.md", tmp_path / "regime.jsonl"
    args = TINY + ["--sigma", "1,2", "--speed", "3", "--width", "2", "--seeds", "0"]
    args += ["--vehicles", "50", "--results", str(results), "--out", str(out)]
    assert regime.main(args + ["--confirm-seeds", "0,1", "--heldout-seeds", "7000"]) == 0
    text = out.read_text()
    assert text in capsys.readouterr().out
    rows = [json.loads(line) for line in results.read_text().splitlines()]
    assert len(rows) == 4  # 2 covariance forms x 2 sigma_0
    run = [r for r in rows if "uniform" in r]
    # sigma_0 = 1 km: a step of 3 km/h x 0.5 h is longer than sigma_0, not a continuous swath
    assert {r["setting"]["sigma"] for r in run} == {2.0}
    assert all(not r["theory"]["swath"] for r in rows if r["setting"]["sigma"] == 1.0)
    for r in run:
        assert 0.0 <= r["uniform"][3] <= 1.0  # the dip's share
    one_over_e = {r["setting"]["covariance"]: r["uniform"][0] for r in run}
    assert one_over_e["one_over_e"] > one_over_e["printed"]  # shorter correlation, more error
    table = text.split("## The chosen setting")[0]
    lines = [
        line for line in table.splitlines() if line.startswith("| 1") or line.startswith("| 2")
    ]
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in lines]
    assert len(cells) == 2
    for c in cells:
        d4 = regime.distance4((float(c[9]), float(c[10])), (float(c[12]), float(c[13])))
        assert math.isclose(float(c[15]), d4, abs_tol=3e-3)
    admissible = [not c[0].endswith("(dip < min)") for c in cells]
    assert admissible == sorted(admissible, reverse=True)  # admissible first
    assert "| uniform |" in text and "| stc |" in text and "| stc_text |" in text
    assert "### Held out, seeds 7000-7000 (1)" in text
    # resumable: a rerun adds nothing; --report-only ranks what is there
    assert regime.main(args + ["--no-confirm"]) == 0
    assert len(results.read_text().splitlines()) == 4
    assert regime.main(args + ["--report-only", "--no-confirm"]) == 0
    assert "4 settings in the results file" in out.read_text()
    # another seed pools with the first, setting by setting
    assert regime.main(args + ["--seeds", "1", "--no-confirm"]) == 0
    rows = [json.loads(line) for line in results.read_text().splitlines()]
    assert len(rows) == 8 and "4 settings in the results file" in out.read_text()
    pooled = [r for r in regime.merged(rows) if "uniform" in r]
    assert len(pooled) == 2 and all(r["seeds"] == [0, 1] for r in pooled)
    for r in pooled:
        both = [q["uniform"][0] for q in rows if q["setting"] == r["setting"]]
        assert r["uniform"][0] == pytest.approx(sum(both) / 2)


def test_theory_counts_vehicles_with_theorem_5_2_1():
    """Uniform lanes at the base rule: s_0 = v tau_0 / sigma_0 (R units per unit T; the base
    scales at the domain's corner) and
    N = ceil(L_R / s_0) when s_0 >= 1; the nonstationary path is the longer."""
    from marl_sampling.coverage.formation import vehicles_to_cover

    cfg = regime.setting_config(2.0, 4.0, 6.0, 0.75, 3.0)
    th = regime.theory(cfg)
    u, s = th["uniform"], th["stc"]
    sigma_0, _, tau_0 = marl_sampling.make("gp_coverage_v0", **cfg).cfg.base_scales
    assert sigma_0 == pytest.approx(2.0, abs=0.01)  # at the corner, in the dip's tail
    assert u["s0"] == pytest.approx(6.0 * tau_0 / sigma_0, rel=1e-9)
    assert u["vehicles"] == vehicles_to_cover(u["length_R"], 1.0, 1.0, u["s0"])
    assert u["vehicles"] == math.ceil(u["length_R"] / u["s0"])
    assert s["length_R"] > 1.5 * u["length_R"] and s["vehicles"] > u["vehicles"]
    assert th["swath"] and th["consistent"] == (s["vehicles"] <= 5)
    assert not regime.theory(regime.setting_config(1.0, 4.0, 6.0, 0.5, 3.0))["swath"]


def test_a_setting_is_the_texts_fixed_part_and_the_free_values():
    cfg = regime.setting_config(1.5, 3.0, 2.0, 0.75, 2.5, "one_over_e", overrides={"grid_n": 5})
    env = marl_sampling.make("gp_coverage_v0", **cfg)
    c = env.cfg
    assert c.n_vehicles == 5 and c.max_speed == 2.0 and c.grid_n == 5
    assert c.covariance == "one_over_e"
    s = c.scales
    (dip,) = s.dips
    assert (dip.x0, dip.y0, s.temporal_dip.t0) == (0.0, 0.0, 12.0)  # the text
    assert s.sigma([[0.0, 0.0]])[0] == pytest.approx(1.5 * 0.25)
    assert dip.width == 2.5
    assert s.tau([12.0])[0] == pytest.approx(1.5)
    assert c.base_scales[2] == pytest.approx(3.0)
    assert "covariance" not in regime.setting_config(1.5, 3.0, 2.0, 0.75, 2.5)


def test_distances_are_zero_at_the_texts_runs():
    assert regime.distance(*regime.TEXT_UNIFORM) == 0.0
    assert regime.distance(0.271, 0.883) == pytest.approx(0.1)
    assert regime.distance4(regime.TEXT_UNIFORM, regime.TEXT_NONSTATIONARY) == 0.0
    assert regime.distance4((0.271, 0.983), (0.178, 0.668)) == pytest.approx(0.1)
    assert regime.DIP_SHARE_MIN == pytest.approx(1 - 0.178 / 0.271)


def test_the_suites_gp_fig5_7_is_the_chosen_setting():
    """eval/leaderboard/suites/dissertation.toml's gp-fig5-7 runs the setting the search chose."""
    from eval.leaderboard.suites import load_suite

    (sc,) = [s for s in load_suite("dissertation") if s.id == "gp-fig5-7"]
    assert sc.config == regime.setting_config(**regime.CHOSEN)
    assert regime.DEFAULT_GRID.keys() == regime.CHOSEN.keys()
