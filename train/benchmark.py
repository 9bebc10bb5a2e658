"""The benchmark: BenchMARL's algorithms x scenarios x training seeds, from scratch.

    python -m train.benchmark [--algorithms mappo ippo masac] [--tasks td-learn ...] \\
        [--seeds 0 1 2] [--root docs/benchmark] [--frames N] [--report-only] [--help]

(also ``marl-sampling benchmark``). Every cell (algorithm, task, seed) is one run of
``train.benchmarl`` from scratch (no behaviour cloning, no teacher, no initial policy) for the
task's fixed frame budget (``TASKS``: frames are decisions of one env copy), with the settings of
``ALGORITHM_SETTINGS`` and the normalisers of ``train.benchmarl`` (on by default). A task is a
scenario of a suite (``eval/leaderboard/suites``): training uses its config (plus the task's
training-only ``train_config``, e.g. a shaping reward), and every ``eval_every`` frames the
exported actor is evaluated on the scenario's public seeds in the scenario's own config
(``train.common.Evaluator``, no baseline run: the scores are normalised with the suite's stored
reference, ``eval.leaderboard.reference.normalised_score``: 0 random, 1 the best analytic baseline).

Checkpoints and resume. A cell lives in ``ROOT/checkpoints/TASK/ALGORITHM/seed_S/`` (the
``train.benchmarl`` run folder). Running the command again resumes every cell that has not
reached its budget from its last BenchMARL checkpoint (``train.benchmarl --resume``) and skips
finished ones; after each cell only the newest checkpoint and the newest exported actor are
kept, and the BenchMARL logs are left out of git (``ROOT/checkpoints/.gitignore``), so that the
folder can be committed and resumed from a fresh checkout. ``--max-minutes`` stops starting new
cells after that long (a cell started runs to its budget or to the next checkpoint of a
``--chunk``).

Outputs (``--root``, default ``docs/benchmark``), rewritten after every cell and by
``--report-only``:

* ``results.json``: marl-eval's layout, environment (env id) -> task (scenario id) ->
  algorithm -> run (``seed_S``) -> ``step_I`` (``step_count``: frames; the primary metric's
  per-episode values; ``normalised``: their normalised score) and ``absolute_metrics`` (the last
  evaluation);
* ``curves_TASK.png``: per algorithm, the IQM over seeds of the normalised score against frames
  with its 95% stratified-bootstrap interval (rliable), random (0), the best analytic baseline
  (1) and the other stored baselines as horizontal lines;
* ``table.md``: normalised IQM over seeds [95% interval] of the last evaluation, per algorithm
  and task, with frames and wall time per cell (also written into ``README.md`` between
  ``TABLE_START`` and ``TABLE_END`` where it has them).

A cell's policy is its final actor, or, for a task with ``select="best"``, the actor of its
best evaluation on the scenario's public seeds (``train.benchmarl --keep-best``, kept in the
cell's ``best/`` while it trains): the public seeds select, the held-out seeds below score, and
the table's public-seeds column is then that best evaluation (optimistic by construction).

``--held-out FIRST-LAST`` evaluates every finished cell's policy, ``random`` and the
task's best analytic baseline on those seeds (``eval.leaderboard.run``; result files under
``ROOT/held_out/``, resumed, kept out of git) and adds each run's score, normalised by random
(0) and that baseline (1) on the same seeds, to ``held_out.json``, ``results.json``
(``absolute_metrics.held_out_normalised``) and the table.

A run's normalised score at an evaluation is the IQM over the scenario's episodes (as the
stored reference is made) normalised; across seeds the IQM and its 95% interval are rliable's
for one task (``eval.leaderboard.stats.interval_estimates``: the stratified bootstrap over runs).
"""

from __future__ import annotations

import marl_sampling  # noqa: F401  (first: the numerics mode, before numpy loads)

# isort: split

import argparse
import dataclasses
import hashlib
import json
import pathlib
import shutil
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from eval.leaderboard.policies import read_manifest
from eval.leaderboard.reference import load_references, normalised_score
from eval.leaderboard.results import runs_file_name
from eval.leaderboard.run import run as run_scenario
from eval.leaderboard.stats import interval_estimates
from eval.leaderboard.suites import get_scenario
from eval.metrics import higher_is_better, primary
from eval.provenance import hardware, write_atomic
from train import benchmarl, common
from train.benchmarl import last_checkpoint

DEFAULT_ROOT = "docs/benchmark"


@dataclass(frozen=True)
class TaskSpec:
    """One task of the benchmark: a suite scenario and how long to train on it."""

    scenario: str
    frames: int
    """the frame budget (decisions of one env copy) of every cell"""
    eval_every: int
    """frames between evaluations on the scenario's public seeds"""
    train_config: dict = field(default_factory=dict)
    """env config for training only, over the scenario's (rewards; never in evaluation)"""
    settings: dict = field(default_factory=dict)
    """train.benchmarl fields of this task over ``ALGORITHM_SETTINGS`` (a learning-rate
    schedule, for example)"""
    select: str = "last"
    """the cell's policy: ``last`` (the actor at the end of training) or ``best`` (the actor of
    the evaluation with the best IQM on the scenario's public seeds, ``train.benchmarl
    --keep-best``: the public seeds select, the held-out seeds score)"""

    def __post_init__(self):
        if self.select not in SELECTIONS:
            raise ValueError(f"TaskSpec.select must be one of {SELECTIONS}, got {self.select!r}")


SELECTIONS = ("last", "best")


#: the step size of the dissertation-scale tasks: 3e-4 falling linearly to a tenth over the run.
#: At the on-policy default 1e-3 (``ON_POLICY``) cells of td-fig4-4, proximity-flight and
#: gp-fig5-7 learned and then fell back, two of them far below random (docs/benchmark/README.md)
FALLING_STEP = {"lr": 3e-4, "lr_schedule": "linear", "lr_final": 0.1}

#: the benchmark's tasks, by scenario id. The learnable tier (suite ``learn``) fixes the decision
#: interval in the scenario; on the dissertation's scenarios, which act every step, training
#: holds each action for k steps (``action_repeat`` in ``train_config``) and the policy is
#: evaluated at its own k (``eval.leaderboard.policies.evaluation_config``).
TASKS = {
    # the dense expected-information-gain term of the env's reward (4.7)-(4.10), on top of the
    # sparse capture reward: it pays for covering the small domain, where the static targets are
    # a constant step size for the first half, then a linear fall to a tenth (the curves at a
    # constant step size flatten from about 300k frames, at 0.9 to 1.0 of the baseline)
    "td-learn": TaskSpec(
        "td-learn",
        frames=1_000_000,
        eval_every=25_000,
        train_config={"info_gain_weight": 1.0},
        settings={"lr_schedule": "linear", "lr_final": 0.1, "lr_decay_from": 500_000},
    ),
    "proximity-learn": TaskSpec("proximity-learn", frames=300_000, eval_every=30_000),
    "gp-learn": TaskSpec("gp-learn", frames=150_000, eval_every=15_000),
    "td-fig4-4": TaskSpec(
        "td-fig4-4",
        frames=300_000,
        eval_every=25_000,
        # the env's potential-based shaping on the tracker's evidence in each agent's own
        # footprint (gamma per decision, the learner's): pays for the frames that lead to a
        # capture, which the sparse capture reward (~2 per episode) does not
        train_config={"action_repeat": 10, "shaping_weight": 0.5, "shaping_gamma": 0.99},
        # the curve still swings between evaluations (30 episodes with about 2 captures each),
        # so the cell's policy is its best evaluation, as on the other two
        settings=FALLING_STEP,
        select="best",
    ),
    "proximity-flight": TaskSpec(
        "proximity-flight",
        frames=300_000,
        eval_every=25_000,
        train_config={"action_repeat": 5},
        settings=FALLING_STEP,
        select="best",
    ),
    "gp-fig5-7": TaskSpec(
        "gp-fig5-7",
        frames=200_000,
        eval_every=20_000,
        settings=FALLING_STEP,
        select="best",
    ),
}

#: train.benchmarl flags per algorithm (BenchMARL's yaml defaults otherwise)
ON_POLICY = {"n_envs": 50, "frames_per_batch": 5000, "minibatch_size": 500,
             "minibatch_iters": 4, "lr": 1e-3}  # fmt: skip
OFF_POLICY = {"n_envs": 50, "frames_per_batch": 1000, "optimizer_steps": 100,
              "train_batch_size": 256, "memory_size": 100_000, "lr": 3e-4}  # fmt: skip
ALGORITHM_SETTINGS = {"mappo": ON_POLICY, "ippo": ON_POLICY, "masac": OFF_POLICY,
                      "isac": OFF_POLICY}  # fmt: skip
ALGORITHMS = ("mappo", "ippo", "masac")


def cell_dir(root, task: str, algorithm: str, seed: int) -> pathlib.Path:
    return pathlib.Path(root) / "checkpoints" / task / algorithm / f"seed_{seed}"


def cell_policy(seed_dir: pathlib.Path, task: TaskSpec) -> pathlib.Path:
    """The policy directory of a finished cell: the cell itself (its final actor) or, for a task
    that selects the best evaluation, its ``best/`` copy."""

    return seed_dir / "best" if task.select == "best" else seed_dir


def cell_args(task: TaskSpec, algorithm: str, seed: int, out, frames=None, overrides=None):
    """The ``train.benchmarl`` arguments of a cell (``overrides``: more of its fields)."""

    scenario = get_scenario(task.scenario)
    config = {**scenario.config, **task.train_config}
    settings = {**ALGORITHM_SETTINGS[algorithm], **task.settings, **(overrides or {})}
    settings.setdefault("keep_best", task.select == "best")
    return benchmarl.Args(
        algorithm=algorithm,
        task=scenario.env,
        config=[f"{key}={json.dumps(v)}" for key, v in config.items()],
        frames=int(frames or task.frames),
        seed=int(seed),
        out=str(out),
        eval_every=int(settings.pop("eval_every", task.eval_every)),
        eval_episodes=len(scenario.seeds),
        eval_scenario=scenario.id,
        eval_baseline=False,
        benchmarl_eval_episodes=1,
        keep_checkpoints=1,
        progress=False,
        **settings,
    )


def frames_done(out: pathlib.Path) -> int:
    """Frames of a cell's newest BenchMARL checkpoint (0: none)."""

    path = last_checkpoint(out)
    return 0 if path is None else int(path.stem.split("_")[-1])


def prune(out: pathlib.Path) -> None:
    """Keep only the newest exported actor under ``out/checkpoints`` and the newest BenchMARL
    checkpoint (BenchMARL's ``keep_checkpoints`` forgets those of an earlier, resumed run)."""

    def newest_only(paths):
        found = sorted((int(p.stem.split("_")[-1]), p) for p in paths)
        for _, path in found[:-1]:
            shutil.rmtree(path) if path.is_dir() else path.unlink()

    newest_only((out / "checkpoints").glob("frames_*"))
    newest_only((out / "benchmarl").glob("*/checkpoints/checkpoint_*.pt"))


def record_benchmark(out: pathlib.Path, task: TaskSpec, algorithm: str, seed: int) -> None:
    """Add to the cell's exported manifest (``training.benchmark``) that this command trained it:
    its task's spec and the command that reproduces the cell (from scratch: no initial policy,
    no teacher; ``training.args`` holds every ``train.benchmarl`` flag)."""

    record = {
        "trainer": "train.benchmark",
        "command": f"python -m train.benchmark --algorithms {algorithm} --tasks {task.scenario} "
        f"--seeds {seed}",
        "task": dataclasses.asdict(task),
        "algorithm": algorithm,
        "seed": int(seed),
        "from_scratch": True,
    }
    selection = out / "best" / "selection.json"
    for path in (out / "manifest.json", out / "best" / "manifest.json"):
        if not path.exists():
            continue
        manifest = json.loads(path.read_text())
        manifest["training"]["benchmark"] = dict(record)
        if path.parent.name == "best" and selection.exists():
            manifest["training"]["benchmark"]["selected"] = json.loads(selection.read_text())
        write_atomic(path, manifest)


def run_cell(task: TaskSpec, algorithm: str, seed: int, root, frames=None, overrides=None,
             say=print) -> dict:  # fmt: skip
    """Train one cell to its budget (resumed where it has a checkpoint); returns its record
    (frames, wall time) also kept in ``cell.json``."""

    out = cell_dir(root, task.scenario, algorithm, seed)
    args = cell_args(task, algorithm, seed, out, frames, overrides)
    done = frames_done(out) if (out / "args.json").exists() else 0
    record_path = out / "cell.json"
    record = json.loads(record_path.read_text()) if record_path.exists() else {"wall_time_s": 0.0}
    if done >= args.frames:
        return record
    if done:
        say(f"{task.scenario} {algorithm} seed {seed}: resuming at {done} frames")
        args = dataclasses.replace(args, resume=True)
    else:
        say(f"{task.scenario} {algorithm} seed {seed}: from scratch to {args.frames} frames")
        if out.exists():
            shutil.rmtree(out)  # a start that left no checkpoint
    start = time.perf_counter()
    result = benchmarl.train(args)
    wall = time.perf_counter() - start
    prune(out)
    record_benchmark(out, task, algorithm, seed)
    record = {
        "task": task.scenario,
        "algorithm": algorithm,
        "seed": int(seed),
        "frames": int(result["frames"]),
        "agent_steps": int(result["agent_steps"]),
        # BenchMARL's training time (collection, updates, evaluations), kept in its checkpoints
        # across resumes and sessions; the processes' wall time below counts only what this
        # folder saw finish
        "wall_time_s": round(float(result["total_time_s"]), 1),
        "process_wall_time_s": round(float(record.get("process_wall_time_s", 0.0)) + wall, 1),
        "collection_time_s": round(
            float(record.get("collection_time_s", 0.0)) + result["collection_time"], 1
        ),
        "training_time_s": round(
            float(record.get("training_time_s", 0.0)) + result["training_time"], 1
        ),
        "hardware": _hardware(),
    }

    write_atomic(record_path, record)
    say(f"{task.scenario} {algorithm} seed {seed}: {record['frames']} frames in "
        f"{record['wall_time_s']:.0f} s")  # fmt: skip
    return record


def _hardware() -> str:
    return hardware()


# results ---------------------------------------------------------------------------------------


def run_score(values, scenario, metric: str, references: dict):
    """The normalised score of one evaluation (per-episode ``values``): their IQM normalised
    with the stored reference (None where it cannot normalise)."""

    score, _ = normalised_score(interval_estimates(values)["iqm"], scenario, metric, references)
    return score


def collect(root, tasks=None, algorithms=None) -> dict:
    """The marl-eval results of every cell under ``root/checkpoints`` (see the docstring)."""

    references = load_references()
    results: dict = {}
    base = pathlib.Path(root) / "checkpoints"
    for curve_path in sorted(base.glob("*/*/seed_*/training_curve.json")):
        seed_dir = curve_path.parent
        algorithm, task = seed_dir.parent.name, seed_dir.parent.parent.name
        if (tasks and task not in tasks) or (algorithms and algorithm not in algorithms):
            continue
        scenario = get_scenario(task)
        metric = primary(scenario.env)
        curve = json.loads(curve_path.read_text())
        n_agents = _n_agents(seed_dir)
        run = {}
        for i, (steps, values) in enumerate(zip(curve["timesteps"], curve["values"])):
            run[f"step_{i}"] = {
                "step_count": int(steps) // n_agents,
                metric: [float(v) for v in values],
                "normalised": run_score(values, scenario, metric, references),
            }
        if not run:
            continue
        last = run[f"step_{selected_step(seed_dir, run)}"]
        run["absolute_metrics"] = {metric: last[metric], "normalised": last["normalised"],
                                   "step_count": last["step_count"]}  # fmt: skip
        cell = seed_dir / "cell.json"
        if cell.exists():
            run["cell"] = json.loads(cell.read_text())
        results.setdefault(scenario.env, {}).setdefault(task, {}).setdefault(algorithm, {})[
            seed_dir.name
        ] = run
    return results


def selected_step(seed_dir: pathlib.Path, run: dict) -> int:
    """The index of the cell's policy among a run's evaluations (``run``: ``step_I`` entries):
    the last, or the one ``best/selection.json`` names for a task that selects the best."""

    steps = [run[f"step_{i}"]["step_count"] for i in range(len(run))]
    task = TASKS.get(seed_dir.parent.parent.name)
    selection = seed_dir / "best" / "selection.json"
    if task is not None and task.select == "best" and selection.exists():
        frames = json.loads(selection.read_text())["frames"]
        if frames in steps:
            return steps.index(frames)
    return len(steps) - 1


def _n_agents(seed_dir: pathlib.Path) -> int:
    manifest = seed_dir / "manifest.json"
    if not manifest.exists():
        exports = sorted(seed_dir.glob("checkpoints/frames_*/manifest.json"))
        manifest = exports[-1] if exports else None
    if manifest is None:
        return 1
    m = json.loads(manifest.read_text())
    return max(1, int(m["trained_timesteps"]) // max(1, int(m["trained_frames"])))


def iqm_interval(scores: np.ndarray) -> tuple[float, float, float]:
    """The IQM over runs of one task (``scores`` (runs,)) and its 95% bootstrap interval:
    rliable's estimates for one task (``eval.leaderboard.stats.interval_estimates``, whose
    stratified bootstrap over runs is then a plain one, with its own seeded generator)."""

    est = interval_estimates(scores)
    return est["iqm"], est["ci_low"], est["ci_high"]


def task_curves(results: dict, task: str) -> dict:
    """algorithm -> (frames, IQM, low, high) over the seeds evaluated at every step."""
    out = {}
    for env_tasks in results.values():
        for algorithm, runs in env_tasks.get(task, {}).items():
            by_step: dict[int, list] = {}
            for run in runs.values():
                for key, point in run.items():
                    if key.startswith("step_") and point["normalised"] is not None:
                        by_step.setdefault(point["step_count"], []).append(point["normalised"])
            rows = [(f, *iqm_interval(np.array(v))) for f, v in sorted(by_step.items())]
            if rows:
                out[algorithm] = tuple(np.array(c) for c in zip(*rows))
    return out


def held_out(root, seeds: list[int], tasks=None, algorithms=None, workers=1) -> dict:
    """Every finished cell's final actor, random and the task's best analytic baseline (the
    stored reference's) on ``seeds`` of the cell's scenario (``eval.leaderboard.run``, resumable
    result files under ``root/held_out/``): task -> {"seeds", "random", "best", "baseline",
    algorithm: {run: normalised}}, each run's episode IQM normalised by random's (0) and the
    baseline's (1) on the same seeds."""

    root = pathlib.Path(root)
    folder = root / "held_out"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / ".gitignore").write_text(
        "# eval.leaderboard.run's result files: reproducible, large\n*\n"
    )
    seeds_file = folder / "seeds.json"
    seeds_file.write_text(json.dumps([int(s) for s in seeds]))
    references = load_references()

    def iqm(task, spec, weights=None):
        path = folder / runs_file_name(task, spec, seeds)
        if weights is not None:  # a cell carried on writes a new actor at the same path
            digest = hashlib.sha256(weights.read_bytes()).hexdigest()[:12]
            path = path.with_name(f"{path.stem}__{digest}{path.suffix}")
        res = run_scenario(
            task, spec, path, seeds_file=str(seeds_file), workers=workers, progress=False
        )
        metric = primary(get_scenario(task).env)
        return interval_estimates([e["metrics"][metric] for e in res["episodes"]])["iqm"]

    out = {}
    base = root / "checkpoints"
    for cell in sorted(base.glob("*/*/seed_*/cell.json")):
        seed_dir = cell.parent
        algorithm, task = seed_dir.parent.name, seed_dir.parent.parent.name
        if (tasks and task not in tasks) or (algorithms and algorithm not in algorithms):
            continue
        if task not in TASKS or json.loads(cell.read_text())["frames"] < TASKS[task].frames:
            continue  # only finished cells
        if task not in out:
            ref = references[task]
            sign = 1.0 if higher_is_better(get_scenario(task).env, ref["metric"]) else -1.0
            lo, hi = iqm(task, "random"), iqm(task, ref["best"]["policy"])
            out[task] = {"seeds": [int(s) for s in seeds], "random": lo, "best": hi,
                         "baseline": ref["best"]["policy"], "sign": sign}  # fmt: skip
        t = out[task]
        policy = cell_policy(seed_dir, TASKS[task])
        value = iqm(task, f"policy:{policy}", policy / read_manifest(policy).weights)
        gap = t["sign"] * (t["best"] - t["random"])
        score = t["sign"] * (value - t["random"]) / gap if gap > 0 else None
        t.setdefault(algorithm, {})[seed_dir.name] = score
    return out


def plot(results: dict, task: str, path) -> None:
    """The learning curves of ``task`` (see the docstring) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenario = get_scenario(task)
    ref = load_references().get(task)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for algorithm, (frames, iqm, lo, hi) in sorted(task_curves(results, task).items()):
        (line,) = ax.plot(frames, iqm, label=algorithm)
        ax.fill_between(frames, lo, hi, color=line.get_color(), alpha=0.2)
    ax.axhline(0.0, color="k", ls=":", lw=1, label="random")
    if ref is not None and ref.get("best"):
        ax.axhline(1.0, color="k", ls="--", lw=1, label=f"{ref['best']['policy']} (best analytic)")
        for name, value in sorted(ref["baselines"].items()):
            if name in ("random", ref["best"]["policy"]):
                continue
            score, _ = normalised_score(value, scenario, ref["metric"], {task: ref})
            if score is not None:
                ax.axhline(score, color="grey", ls="-.", lw=1, label=name)
    ax.set_xlabel("frames (decisions of one env copy)")
    ax.set_ylabel("normalised score (IQM over seeds, 95% CI)")
    ax.set_title(f"{task} ({scenario.env})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def last_step(run: dict) -> dict:
    """The last evaluation of a run of ``results.json``."""
    return run[f"step_{sum(k.startswith('step_') for k in run) - 1}"]


def table(results: dict, held: dict | None = None) -> str:
    """The README table: normalised IQM [95% CI] over seeds at the last evaluation (on the
    scenario's public seeds; over the runs that reached the task's budget once some have) and,
    where ``held`` (``held_out``) has the cell, on held-out seeds."""
    held = held or {}
    lines = [
        "| task | algorithm | seeds | frames per cell (so far) | wall time per cell (s) | "
        "normalised IQM [95% CI], public seeds | held-out seeds |",
        "|---|---|---|---|---|---|---|",
    ]
    for env_tasks in results.values():
        for task, algorithms in env_tasks.items():
            for algorithm, runs in sorted(algorithms.items()):
                budget = TASKS[task].frames if task in TASKS else 0
                done = [r for r in runs.values() if last_step(r)["step_count"] >= budget]
                counted = done or list(runs.values())  # finished runs, once there are some
                scores = [r["absolute_metrics"]["normalised"] for r in counted]
                scores = [s for s in scores if s is not None]
                frames = sorted({last_step(r)["step_count"] for r in runs.values()})
                walls = [r.get("cell", {}).get("wall_time_s") for r in runs.values()]
                walls = [w for w in walls if w]
                cell = "n/a"
                if scores:
                    iqm, lo, hi = iqm_interval(np.array(scores))
                    cell = f"{iqm:.2f} [{lo:.2f}, {hi:.2f}]"
                wall = f"{min(walls):.0f}-{max(walls):.0f}" if walls else "-"
                ho = [v for v in held.get(task, {}).get(algorithm, {}).values() if v is not None]
                ho_cell = "-"
                if ho:
                    iqm, lo, hi = iqm_interval(np.array(ho))
                    ho_cell = f"{iqm:.2f} [{lo:.2f}, {hi:.2f}] ({len(ho)} runs)"
                seeds = (
                    f"{len(runs)}"
                    if len(counted) == len(runs)
                    else (f"{len(runs)} ({len(counted)} finished)")
                )
                label = algorithm
                if task in TASKS and TASKS[task].select == "best":
                    label += " (best evaluation)"
                lines.append(
                    f"| {task} | {label} | {seeds} | "
                    f"{'/'.join(str(f) for f in frames)} | {wall} | {cell} | {ho_cell} |"
                )
    return "\n".join(lines) + "\n"


def report(root, tasks=None, algorithms=None) -> dict:
    """Write ``results.json``, the curves and ``table.md`` under ``root``."""

    root = pathlib.Path(root)
    results = collect(root, tasks, algorithms)
    held = root / "held_out.json"
    held = json.loads(held.read_text()) if held.exists() else {}
    for env_tasks in results.values():  # the held-out scores beside the runs (marl-eval extra)
        for task, algorithms_ in env_tasks.items():
            for algorithm, runs in algorithms_.items():
                for name, run in runs.items():
                    score = held.get(task, {}).get(algorithm, {}).get(name)
                    if score is not None:
                        run["absolute_metrics"]["held_out_normalised"] = score
    write_atomic(root / "results.json", results, allow_nan=True)
    for env_tasks in results.values():
        for task in env_tasks:
            plot(results, task, root / f"curves_{task}.png")
    text = table(results, held)
    (root / "table.md").write_text(text)
    readme = root / "README.md"
    if readme.exists():
        old = readme.read_text()
        a, b = old.find(TABLE_START), old.find(TABLE_END)
        if 0 <= a < b:
            readme.write_text(old[: a + len(TABLE_START)] + "\n" + text + old[b:])
    return results


#: the lines of ``ROOT/README.md`` between which ``report`` writes the table
TABLE_START = "<!-- table: written by python -m train.benchmark -->"
TABLE_END = "<!-- end of table -->"


GITIGNORE = """\
# written by python -m train.benchmark: BenchMARL's logs and pickled config and the actors
# exported at each evaluation stay local; BenchMARL's newest checkpoint
# (benchmarl/*/checkpoints/checkpoint_N.pt, what a resume needs), the final actor of a finished
# cell (manifest.json, weights.safetensors), the normalisers and the curves are committed
*/*/seed_*/benchmarl/*/*
!*/*/seed_*/benchmarl/*/checkpoints/
*/*/seed_*/checkpoints/
"""


def parse_args(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m train.benchmark",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--algorithms", nargs="+", default=list(ALGORITHMS))
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--root", default=DEFAULT_ROOT, help="results and checkpoints folder")
    parser.add_argument("--frames", type=int, default=None, help="override every task's budget")
    parser.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=VALUE",
        help="train.benchmarl fields over the algorithm settings (n_envs=4 eval_every=100 ...)",
    )  # fmt: skip
    parser.add_argument("--order", choices=("seed", "algorithm"), default="algorithm",
                        help="algorithm: every seed of an algorithm before the next; seed: "
                        "every algorithm of a seed first")  # fmt: skip
    parser.add_argument("--max-minutes", type=float, default=None,
                        help="start no new cell after this long")  # fmt: skip
    parser.add_argument("--report-only", action="store_true", help="only rewrite the outputs")
    parser.add_argument(
        "--held-out", default=None, metavar="FIRST-LAST",
        help="evaluate every finished cell, random and the best baseline on these seeds "
        "(e.g. 7000-7049) into ROOT/held_out.json, then report",
    )  # fmt: skip
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    unknown = sorted(set(args.tasks) - set(TASKS))
    bad = sorted(set(args.algorithms) - set(ALGORITHM_SETTINGS))
    if unknown or bad:
        print(f"error: unknown tasks {unknown} or algorithms {bad} (tasks {sorted(TASKS)}, "
              f"algorithms {sorted(ALGORITHM_SETTINGS)})", file=sys.stderr)  # fmt: skip
        return 2
    overrides = common.parse_overrides(args.set)
    known = {f.name for f in dataclasses.fields(benchmarl.Args)}
    if set(overrides) - known:
        print(f"error: --set: train.benchmarl has no field {sorted(set(overrides) - known)[0]}",
              file=sys.stderr)  # fmt: skip
        return 2
    root = pathlib.Path(args.root)
    (root / "checkpoints").mkdir(parents=True, exist_ok=True)
    (root / "checkpoints" / ".gitignore").write_text(GITIGNORE)
    if not args.report_only:
        start = time.perf_counter()
        cells = [(t, a, s) for t in args.tasks for a in args.algorithms for s in args.seeds]
        if args.order == "seed":
            cells.sort(key=lambda c: (args.tasks.index(c[0]), c[2]))
        for task, algorithm, seed in cells:
            if args.max_minutes is not None and time.perf_counter() - start > 60 * args.max_minutes:
                print("--max-minutes reached: stopping before the next cell")
                break
            try:
                run_cell(TASKS[task], algorithm, seed, root, args.frames, overrides)
            except ValueError as err:
                print(f"error: {task} {algorithm} seed {seed}: {err}", file=sys.stderr)
                return 2
            report(root)
    if args.held_out:
        first, _, last = args.held_out.partition("-")
        seeds = list(range(int(first), int(last or first) + 1))

        held = held_out(root, seeds, args.tasks, args.algorithms)
        old = root / "held_out.json"
        merged = json.loads(old.read_text()) if old.exists() else {}
        for task, entry in held.items():
            if merged.get(task, {}).get("seeds") != entry["seeds"]:
                merged[task] = {}
            for key, value in entry.items():
                merged[task][key] = (
                    {**merged[task].get(key, {}), **value} if isinstance(value, dict) else value
                )
        write_atomic(old, merged, allow_nan=True)
    results = report(root)
    print((root / "table.md").read_text(), end="")
    return 0 if results is not None else 1


if __name__ == "__main__":
    sys.exit(main())
