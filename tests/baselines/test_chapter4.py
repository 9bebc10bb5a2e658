"""Reproduce chapter 4 (Fig. 4.4) with the Fig. 4.3 parameters: the physics-inspired search
captures more targets per 1000 steps than the random and lawnmower baselines (mean over ten
seeds) and covers the domain about once."""

import numpy as np
import pytest

from eval.reproduce.figures.detection import fig4_4


@pytest.mark.slow
def test_fig4_4_physics_inspired_beats_random_and_lawnmower(tmp_path):
    m = fig4_4(tmp_path, seeds=range(10))
    assert (tmp_path / "fig4_4.png").stat().st_size > 10_000
    best = m["physics_inspired_captures_per_1000_steps"]
    assert best > m["random_captures_per_1000_steps"]
    assert best > m["lawnmower_captures_per_1000_steps"]
    assert best > 0.2
    assert m["physics_inspired_coverage"] > 0.85  # the domain is covered about once
    assert m["random_coverage"] < 0.5
    assert np.isfinite(m["physics_inspired_captures_per_1000_steps_std"])
