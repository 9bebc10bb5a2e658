"""First use by several processes on one empty numba cache (``tests/cache_race.py``): a small
round here; ``python -m tests.cache_race`` runs every env, several rounds."""

import pytest

from tests import cache_race


@pytest.mark.slow
def test_processes_starting_together_on_an_empty_cache_all_succeed(tmp_path):
    results = cache_race.run_round(["pitch_stand_v0", "target_detection_v0"], 3, tmp_path)
    assert [code for code, _ in results] == [0, 0, 0], [err for _, err in results]
    assert any(tmp_path.rglob("*.nbi"))  # they did compile into the shared folder
