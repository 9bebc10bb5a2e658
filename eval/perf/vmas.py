"""Decisions/s of the benchmark's MAPPO cell against BenchMARL's MAPPO on VMAS navigation:
``python -m eval.perf vmas`` (or ``python -m eval.perf.vmas [--batches B] [--task td-learn]``).

Both runs use one BenchMARL ``ExperimentConfig``, the one ``train.benchmark`` gives the cell
(``train.benchmarl.experiment_config`` of the cell's arguments: ``ALGORITHM_SETTINGS["mappo"]``,
50 copies, 5,000 frames per batch, 4 passes of minibatches of 500; evaluation off), BenchMARL's
MAPPO yaml and an MLP 64 x 64, torch on one thread, in one process one after the other:

* the cell: ``train.benchmarl.train`` on the task's scenario config (its ``action_repeat``: one
  frame is one decision of k env steps), the normalisers on, as the benchmark trains;
* VMAS: ``benchmarl.environments.VmasTask.NAVIGATION`` with its yaml (3 agents, 100 steps; one
  frame is one VMAS step, VMAS's own decision).

Figures: frames (decisions of one env copy) per second end to end, per CPU second of this
process inside ``Experiment.run`` (what other processes on a shared machine slow least) and per
wall second, and their split into BenchMARL's ``timers/collection_time`` and
``timers/training_time``;
for the cell, the part of the collection spent inside the vector env's ``step`` (the held
physics and estimation of k steps, ``TeamVectorEnv.step``), the rest being the policy's forward
passes and TorchRL's and BenchMARL's bookkeeping.
"""

from __future__ import annotations

import eval.perf.threads  # noqa: F401  (first: one thread before numpy loads)

# isort: split

import argparse
import contextlib
import dataclasses
import pathlib
import sys
import tempfile
import time

from marl_sampling.envs import vector
from train import benchmark, benchmarl, common


@contextlib.contextmanager
def timed_run():
    """While the block runs: the CPU seconds of this process inside BenchMARL's
    ``Experiment.run`` (``["cpu_s"]``) and, within it, the wall seconds inside
    ``TeamVectorEnv.step`` (``["env_step_s"]``; what runs before ``run``, such as the
    normalisers' random rollouts, is not counted)."""
    from benchmarl.experiment import Experiment

    spent = {"cpu_s": 0.0, "env_step_s": 0.0, "inside": False}
    step, run = vector.TeamVectorEnv.step, Experiment.run

    def timed_step(self, actions):
        start = time.perf_counter()
        try:
            return step(self, actions)
        finally:
            if spent["inside"]:
                spent["env_step_s"] += time.perf_counter() - start

    def timed_experiment_run(self, *args, **kwargs):
        spent["inside"], start = True, time.process_time()
        try:
            return run(self, *args, **kwargs)
        finally:
            spent["cpu_s"] += time.process_time() - start
            spent["inside"] = False

    vector.TeamVectorEnv.step, Experiment.run = timed_step, timed_experiment_run
    try:
        yield spent
    finally:
        vector.TeamVectorEnv.step, Experiment.run = step, run


def cell(task: str, batches: int, out) -> tuple[dict, object]:
    """The benchmark's MAPPO cell on ``task`` for ``batches`` batches: (figures, its Args)."""

    args = benchmark.cell_args(benchmark.TASKS[task], "mappo", 0, out)
    args = dataclasses.replace(args, frames=batches * args.frames_per_batch, evaluate=False)
    with timed_run() as spent:
        r = benchmarl.train(args)
    return {
        "frames": r["frames"],
        "agents": r["n_agents"],
        "wall_s": r["wall_time_s"],
        "cpu_s": spent["cpu_s"],
        "collection_s": r["collection_time"],
        "training_s": r["training_time"],
        "env_step_s": spent["env_step_s"],
    }, args


def vmas(args, batches: int, out) -> dict:
    """BenchMARL's MAPPO on VMAS navigation under the cell's ``ExperimentConfig``."""
    from benchmarl.algorithms import MappoConfig
    from benchmarl.environments import VmasTask
    from benchmarl.experiment import Experiment

    folder = pathlib.Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    vargs = dataclasses.replace(args, frames=batches * args.frames_per_batch, evaluate=False)
    task = VmasTask.NAVIGATION.get_from_yaml()
    exp = Experiment(
        task=task,
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=benchmarl.model_config(vargs),
        seed=0,
        config=benchmarl.experiment_config(vargs, folder),
    )
    with timed_run() as spent:
        start = time.perf_counter()
        exp.run()
        wall = time.perf_counter() - start
    t = benchmarl.timers(exp.folder_name)
    return {
        "frames": int(exp.total_frames),
        "agents": len(exp.group_map["agents"]),
        "wall_s": wall,
        "cpu_s": spent["cpu_s"],
        "collection_s": t["collection_time"],
        "training_s": t["training_time"],
    }


def rows(label: str, r: dict) -> list[tuple[str, float]]:
    out = [
        (f"{label}: end to end (decisions per CPU second)", r["frames"] / r["cpu_s"]),
        (f"{label}: end to end (decisions/s, wall)", r["frames"] / r["wall_s"]),
        (f"{label}: collection (decisions/s)", r["frames"] / r["collection_s"]),
        (f"{label}: updates (decisions/s)", r["frames"] / r["training_s"]),
        (f"{label}: end to end (agent-steps/s)", r["frames"] * r["agents"] / r["wall_s"]),
    ]
    if "env_step_s" in r:
        share = r["env_step_s"] / r["collection_s"]
        out.append((f"{label}: share of the collection's wall time in the env's step", share))
    return out


def perf_vmas(batches: int = 3, task: str = "td-learn") -> list[tuple[str, float]]:
    common.set_torch_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        ours, args = cell(task, batches, pathlib.Path(tmp) / "cell")
        theirs = vmas(args, batches, pathlib.Path(tmp) / "vmas")
    out = rows(f"{task} MAPPO cell", ours) + rows("VMAS navigation MAPPO", theirs)
    for clock in ("cpu_s", "wall_s"):
        ratio = (ours["frames"] / ours[clock]) / (theirs["frames"] / theirs[clock])
        out.append((f"cell / VMAS, end-to-end decisions per {clock[:-2]} second", ratio))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m eval.perf.vmas",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--batches", type=int, default=3)
    parser.add_argument("--task", default="td-learn")
    a = parser.parse_args(argv)
    for name, value in perf_vmas(a.batches, a.task):
        print(f"{name}: {value:,.3f}" if value < 10 else f"{name}: {value:,.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
