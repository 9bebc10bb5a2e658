"""train/remap_gp_v1: a gp_coverage_v0 actor onto gp_coverage_v1's observation layout."""

import numpy as np
import pytest

import marl_sampling
from eval.leaderboard.policies import make_policy
from train.common import write_policy_dir
from train.remap_gp_v1 import remap, remap_first_layer

CFG = {"n_vehicles": 4, "horizon": 6, "grid_n": 8}


def _layouts(cfg):
    envs = [marl_sampling.make(e, **cfg) for e in ("gp_coverage_v0", "gp_coverage_v1")]
    return [e.observation_layout for e in envs]


def test_the_columns_map_by_name_and_the_slots_take_the_teammates_mean():
    lay0, lay1 = _layouts({**CFG, "n_vehicles": 5})
    rng = np.random.default_rng(0)
    w0 = rng.normal(size=(7, 64))
    w1 = remap_first_layer(w0, lay0, lay1)
    assert w1.shape == (7, 65)
    for part in ("crop", "position", "local", "time"):
        np.testing.assert_array_equal(w1[:, lay1[part]], w0[:, lay0[part]])
    t0 = w0[:, lay0["teammates"]]  # (dx, dy) of the four teammates in agent order
    mean = (t0[:, 0::2].mean(axis=1), t0[:, 1::2].mean(axis=1))
    t1 = w1[:, lay1["teammates"]]
    for k in range(3):
        np.testing.assert_allclose(t1[:, 2 * k], mean[0])
        np.testing.assert_allclose(t1[:, 2 * k + 1], mean[1])
    np.testing.assert_array_equal(t1[:, 6:], 0.0)  # the masks
    with pytest.raises(ValueError, match="inputs"):
        remap_first_layer(w0[:, :60], lay0, lay1)


def test_a_teammate_symmetric_actor_acts_the_same_on_v1(tmp_path):
    """With N - 1 = K = 3 teammates and the same weights for every teammate, the sum over the
    teammates does not depend on their order: the remapped actor on v1 gives the v0 actor's
    actions on v0, step for step (the episodes are the same but for the layout)."""
    lay0, _ = _layouts(CFG)
    rng = np.random.default_rng(1)
    w = rng.normal(scale=0.3, size=(16, 49 + 2 + 6 + 5))
    pair = rng.normal(scale=0.3, size=(16, 2))
    w[:, lay0["teammates"]] = np.tile(pair, 3)
    arrays = {
        "pi.0.weight": w, "pi.0.bias": rng.normal(size=16),
        "pi.1.weight": rng.normal(scale=0.3, size=(2, 16)), "pi.1.bias": np.zeros(2),
    }  # fmt: skip
    src, out = tmp_path / "v0", tmp_path / "v1"
    write_policy_dir(src, arrays, "gp_coverage_v0", [16], extra={"config": CFG})
    remap(src, out)
    envs = [marl_sampling.make(e, **CFG) for e in ("gp_coverage_v0", "gp_coverage_v1")]
    pols = [make_policy(f"policy:{p}", e) for p, e in zip((src, out), envs)]
    obs = [e.reset(seed=2)[0] for e in envs]
    while envs[0].agents:
        acts = [p.act(o) for p, o in zip(pols, obs)]
        a0, a1 = (np.array(list(a.values())) for a in acts)
        np.testing.assert_allclose(a0, a1, rtol=1e-5, atol=1e-6)
        obs = [e.step(a)[0] for e, a in zip(envs, acts)]
    with pytest.raises(ValueError, match="not 'gp_coverage_v0'"):
        remap(out, tmp_path / "again")
