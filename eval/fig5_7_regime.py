"""Fig. 5.7's regime: where uniform coverage maps as badly as the text's uniform run.

    python -m eval.fig5_7_regime [--seeds 0,1,2] [--top 5] [--compare N]
                                 [--confirm-seeds 0,...,14] [--out docs/fig5_7_regime.md]

The text fixes five vehicles on one closed path, a dip in the decorrelation scales centred at
x = y = 0 km and t = 12 h, and a steady-state sampling speed "chosen so that the maximum required
vehicle speed does not exceed the vehicle speed limit"; it reports the space-time mapping error
of uniform coverage (mean 0.271, max 0.983) and of the nonstationary algorithm of Table 5.1
(0.178, 0.768). The dip's depth and width, the base scales and the speed limit are free. This
script searches them:

1. a grid over the base spatial scale sigma_0 (km), the base temporal scale tau_0 (h), the speed
   limit v_max (km/h), the spatial dip's depth (a fraction of sigma_0: the scale at the dip's
   centre is (1 - depth) sigma_0) and width (km); the temporal dip keeps the env's shape
   relative to tau_0 (``--tau-depth``, default 0.5: tau halves at t = 12 h; width 2 h). Every
   setting is run with uniform lanes (``stc_splay_uniform``) on ``--seeds``; its distance to
   the text's uniform run is the Euclidean distance of (mean, max) to (0.271, 0.983);
2. the ``--top`` closest settings are marked; the ``--compare`` closest (default: every
   setting) are also run with the nonstationary path (``stc_splay``, with the text's speed
   rule ``speed_reference="peak"`` and with ``"base"``, which lets the required speed exceed
   v_max in the temporal dip and relies on the env's clipping) on the same seeds, to show where
   it beats uniform lanes;
3. the closest setting is run with all three on ``--confirm-seeds`` and reported with
   rliable-style estimates (``eval.leaderboard.interval_estimates``: IQM, mean, bootstrap 95%
   interval of the IQM) of the space-time mean and max error and of the env's own reward, the
   episode's mean of minus the causal mapping error now (past measurements only).

It prints the tables and writes them to ``--out`` (Markdown). ``--duration``, ``--grid-n`` and
``--dt`` override the env's (tests run a tiny grid with them).
"""

from __future__ import annotations

import argparse
import itertools
import math
import pathlib
import sys
import time

import numpy as np

TEXT_UNIFORM = (0.271, 0.983)  # the text's uniform run: mean, max space-time error
TEXT_NONSTATIONARY = (0.178, 0.768)
TEMPORAL_DIP_T0_H = 12.0  # the text
TEMPORAL_DIP_WIDTH_H = 2.0  # the env's default (assumed there)
DEFAULT_GRID = {
    "sigma": (1.0, 1.5, 2.0),
    "tau": (2.0, 4.0),
    "speed": (1.5, 3.0, 4.5),
    "depth": (0.5, 0.75),
    "width": (1.0, 2.0, 3.0),
}
AXES = tuple(DEFAULT_GRID)
# the closest setting of the default search (docs/fig5_7_regime.md): the config of the
# dissertation suite's gp-fig5-7 (``setting_config(**CHOSEN)``; tests/test_fig5_7_regime.py)
CHOSEN = {"sigma": 1.5, "tau": 2.0, "speed": 3.0, "depth": 0.75, "width": 1.0}
POLICIES = {  # label: (policy name of fig5_7_experiment, its options)
    "uniform": ("stc_splay_uniform", {}),
    "stc_peak": ("stc_splay", {"speed_reference": "peak"}),
    "stc_base": ("stc_splay", {"speed_reference": "base"}),
}


def setting_config(
    sigma: float,
    tau: float,
    speed: float,
    depth: float,
    width: float,
    tau_depth: float = 0.5,
    overrides=None,
) -> dict:
    """The ``gp_coverage_v0`` config of one setting (the form a suite's TOML takes)."""
    dip = {"x0": 0.0, "y0": 0.0, "strength": depth * sigma, "width": width}
    temporal = {"t0": TEMPORAL_DIP_T0_H, "strength": tau_depth * tau, "width": TEMPORAL_DIP_WIDTH_H}
    scales = {"base_sigma": sigma, "base_tau": tau, "dips": [dip], "temporal_dip": temporal}
    return {"max_speed": speed, "scales": {"dip": scales}, **(overrides or {})}


def distance(mean: float, peak: float) -> float:
    """Distance of a uniform run's (mean, max) space-time error to the text's."""
    return math.hypot(mean - TEXT_UNIFORM[0], peak - TEXT_UNIFORM[1])


def run_policy(config: dict, label: str, seeds) -> np.ndarray:
    """(len(seeds), 3): space-time mean, max and the mean reward of ``label`` on ``config``."""
    from eval.figures.coverage import fig5_7_experiment

    name, options = POLICIES[label]
    return fig5_7_experiment(config, seeds=seeds, policies=(name,), options={name: options})[name]


def search(grid: dict, seeds, tau_depth=0.5, overrides=None, compare=None) -> list[dict]:
    """Steps 1 and 2 of the module docstring: one row per setting, in grid order, with the
    uniform run's figures, its distance and rank, and for the ``compare`` closest (None: all)
    the nonstationary runs."""
    rows = []
    for values in itertools.product(*(grid[a] for a in AXES)):
        setting = dict(zip(AXES, values, strict=True))
        cfg = setting_config(**setting, tau_depth=tau_depth, overrides=overrides)
        res = run_policy(cfg, "uniform", seeds)
        mean, peak, reward = res.mean(axis=0)
        row = {**setting, "uniform": (mean, peak, reward), "distance": distance(mean, peak)}
        rows.append(row)
        print(f"{fmt_setting(setting)}  uniform mean {mean:.3f} max {peak:.3f}", flush=True)
    for rank, row in enumerate(sorted(rows, key=lambda r: r["distance"]), start=1):
        row["rank"] = rank
    for row in sorted(rows, key=lambda r: r["rank"])[:compare]:
        cfg = setting_config(**{a: row[a] for a in AXES}, tau_depth=tau_depth, overrides=overrides)
        for label in ("stc_peak", "stc_base"):
            row[label] = tuple(run_policy(cfg, label, seeds).mean(axis=0))
        peak, base = row["stc_peak"], row["stc_base"]
        print(f"rank {row['rank']}: stc_peak mean {peak[0]:.3f}, stc_base mean {base[0]:.3f}")
    return rows


def confirm(config: dict, seeds) -> dict:
    """Step 3: {label: {"mean": est, "max": est, "reward": est, "values": array}} with the
    estimates of ``interval_estimates`` over the episodes of ``seeds``."""
    from eval.leaderboard import interval_estimates

    out = {}
    for label in POLICIES:
        values = run_policy(config, label, seeds)
        out[label] = {
            what: interval_estimates(values[:, j])
            for j, what in enumerate(("mean", "max", "reward"))
        }
        out[label]["values"] = values
    return out


def fmt_setting(s: dict) -> str:
    return (
        f"sigma_0 {s['sigma']:g} km, tau_0 {s['tau']:g} h, v_max {s['speed']:g} km/h, "
        f"depth {s['depth']:g}, width {s['width']:g} km"
    )


def _est(e: dict) -> str:
    return f"{e['iqm']:.3f} [{e['ci_low']:.3f}, {e['ci_high']:.3f}] (mean {e['mean']:.3f})"


def markdown(rows, seeds, tau_depth, top, confirmed=None, confirm_seeds=(), command="") -> str:
    """The report: the closest settings, the confirmation at the closest, the whole grid."""
    best = min(rows, key=lambda r: r["distance"])
    lines = [
        "# Fig. 5.7's regime: a search over the free settings",
        "",
        f"Generated by `{command}` (`eval/fig5_7_regime.py`; its docstring gives the method).",
        "",
        "The text's Fig. 5.7: uniform coverage, space-time mapping error mean "
        f"{TEXT_UNIFORM[0]}, max {TEXT_UNIFORM[1]}; the nonstationary algorithm of Table 5.1, "
        f"{TEXT_NONSTATIONARY[0]} and {TEXT_NONSTATIONARY[1]}. Fixed as the text says: five "
        "vehicles on one closed path, the dip centred at x = y = 0 km and t = 12 h, the sampling "
        "speed chosen so that the required speed never exceeds v_max. Searched: sigma_0 (base "
        "spatial scale), tau_0 (base temporal scale), v_max, the spatial dip's depth (the scale "
        "at its centre is (1 - depth) sigma_0) and width; the temporal dip removes "
        f"{tau_depth:g} tau_0 at t = 12 h, width {TEMPORAL_DIP_WIDTH_H:g} h. The rest as the "
        "env's defaults (24 h, dt 0.25 h, [-5, 5]^2 km, 20 x 20 grid, noise variance 0.01).",
        "",
        f"Uniform lanes (`stc_splay_uniform`) on seeds {list(seeds)} for every setting; distance "
        "= Euclidean distance of its (mean, max) to (0.271, 0.983). `reward` is the env's own "
        "reward averaged over the episode's steps: minus the causal mapping error now (past "
        "measurements only). `stc_peak` is `stc_splay` with the text's speed rule (the "
        'default, `speed_reference="peak"`), `stc_base` with `"base"` (the required speed '
        "exceeds v_max in the temporal dip and the env clips it).",
        "",
        f"## The {top} settings closest to the text's uniform run",
        "",
        "| rank | sigma_0 km | tau_0 h | v_max km/h | depth | width km | uniform mean | uniform "
        "max | uniform reward | stc_peak mean | stc_peak max | stc_peak reward | stc_base mean | "
        "stc_base max | stc_base reward | distance |",
        "|" + "---|" * 16,
    ]
    for r in sorted(rows, key=lambda r: r["rank"])[:top]:
        cells = [str(r["rank"])] + [f"{r[a]:g}" for a in AXES]
        for label in POLICIES:
            cells += [f"{v:.3f}" for v in r[label]] if label in r else ["", "", ""]
        cells.append(f"{r['distance']:.3f}")
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", f"Chosen (rank 1): {fmt_setting(best)}.", ""]
    if confirmed:
        lines += [
            f"## At the chosen setting, seeds {list(confirm_seeds)}",
            "",
            "IQM [bootstrap 95% interval of the IQM] (mean) over the episodes "
            "(`eval.leaderboard.interval_estimates`, rliable's estimates).",
            "",
            "| policy | space-time mean error | space-time max error | reward (minus causal "
            "error) |",
            "|---|---|---|---|",
        ]
        for label, est in confirmed.items():
            lines.append(
                f"| {label} | {_est(est['mean'])} | {_est(est['max'])} | {_est(est['reward'])} |"
            )
        u = confirmed["uniform"]
        for label in ("stc_peak", "stc_base"):
            if label in confirmed:
                c = confirmed[label]
                d_mean = c["mean"]["mean"] / u["mean"]["mean"] - 1
                d_max = c["max"]["mean"] / u["max"]["mean"] - 1
                wins = int(np.sum(c["values"][:, 0] < u["values"][:, 0]))
                lines.append(
                    f"\n{label} against uniform: mean error {100 * d_mean:+.0f}%, max "
                    f"{100 * d_max:+.0f}% (means over episodes; the text: -34%, -22%); lower "
                    f"mean error on {wins} of {len(u['values'])} seeds."
                )
        lines.append("")
    lines += _where_it_wins(rows)
    lines += [
        "## The whole grid",
        "",
        "Uniform lanes on every setting; `stc_peak` / `stc_base`: the change of the mean error "
        "against uniform where they were run.",
        "",
        "| sigma_0 km | tau_0 h | v_max km/h | depth | width km | mean | max | reward | distance "
        "| rank | stc_peak | stc_base |",
        "|" + "---|" * 12,
    ]
    for r in rows:
        mark = " **<-**" if r["rank"] <= top else ""
        cells = [f"{r[a]:g}" for a in AXES] + [f"{v:.3f}" for v in r["uniform"]]
        cells += [f"{r['distance']:.3f}", f"{r['rank']}{mark}"]
        cells += [_change(r, label) for label in ("stc_peak", "stc_base")]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _change(row: dict, label: str) -> str:
    if label not in row:
        return ""
    return f"{100 * (row[label][0] / row['uniform'][0] - 1):+.0f}%"


def _where_it_wins(rows) -> list[str]:
    """Lines naming the settings where the nonstationary path beats uniform lanes."""
    run = [r for r in rows if "stc_peak" in r]
    if not run:
        return []
    lines = ["## Where the nonstationary path beats uniform lanes", ""]
    for label in ("stc_peak", "stc_base"):
        wins = sorted((r for r in run if r[label][0] < r["uniform"][0]), key=lambda r: r["rank"])
        lines.append(
            f"`{label}` has the lower mean error on {len(wins)} of the {len(run)} settings run"
            + (":" if wins else ".")
        )
        for r in wins:
            lines.append(
                f"- {fmt_setting(r)} (rank {r['rank']}): uniform {r['uniform'][0]:.3f}, "
                f"{label} {r[label][0]:.3f} ({_change(r, label)}); max {r['uniform'][1]:.3f} -> "
                f"{r[label][1]:.3f}"
            )
        lines.append("")
    return lines


def _floats(text: str) -> tuple:
    return tuple(float(v) for v in text.split(","))


def _ints(text: str) -> tuple:
    return tuple(int(v) for v in text.split(","))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m eval.fig5_7_regime",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    for axis, values in DEFAULT_GRID.items():
        ap.add_argument(f"--{axis}", type=_floats, default=values, help=f"default {values}")
    ap.add_argument("--tau-depth", type=float, default=0.5)
    ap.add_argument("--seeds", type=_ints, default=(0, 1, 2))
    ap.add_argument("--top", type=int, default=5, help="closest settings marked")
    ap.add_argument(
        "--compare", type=int, default=None, help="closest settings run with stc_splay (all)"
    )
    ap.add_argument(
        "--confirm-seeds",
        type=_ints,
        default=tuple(range(15)),
        help="seeds of the closest setting's confirmation (empty: none); default 0-14",
    )
    ap.add_argument("--no-confirm", action="store_true")
    ap.add_argument("--duration", type=float, default=None, help="h (the env's default 24)")
    ap.add_argument("--grid-n", type=int, default=None, help="the env's default 20")
    ap.add_argument("--dt", type=float, default=None, help="h (the env's default 0.25)")
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("docs/fig5_7_regime.md"))
    args = ap.parse_args(argv)
    overrides = {k: v for k, v in (("grid_n", args.grid_n), ("dt", args.dt)) if v is not None}
    if args.duration is not None:  # the env's length field is horizon, in steps of dt
        from marl_sampling.envs.gp_coverage import GPCoverageConfig

        dt = args.dt if args.dt is not None else GPCoverageConfig.dt
        overrides["horizon"] = int(round(args.duration / dt))
    grid = {a: getattr(args, a) for a in AXES}
    start = time.process_time()
    rows = search(grid, args.seeds, args.tau_depth, overrides, args.compare)
    confirmed = None
    if not args.no_confirm:
        best = min(rows, key=lambda r: r["distance"])
        cfg = setting_config(
            **{a: best[a] for a in AXES}, tau_depth=args.tau_depth, overrides=overrides
        )
        confirmed = confirm(cfg, args.confirm_seeds)
    command = "python -m eval.fig5_7_regime " + " ".join(argv if argv is not None else sys.argv[1:])
    text = markdown(
        rows,
        args.seeds,
        args.tau_depth,
        args.top,
        confirmed,
        args.confirm_seeds if confirmed else (),
        command.strip(),
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    print(f"CPU time {time.process_time() - start:.0f} s; written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
