"""``marl_sampling._bitgen``: NumPy's uniform and standard-normal draws in numba, bit for bit."""

import numpy as np
import pytest

from marl_sampling import _bitgen as bg


def test_normals_are_numpys_bit_for_bit_tail_and_wedges_included():
    seeds = [0, 1, 2, 12345]
    gens = [np.random.default_rng(s) for s in seeds]
    twins = [np.random.default_rng(s) for s in seeds]
    out = np.empty((len(seeds), 250_000))
    bg.standard_normal(bg.handles(gens), out)
    want = np.stack([t.standard_normal(out.shape[1]) for t in twins])
    assert np.array_equal(out.view(np.int64), want.view(np.int64))
    # the ziggurat's tail starts at r = 3.654: a million draws reach it (p = 2.6e-4 each)
    assert np.abs(out).max() > bg.ziggurat_nor_r
    # the generators' states moved as NumPy's did: they continue in step
    for g, t in zip(gens, twins):
        assert g.standard_normal() == t.standard_normal() and g.random() == t.random()


def test_uniforms_are_numpys_and_each_row_has_its_own_generator():
    gens = [np.random.default_rng(s) for s in (5, 6, 7)]
    twins = [np.random.default_rng(s) for s in (5, 6, 7)]
    out = np.empty((3, 1000))
    bg.uniform(bg.handles(gens), out)
    assert np.array_equal(out, np.stack([t.random(1000) for t in twins]))
    assert not np.array_equal(out[0], out[1])
    flat = np.full(12, -1.0)
    starts, counts = np.array([0, 4, 4]), np.array([4, 0, 8])
    bg.uniform_ragged(bg.handles(gens), flat, starts, counts)
    assert np.array_equal(flat, np.concatenate([t.random(c) for t, c in zip(twins, counts)]))
    for g, t in zip(gens, twins):
        assert g.random() == t.random()


def test_a_step_before_reset_is_refused():
    from marl_sampling.envs.target_detection import TargetDetectionConfig, Task

    task = Task(TargetDetectionConfig(), 2)
    task.reset_copy(0, 3)
    with pytest.raises(ValueError, match="reset"):
        task.step(np.zeros((2, 10, 2)))


def test_a_copied_task_draws_from_its_own_generators():
    import copy

    from marl_sampling.envs.target_detection import TargetDetectionConfig, Task

    task = Task(TargetDetectionConfig(), 2)
    for i in range(2):
        task.reset_copy(i, 7 + i)
    twin = copy.deepcopy(task)
    before = [r["sensor"].bit_generator.state for r in task.rngs]
    twin.step(np.zeros((2, 10, 2)))
    assert [r["sensor"].bit_generator.state for r in task.rngs] == before
    assert [r["sensor"].bit_generator.state for r in twin.rngs] != before
    assert not np.array_equal(twin._h_sensor[:, 0], task._h_sensor[:, 0])
