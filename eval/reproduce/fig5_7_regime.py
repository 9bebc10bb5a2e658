"""Fig. 5.7's regime: the free settings chosen by the text's theory and by both of its runs.

    python -m eval.reproduce.fig5_7_regime [--results docs/fig5_7_regime.jsonl] [--seeds 0,1]
                                 [--covariance printed,one_over_e] [--sigma ...] [--tau ...]
                                 [--speed ...] [--depth ...] [--width ...]
                                 [--confirm-seeds 0,...,14] [--heldout-seeds 7000,...,7014]
                                 [--out docs/fig5_7_search.md] [--report-only]

The text fixes five vehicles on one closed path, a dip in the decorrelation scales centred at
x = y = 0 km and t = 12 h, the number of vehicles "selected as described in Section 5.2"
(Theorem 5.2.1) and a steady-state sampling speed bounded by the speed limit; it reports the
space-time mapping error of uniform coverage (mean 0.271, max 0.983) and of the nonstationary
algorithm of Table 5.1 (0.178, 0.768). Free: the base scales sigma_0 (km) and tau_0 (h), the speed
limit v_max (km/h), the spatial dip's depth (a fraction of sigma_0: the scale at its centre is
(1 - depth) sigma_0) and width (km), and the reading of (2.6) (``covariance``: ``"printed"``,
C = e^(-1/2) at one scale, or ``"one_over_e"``, section 2.2's 1/e; ``fields.covariance``). The
temporal dip keeps the env's shape relative to tau_0 (``--tau-depth``, default 0.5: tau halves at
t = 12 h; width 2 h).

For every setting of the grid:

1. the theory, without an episode (``theory``): the R-domain paths of uniform lanes
   (``stc_splay_uniform``'s plan) and of the nonstationary plan (``stc_splay``'s, its default
   speed rule), their steady-state sampling speed s_0 (R units per unit T, where the scales are
   1) and Theorem 5.2.1's vehicle count on each (``coverage.formation.vehicles_to_cover``), and
   whether one step's flight at v_max stays within sigma_0 (the continuous swath of 5.2: "the
   time between measurements is much less than the temporal decorrelation scale"). A setting is
   *consistent with the theory* when five vehicles cover the nonstationary path (its count is at
   most ``--vehicles``, 5) and the swath is continuous;
2. for those, the episodes on ``--seeds``: uniform lanes and ``stc_splay`` (the project's speed
   rule, its default), each episode's space-time mean and max error and the env's reward, and the
   *dip's share* of the uniform run's error: the part of its space-time error (summed over the
   grid cells and hourly slices) that lies where sigma is below sigma_0 (1 - depth / 2). The
   text's drop (-34%) needs at least that share of the error to lie in the dip
   (``DIP_SHARE_MIN``, 1 - 0.178 / 0.271): a path denser in the dip can remove the error there,
   not elsewhere;
3. the ranking: the settings consistent with the theory whose dip share reaches
   ``DIP_SHARE_MIN`` first, by the distance of (uniform mean, uniform max, nonstationary mean,
   nonstationary max) to the text's (0.271, 0.983, 0.178, 0.768); then the rest by the same
   distance. The first is the chosen regime;
4. the chosen setting is run on ``--confirm-seeds`` (the suite's public seeds) and on
   ``--heldout-seeds`` with uniform lanes, ``stc_splay`` and ``stc_splay`` with the text's literal
   speed rule (``speed_reference="peak"``, ``scale_reference="max"``), and reported with
   rliable-style estimates (``eval.leaderboard.stats.interval_estimates``).

Every setting's results are appended to ``--results`` (JSON lines) as they finish, and a rerun
skips what is there (resumable; grids given on the command line add to it, so a coarse search is
refined by running again with a finer grid round its best). The report (``--out``, Markdown)
ranks every setting in the results file, the rows of a setting run on other seeds pooled
(``merged``: a refinement may add seeds to the best settings); ``--report-only`` writes it
without running anything new; docs/fig5_7_regime.md tells what the search found.
``--duration``, ``--grid-n`` and ``--dt`` override the env's (tests run a tiny grid).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import pathlib
import sys
import time

import numpy as np

import baselines
import marl_sampling
from baselines.stc_splay import StcSplayPolicy, StcSplayUniformPolicy
from eval.leaderboard.stats import interval_estimates
from eval.rollout import rollout
from marl_sampling.coverage.formation import vehicles_to_cover
from marl_sampling.envs.gp_coverage import GPCoverageConfig
from marl_sampling.estimation.gp import windowed_errors

TEXT_UNIFORM = (0.271, 0.983)  # the text's uniform run: mean, max space-time error
TEXT_NONSTATIONARY = (0.178, 0.768)
DIP_SHARE_MIN = 1.0 - TEXT_NONSTATIONARY[0] / TEXT_UNIFORM[0]  # 0.343
N_VEHICLES = 5  # the text
TEMPORAL_DIP_T0_H = 12.0  # the text
TEMPORAL_DIP_WIDTH_H = 2.0  # the env's default (assumed there)
DEFAULT_GRID = {
    "covariance": ("printed", "one_over_e"),
    "sigma": (1.0, 1.5, 2.0, 3.0),
    "tau": (2.0, 4.0, 8.0),
    "speed": (3.0, 6.0, 9.0, 12.0),
    "depth": (0.5, 0.75),
    "width": (1.5, 3.0, 4.5),
}
AXES = tuple(DEFAULT_GRID)
# the chosen setting of the search (docs/fig5_7_regime.md): the config of the dissertation
# suite's gp-fig5-7 (``setting_config(**CHOSEN)``; tests/eval/test_fig5_7_regime.py)
CHOSEN = {
    "covariance": "one_over_e",
    "sigma": 3.0,
    "tau": 3.0,
    "speed": 10.5,
    "depth": 0.8,
    "width": 3.5,
}
POLICIES = {  # label: (policy class name, its options)
    "uniform": ("stc_splay_uniform", {}),
    "stc": ("stc_splay", {}),
    "stc_text": ("stc_splay", {"speed_reference": "peak", "scale_reference": "max"}),
}
SEARCHED = ("uniform", "stc")


def setting_config(
    sigma: float,
    tau: float,
    speed: float,
    depth: float,
    width: float,
    covariance: str = "printed",
    tau_depth: float = 0.5,
    overrides=None,
) -> dict:
    """The ``gp_coverage`` config of one setting (the form a suite's TOML takes)."""
    # rounded to 12 digits, as a suite's TOML writes them (0.8 x 3 is 2.4000000000000004)
    dip = {"x0": 0.0, "y0": 0.0, "strength": round(depth * sigma, 12), "width": width}
    strength = round(tau_depth * tau, 12)
    temporal = {"t0": TEMPORAL_DIP_T0_H, "strength": strength, "width": TEMPORAL_DIP_WIDTH_H}
    scales = {"base_sigma": sigma, "base_tau": tau, "dips": [dip], "temporal_dip": temporal}
    out = {"max_speed": speed, "scales": {"dip": scales}}
    if covariance != "printed":
        out["covariance"] = covariance
    return {**out, **(overrides or {})}


def distance(mean: float, peak: float) -> float:
    """Distance of a uniform run's (mean, max) space-time error to the text's."""
    return math.hypot(mean - TEXT_UNIFORM[0], peak - TEXT_UNIFORM[1])


def distance4(uniform, nonstationary) -> float:
    """Distance of (uniform mean, max, nonstationary mean, max) to the text's four numbers."""
    got = (*uniform[:2], *nonstationary[:2])
    want = (*TEXT_UNIFORM, *TEXT_NONSTATIONARY)
    return math.sqrt(sum((a - b) ** 2 for a, b in zip(got, want, strict=True)))


def _env(config: dict):
    return marl_sampling.make("gp_coverage_v0", **config)


def theory(config: dict, n_vehicles: int = N_VEHICLES) -> dict:
    """Step 1 of the module docstring for one config: per plan (``uniform``, ``stc``) its
    R-domain path length, s_0 and Theorem 5.2.1's count, the r-domain path length (km), and
    ``swath``: v_max dt <= sigma_0; ``consistent``: both hold for the nonstationary plan (or
    ``error``, why the plan could not be built)."""

    env = _env(config)
    c = env.cfg
    out = {"swath": bool(c.max_speed * c.dt <= c.base_scales[0] * (1 + 1e-12))}
    for label, cls in (("uniform", StcSplayUniformPolicy), ("stc", StcSplayPolicy)):
        try:
            plan = cls(env).follower.plan
        except ValueError as err:  # the transform is not invertible (Theorem 5.3.1)
            out["error"] = str(err)
            out["consistent"] = False
            return out
        km = float(np.sum(np.hypot(*np.diff(plan.path_r, axis=0).T)))
        out[label] = {
            "length_R": float(plan.path.length),
            "length_km": km,
            "s0": float(plan.speed),
            "vehicles": vehicles_to_cover(plan.path.length, 1.0, 1.0, plan.speed),
        }
    out["consistent"] = out["swath"] and out["stc"]["vehicles"] <= n_vehicles
    return out


def dip_mask(config: dict) -> np.ndarray:
    """(grid_n^2,) True at the env's grid cells where sigma is below sigma_0 (1 - depth / 2)."""
    env = _env(config)
    c = env.cfg
    (dip,) = c.scales.dips
    sigma = c.scales.sigma(env.grid_xy_km)
    return sigma < c.scales.base_sigma - dip.strength / 2


def run_policy(config: dict, label: str, seeds) -> np.ndarray:
    """(len(seeds), 4): space-time mean, max, the mean reward of ``label`` on ``config`` and
    the dip's share of the space-time error (the env's own slices, ``dip_mask``)."""

    name, options = POLICIES[label]
    env = _env(config)
    c = env.cfg
    policy = baselines.make(name, env, **options)
    mask = dip_mask(config)
    rows = []
    for seed in seeds:
        points = []

        def grab(e, step, points=points):
            points.append(np.column_stack([e.positions_km, np.full(c.n_vehicles, step * c.dt)]))

        ep = rollout(env, policy, seed, callback=grab)
        slices = np.linspace(
            0.0, c.duration, max(2, round(c.duration * c.space_time_slices_per_h) + 1)
        )
        errs = windowed_errors(
            env.grid_xy_km,
            np.concatenate(points),
            slices,
            c.covariance_scales,
            c.noise_variance,
            c.correlation_threshold,
        )
        share = float(errs[:, mask].sum() / errs.sum()) if errs.sum() > 0 else 0.0
        rows.append(
            (
                ep.final("space_time_mean_error"),
                ep.final("space_time_max_error"),
                float(ep.curves["reward"].mean()),
                share,
            )
        )
    return np.array(rows)


# ------------------------------------------------------------------------------ the results file
def _key(setting: dict, seeds, tau_depth, overrides) -> str:
    return json.dumps(
        {"setting": setting, "seeds": list(seeds), "tau_depth": tau_depth, "over": overrides},
        sort_keys=True,
    )


def load_results(path: pathlib.Path) -> dict:
    """key -> row of the results file (the last row of a key wins)."""
    rows = {}
    if path.exists():
        for line in path.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                rows[row["key"]] = row
    return rows


def search(grid: dict, seeds, results: pathlib.Path, tau_depth=0.5, overrides=None, vehicles=5):
    """Steps 1 and 2 for every setting of ``grid`` not yet in ``results`` (appended as done)."""
    done = load_results(results)
    results.parent.mkdir(parents=True, exist_ok=True)
    for values in itertools.product(*(grid[a] for a in AXES)):
        setting = dict(zip(AXES, values, strict=True))
        key = _key(setting, seeds, tau_depth, overrides)
        if key in done:
            continue
        cfg = setting_config(**setting, tau_depth=tau_depth, overrides=overrides)
        row = {"key": key, "setting": setting, "seeds": list(seeds), "tau_depth": tau_depth}
        row["theory"] = theory(cfg, vehicles)
        if row["theory"]["consistent"]:
            for label in SEARCHED:
                row[label] = run_policy(cfg, label, seeds).mean(axis=0).tolist()
        with results.open("a") as f:
            f.write(json.dumps(row) + "\n")
        done[key] = row
        print(_progress(row), flush=True)


def _progress(row: dict) -> str:
    th = row["theory"]
    text = fmt_setting(row["setting"])
    if "stc" not in th:
        return f"{text}: {th.get('error', 'no plan')}"
    text += f": N uniform {th['uniform']['vehicles']}, N stc {th['stc']['vehicles']}"
    if "uniform" in row:
        u, s = row["uniform"], row["stc"]
        text += f"; uniform {u[0]:.3f}/{u[1]:.3f} (dip {u[3]:.2f}), stc {s[0]:.3f}/{s[1]:.3f}"
    return text


def merged(rows) -> list[dict]:
    """One row per setting (with its ``tau_depth`` and overrides): the rows of the results file
    that ran it on other seeds are pooled, their figures averaged with the seeds as weights."""
    groups = {}
    for r in rows:
        k = json.loads(r["key"])
        group = json.dumps([k["setting"], k["tau_depth"], k["over"]], sort_keys=True)
        groups.setdefault(group, []).append(r)
    out = []
    for group in groups.values():
        row = {**group[0], "seeds": [s for r in group for s in r["seeds"]]}
        for label in SEARCHED:
            ran = [r for r in group if label in r]
            if ran:
                w = np.array([len(r["seeds"]) for r in ran], dtype=float)
                row[label] = (np.array([r[label] for r in ran]).T @ w / w.sum()).tolist()
        out.append(row)
    return out


def ranked(rows) -> list[dict]:
    """Step 3: the (merged) rows that ran episodes, best first (``rank``, ``admissible``,
    ``d4`` set)."""
    run = [r for r in rows if "uniform" in r]
    for r in run:
        r["admissible"] = r["uniform"][3] >= DIP_SHARE_MIN
        r["d4"] = distance4(r["uniform"], r["stc"])
    run.sort(key=lambda r: (not r["admissible"], r["d4"]))
    for rank, r in enumerate(run, start=1):
        r["rank"] = rank
    return run


def confirm(config: dict, seeds) -> dict:
    """Step 4: {label: {"mean": est, "max": est, "reward": est, "values": array}}."""

    out = {}
    for label in POLICIES:
        values = run_policy(config, label, seeds)
        out[label] = {
            what: interval_estimates(values[:, j])
            for j, what in enumerate(("mean", "max", "reward"))
        }
        out[label]["values"] = values
    return out


# ------------------------------------------------------------------------------ the report
def fmt_setting(s: dict) -> str:
    return (
        f"{s['covariance']}, sigma_0 {s['sigma']:g} km, tau_0 {s['tau']:g} h, v_max "
        f"{s['speed']:g} km/h, depth {s['depth']:g}, width {s['width']:g} km"
    )


def _est(e: dict) -> str:
    return f"{e['iqm']:.3f} [{e['ci_low']:.3f}, {e['ci_high']:.3f}] (mean {e['mean']:.3f})"


def _confirmation(title: str, confirmed: dict, seeds) -> list[str]:
    lines = [
        f"### {title}, seeds {seeds[0]}-{seeds[-1]} ({len(seeds)})",
        "",
        "| policy | space-time mean error | space-time max error | reward (minus causal error) |",
        "|---|---|---|---|",
    ]
    for label, est in confirmed.items():
        lines.append(
            f"| {label} | {_est(est['mean'])} | {_est(est['max'])} | {_est(est['reward'])} |"
        )
    u = confirmed["uniform"]
    lines.append("")
    for label in ("stc", "stc_text"):
        c = confirmed[label]
        ratio = c["mean"]["mean"] / u["mean"]["mean"]
        d_max = c["max"]["mean"] / u["max"]["mean"] - 1
        wins = int(np.sum(c["values"][:, 0] < u["values"][:, 0]))
        lines.append(
            f"- {label} against uniform: mean error x{ratio:.2f} ({100 * (ratio - 1):+.0f}%), max "
            f"{100 * d_max:+.0f}% (means over episodes; the text: x0.66, -22%); lower mean error "
            f"on {wins} of {len(u['values'])} seeds."
        )
    lines.append("")
    return lines


def markdown(rows, chosen=None, confirmed=(), command="") -> str:
    """The report: the ranking, the chosen setting's confirmation, the whole table."""
    best = ranked(rows)
    theory_rows = list(rows)
    n_consistent = sum(1 for r in theory_rows if r["theory"]["consistent"])
    lines = [
        "# Fig. 5.7's regime: the search",
        "",
        f"Generated by `{command}` (`eval/reproduce/fig5_7_regime.py`; its docstring gives the "
        "method).",
        "",
        f"{len(theory_rows)} settings in the results file; {n_consistent} consistent with the "
        "theory (Theorem 5.2.1's count on the nonstationary path at most 5, continuous swath), "
        f"run with uniform lanes and `stc_splay`; {sum(r['admissible'] for r in best)} of those "
        f"with the dip's share of the uniform error at least {DIP_SHARE_MIN:.3f}. Ranked: "
        "admissible first, then by the distance d4 of (uniform mean, max, stc mean, max) to the "
        "text's (0.271, 0.983, 0.178, 0.768). `N u` / `N stc`: Theorem 5.2.1's count on the "
        "uniform / nonstationary path; `dip`: the dip's share of the uniform run's error; "
        "`stc / u`: the ratio of the mean errors.",
        "",
    ]
    header = (
        "| rank | covariance | sigma_0 km | tau_0 h | v_max km/h | depth | width km | N u | N stc "
        "| uniform mean | uniform max | dip | stc mean | stc max | stc / u | d4 | seeds |"
    )
    lines += [header, "|" + "---|" * 17]
    for r in best:
        s, th = r["setting"], r["theory"]
        u, c = r["uniform"], r["stc"]
        cells = [
            f"{r['rank']}" + ("" if r["admissible"] else " (dip < min)"),
            s["covariance"],
            *(f"{s[a]:g}" for a in AXES[1:]),
            str(th["uniform"]["vehicles"]),
            str(th["stc"]["vehicles"]),
            f"{u[0]:.3f}",
            f"{u[1]:.3f}",
            f"{u[3]:.2f}",
            f"{c[0]:.3f}",
            f"{c[1]:.3f}",
            f"{c[0] / u[0]:.2f}",
            f"{r['d4']:.3f}",
            str(len(r["seeds"])),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    if chosen is not None:
        lines += [f"## The chosen setting: {fmt_setting(chosen)}", ""]
        lines += [
            "IQM [bootstrap 95% interval of the IQM] (mean) over the episodes "
            "(`eval.leaderboard.stats.interval_estimates`). `stc`: `stc_splay` (its default speed "
            "rule); "
            '`stc_text`: `stc_splay` with the text\'s literal rule (`speed_reference="peak"`, '
            '`scale_reference="max"`).',
            "",
        ]
        for title, (seeds, est) in confirmed:
            lines += _confirmation(title, est, seeds)
    inconsistent = [r for r in theory_rows if not r["theory"]["consistent"]]
    lines += [
        "## Settings left out by the theory",
        "",
        f"{len(inconsistent)} settings: Theorem 5.2.1 asks for more than 5 vehicles on the "
        "nonstationary path, or a step at v_max is longer than sigma_0, or the transform is not "
        "invertible. Counts by reason: "
        + ", ".join(f"{k} {v}" for k, v in _reasons(inconsistent).items())
        + ".",
        "",
    ]
    return "\n".join(lines) + "\n"


def _reasons(rows) -> dict:
    out = {"not invertible": 0, "more than 5 vehicles": 0, "swath not continuous": 0}
    for r in rows:
        th = r["theory"]
        if "error" in th:
            out["not invertible"] += 1
            continue
        if th["stc"]["vehicles"] > N_VEHICLES:
            out["more than 5 vehicles"] += 1
        if not th["swath"]:
            out["swath not continuous"] += 1
    return out


def _floats(text: str) -> tuple:
    return tuple(float(v) for v in text.split(","))


def _strings(text: str) -> tuple:
    return tuple(v.strip() for v in text.split(","))


def _ints(text: str) -> tuple:
    return tuple(int(v) for v in text.split(",")) if text else ()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m eval.reproduce.fig5_7_regime",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    for axis, values in DEFAULT_GRID.items():
        kind = _strings if axis == "covariance" else _floats
        ap.add_argument(f"--{axis}", type=kind, default=values, help=f"default {values}")
    ap.add_argument("--tau-depth", type=float, default=0.5)
    ap.add_argument("--seeds", type=_ints, default=(0, 1))
    ap.add_argument("--vehicles", type=int, default=N_VEHICLES)
    ap.add_argument(
        "--results", type=pathlib.Path, default=pathlib.Path("docs/fig5_7_regime.jsonl")
    )
    ap.add_argument("--report-only", action="store_true", help="rank what the results file holds")
    ap.add_argument("--confirm-seeds", type=_ints, default=tuple(range(15)))
    ap.add_argument("--heldout-seeds", type=_ints, default=tuple(range(7000, 7015)))
    ap.add_argument("--no-confirm", action="store_true")
    ap.add_argument("--duration", type=float, default=None, help="h (the env's default 24)")
    ap.add_argument("--grid-n", type=int, default=None, help="the env's default 20")
    ap.add_argument("--dt", type=float, default=None, help="h (the env's default 0.25)")
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("docs/fig5_7_search.md"))
    args = ap.parse_args(argv)
    overrides = {k: v for k, v in (("grid_n", args.grid_n), ("dt", args.dt)) if v is not None}
    if args.duration is not None:  # the env's length field is horizon, in steps of dt
        dt = args.dt if args.dt is not None else GPCoverageConfig.dt
        overrides["horizon"] = int(round(args.duration / dt))
    start = time.process_time()
    if not args.report_only:
        grid = {a: getattr(args, a) for a in AXES}
        search(grid, args.seeds, args.results, args.tau_depth, overrides, args.vehicles)
    rows = merged(load_results(args.results).values())
    best = ranked(rows)
    chosen, confirmed = None, []
    if best and not args.no_confirm:
        chosen = best[0]["setting"]
        cfg = setting_config(**chosen, tau_depth=best[0]["tau_depth"], overrides=overrides)
        for title, seeds in (
            ("Public seeds", args.confirm_seeds),
            ("Held out", args.heldout_seeds),
        ):
            if seeds:
                confirmed.append((title, (seeds, confirm(cfg, seeds))))
    command = "python -m eval.reproduce.fig5_7_regime " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    text = markdown(rows, chosen, confirmed, command.strip())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    print(f"CPU time {time.process_time() - start:.0f} s; written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
