"""``eval.fig5_7_regime``: the search over Fig. 5.7's free settings, on a tiny grid."""

from __future__ import annotations

import math

import pytest

import marl_sampling
from eval import fig5_7_regime as regime

TINY = ["--duration", "3", "--grid-n", "5", "--dt", "0.5", "--tau", "4", "--depth", "0.5"]


def test_the_search_writes_its_table_and_marks_the_closest(tmp_path, capsys):
    out = tmp_path / "regime.md"
    args = TINY + ["--sigma", "1,2", "--speed", "3", "--width", "2", "--seeds", "0", "--top", "1"]
    assert regime.main(args + ["--confirm-seeds", "0,1", "--out", str(out)]) == 0
    text = out.read_text()
    assert text in capsys.readouterr().out
    grid = text.split("## The whole grid")[1]
    rows = [
        line for line in grid.splitlines() if line.startswith("| 1 ") or line.startswith("| 2 ")
    ]
    assert len(rows) == 2  # one per setting
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in rows]
    dists = [float(c[8]) for c in cells]
    for c in cells:
        assert math.isclose(float(c[8]), regime.distance(float(c[5]), float(c[6])), abs_tol=2e-3)
    marked = [c for c in cells if "**<-**" in c[9]]
    assert len(marked) == 1 and float(marked[0][8]) == min(dists)
    assert "| uniform |" in text and "| stc_peak |" in text and "| stc_base |" in text
    chosen = f"sigma_0 {marked[0][0]} km"
    assert f"Chosen (rank 1): {chosen}" in text


def test_a_setting_is_the_texts_fixed_part_and_the_free_values():
    cfg = regime.setting_config(1.5, 3.0, 2.0, 0.75, 2.5, tau_depth=0.5, overrides={"grid_n": 5})
    env = marl_sampling.make("gp_coverage_v0", **cfg)
    c = env.cfg
    assert c.n_vehicles == 5 and c.max_speed == 2.0 and c.grid_n == 5
    s = c.scales
    (dip,) = s.dips
    assert (dip.x0, dip.y0, s.temporal_dip.t0) == (0.0, 0.0, 12.0)  # the text
    assert s.sigma([[0.0, 0.0]])[0] == pytest.approx(1.5 * 0.25)
    assert dip.width == 2.5
    assert s.tau([12.0])[0] == pytest.approx(1.5)
    assert c.base_scales[2] == pytest.approx(3.0)


def test_distance_is_zero_at_the_texts_uniform_run():
    assert regime.distance(*regime.TEXT_UNIFORM) == 0.0
    assert regime.distance(0.271, 0.883) == pytest.approx(0.1)


def test_the_suites_gp_fig5_7_is_the_chosen_setting():
    """eval/suites/dissertation.toml's gp-fig5-7 runs the setting the search chose."""
    from eval.suites import load_suite

    (sc,) = [s for s in load_suite("dissertation") if s.id == "gp-fig5-7"]
    assert sc.config == regime.setting_config(**regime.CHOSEN)
    assert regime.DEFAULT_GRID.keys() == regime.CHOSEN.keys()
    assert all(regime.CHOSEN[a] in regime.DEFAULT_GRID[a] for a in regime.AXES)
