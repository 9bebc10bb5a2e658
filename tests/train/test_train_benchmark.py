"""train.benchmark: a tiny run of the command (one task of the smoke suite, a few dozen
frames), its marl-eval results normalised with the stored reference, the resume of a cell from
its checkpoint, the pruning that keeps the folder small, the curves and the table."""

import json

import numpy as np
import pytest

from eval.leaderboard.reference import reference_path
from eval.leaderboard.stats import interval_estimates
from train import benchmark
from train.benchmarl import keep_if_best

TASK = "gp-smoke"
FLAGS = ["--tasks", TASK, "--algorithms", "mappo", "--seeds", "0",
         "--set", "n_envs=2", "frames_per_batch=24", "minibatch_size=12", "minibatch_iters=1",
         "norm_steps=4", "hidden=[8]"]  # fmt: skip


@pytest.fixture
def tiny(monkeypatch):
    monkeypatch.setitem(benchmark.TASKS, TASK, benchmark.TaskSpec(TASK, frames=48, eval_every=24))


def test_a_tiny_benchmark_writes_marl_eval_results_and_resumes_its_cell(tmp_path, tiny, capsys):
    root = tmp_path / "bench"
    assert benchmark.main([*FLAGS, "--root", str(root)]) == 0
    results = json.loads((root / "results.json").read_text())
    run = results["gp_coverage_v1"][TASK]["mappo"]["seed_0"]  # env -> task -> algorithm -> run
    steps = [run[f"step_{i}"] for i in range(len(run) - 2)]  # less absolute_metrics and cell
    assert [s["step_count"] for s in steps] == [24, 48]
    ref = json.loads(reference_path("smoke").read_text())["scenarios"][TASK]
    for s in steps:  # 0 random, 1 the best analytic baseline; lower errors are better
        values = s["mean_mapping_error"]
        assert len(values) == len(ref["seeds"])
        iqm = interval_estimates(values)["iqm"]
        expect = (ref["random"] - iqm) / (ref["random"] - ref["best"]["iqm"])
        assert s["normalised"] == pytest.approx(expect, rel=1e-12)
    assert run["absolute_metrics"]["mean_mapping_error"] == steps[-1]["mean_mapping_error"]
    assert run["cell"]["frames"] == 48 and run["cell"]["wall_time_s"] > 0
    assert (root / f"curves_{TASK}.png").stat().st_size > 1000
    table = (root / "table.md").read_text()
    assert f"| {TASK} | mappo | 1 | 48 |" in table
    cell = benchmark.cell_dir(root, TASK, "mappo", 0)
    manifest = json.loads((cell / "manifest.json").read_text())
    assert manifest["training"]["args"]["init_policy"] == ""  # from scratch
    assert manifest["training"]["benchmark"]["command"] == (
        f"python -m train.benchmark --algorithms mappo --tasks {TASK} --seeds 0"
    )
    assert manifest["training"]["normalisation"]["advantage"] is True
    first = sorted(p.name for p in cell.rglob("checkpoint_*.pt"))
    assert first == ["checkpoint_48.pt"]  # only the newest is kept

    # the same command with a larger budget resumes the cell from its checkpoint
    assert benchmark.main([*FLAGS, "--root", str(root), "--frames", "96"]) == 0
    assert "resuming at 48 frames" in capsys.readouterr().out
    run = json.loads((root / "results.json").read_text())["gp_coverage_v1"][TASK]["mappo"]
    counts = [v["step_count"] for k, v in run["seed_0"].items() if k.startswith("step_")]
    assert counts == [24, 48, 72, 96]
    assert len(list((cell / "benchmarl").iterdir())) == 1  # the same BenchMARL experiment
    assert sorted(p.name for p in cell.rglob("checkpoint_*.pt")) == ["checkpoint_96.pt"]
    assert [p.name for p in (cell / "checkpoints").iterdir()] == ["frames_96"]
    assert json.loads((cell / "cell.json").read_text())["frames"] == 96
    # a finished cell is skipped; --held-out scores it against random and the best baseline on
    # other seeds, each run normalised by their IQMs there
    assert benchmark.main([*FLAGS, "--root", str(root), "--frames", "96", "--held-out",
                           "500-501"]) == 0  # fmt: skip
    assert "resuming" not in capsys.readouterr().out
    held = json.loads((root / "held_out.json").read_text())[TASK]
    assert held["seeds"] == [500, 501] and held["baseline"] == ref["best"]["policy"]

    def iqm_of(spec):
        (path,) = [p for p in (root / "held_out").glob("*.json") if f"__{spec}__" in p.name]
        res = json.loads(path.read_text())
        assert sorted(e["seed"] for e in res["episodes"]) == [500, 501]
        return interval_estimates([e["metrics"]["mean_mapping_error"] for e in res["episodes"]])

    lo, hi = iqm_of("random")["iqm"], iqm_of(ref["best"]["policy"])["iqm"]
    mine = [p for p in (root / "held_out").glob("*.json") if "policy_" in p.name]
    assert len(mine) == 1
    res = json.loads(mine[0].read_text())
    value = interval_estimates([e["metrics"]["mean_mapping_error"] for e in res["episodes"]])
    expect = (lo - value["iqm"]) / (lo - hi)
    assert held["mappo"]["seed_0"] == pytest.approx(expect, rel=1e-12)
    run = json.loads((root / "results.json").read_text())["gp_coverage_v1"][TASK]["mappo"]
    assert run["seed_0"]["absolute_metrics"]["held_out_normalised"] == held["mappo"]["seed_0"]
    assert "(1 runs)" in (root / "table.md").read_text()
    # carried on, the cell has a new actor at the same path: scored anew, not the stored episodes
    assert benchmark.main([*FLAGS, "--root", str(root), "--frames", "120", "--held-out",
                           "500-501"]) == 0  # fmt: skip
    mine = [p for p in (root / "held_out").glob("*.json") if "policy_" in p.name]
    assert len(mine) == 2
    newest = max(mine, key=lambda p: p.stat().st_mtime)
    res = json.loads(newest.read_text())
    value = interval_estimates([e["metrics"]["mean_mapping_error"] for e in res["episodes"]])
    held = json.loads((root / "held_out.json").read_text())[TASK]
    assert held["mappo"]["seed_0"] == pytest.approx((lo - value["iqm"]) / (lo - hi), rel=1e-12)


def test_the_interval_over_seeds_is_the_leaderboards_and_bad_names_exit_2(tmp_path, capsys):
    scores = np.array([0.1, 0.5, 0.9, 1.3])
    iqm, lo, hi = benchmark.iqm_interval(scores)
    assert iqm == pytest.approx(0.7) and lo < iqm < hi  # the middle two of four
    assert benchmark.main(["--tasks", "nope", "--root", str(tmp_path)]) == 2
    assert "unknown tasks ['nope']" in capsys.readouterr().err
    assert benchmark.main(["--set", "nope=1", "--root", str(tmp_path), "--report-only"]) == 2


def test_a_task_that_selects_the_best_evaluation_keeps_and_scores_that_actor(tmp_path, monkeypatch):
    spec = benchmark.TaskSpec(TASK, frames=96, eval_every=24, select="best")
    monkeypatch.setitem(benchmark.TASKS, TASK, spec)
    root = tmp_path / "bench"
    assert benchmark.main([*FLAGS, "--root", str(root), "--held-out", "500-501"]) == 0
    cell = benchmark.cell_dir(root, TASK, "mappo", 0)
    curve = json.loads((cell / "training_curve.json").read_text())
    iqms = [interval_estimates(v)["iqm"] for v in curve["values"]]
    frames = [t // benchmark._n_agents(cell) for t in curve["timesteps"]]  # agent-steps / N
    selection = json.loads((cell / "best" / "selection.json").read_text())
    assert selection["frames"] == frames[int(np.argmin(iqms))]  # mapping error: lower is better
    assert selection["iqm"] == pytest.approx(min(iqms), rel=1e-12)
    manifest = json.loads((cell / "best" / "manifest.json").read_text())
    assert manifest["trained_frames"] == selection["frames"]
    assert manifest["training"]["benchmark"]["selected"]["frames"] == selection["frames"]
    run = json.loads((root / "results.json").read_text())["gp_coverage_v1"][TASK]["mappo"]
    assert run["seed_0"]["absolute_metrics"]["step_count"] == selection["frames"]
    (mine,) = [p for p in (root / "held_out").glob("*.json") if "policy_" in p.name]
    assert "best" in json.loads(mine.read_text())["policy"]
    assert "mappo (best evaluation)" in (root / "table.md").read_text()


def test_keep_if_best_keeps_the_better_actor_in_the_metrics_direction(tmp_path):
    exports = []
    for i in range(3):
        export = tmp_path / f"frames_{i}"
        export.mkdir()
        (export / "weights.safetensors").write_text(str(i))
        exports.append(export)
    out = tmp_path / "run"
    out.mkdir()
    # gp_coverage_v1's mapping error: lower is better; a tie keeps the earlier actor
    assert keep_if_best(out, exports[0], [0.3, 0.3, 0.3, 0.3], 10, "gp_coverage_v1")
    assert keep_if_best(out, exports[1], [0.2, 0.2, 0.2, 0.2], 20, "gp_coverage_v1")
    assert not keep_if_best(out, exports[2], [0.2, 0.2, 0.2, 0.2], 30, "gp_coverage_v1")
    assert (out / "best" / "weights.safetensors").read_text() == "1"
    assert json.loads((out / "best" / "selection.json").read_text())["frames"] == 20
    # target detection's captures: higher is better
    out2 = tmp_path / "run2"
    out2.mkdir()
    assert keep_if_best(out2, exports[0], [1.0, 1.0], 10, "target_detection_v0")
    assert not keep_if_best(out2, exports[1], [0.5, 0.5], 20, "target_detection_v0")
    assert keep_if_best(out2, exports[2], [2.0, 2.0], 30, "target_detection_v0")
    assert (out2 / "best" / "weights.safetensors").read_text() == "2"
    assert not (out2 / "best.partial").exists()


def test_a_task_spec_refuses_an_unknown_selection():
    with pytest.raises(ValueError, match="select"):
        benchmark.TaskSpec("td-learn", frames=10, eval_every=5, select="median")
