"""Figures of chapter 5: transform (5.3), STC (5.4), splay on the path (5.6), nonstationary
against uniform coverage (5.7), explore then exploit (5.11–5.12).

The experiments are functions of their own (``*_experiment``) so that
``tests/baselines/test_chapter5.py`` checks the numbers the figures print.

* ``fig5_3``: the coupled transform (5.12)–(5.13) of a square r-domain [0, 6]^2 km with one dip
  of (5.15) at (3, 3) km (text; sigma_0 = 1 km, mu_1 = 0.5 km, width 1 km assumed): left, the
  mapped lattice and the curved R-domain boundary; right, a uniform R-grid mapped back (the
  inverse lookup), concentrated round the dip.
* ``fig5_4``: the spanning tree and STC path in that R-domain, and the path mapped back.
* ``fig5_6``: twelve vehicles from random starts under (5.23) with (5.25)–(5.26) in the
  R-domain of ``gp_coverage_v0``'s default dip: (a) theta_k and l_k over T, (b) the steady state
  in the R- and r-domains (recent tracks as tails).
* ``fig5_7``: ``stc_splay_uniform`` (a) against ``stc_splay`` (b): the space-time mapping error
  (2.7) averaged over the episode's hourly slices, with the path; the error over time; and the
  figures of merit over ``SEEDS`` for the env's default config and for the proposed one
  (``PROPOSED_FIG5_7``, see its comment).
* ``fig5_11``: the explore/exploit run of 5.7 on a stationary field with unknown scale: the
  error map at the last step, the posterior of sigma over time, the KL metric (5.37) with its
  threshold, the order parameters |P_theta| (5.38) and |P_lag| (5.39), the mean error over
  time with the switch.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np

import marl_sampling
from baselines.explore_exploit import ExploreExploitPolicy
from baselines.stc_splay import StcSplayPolicy, StcSplayUniformPolicy
from eval.rollout import rollout
from marl_sampling.coverage.formation import (
    lag_order_parameter,
    order_parameter,
    phase_order,
    splay_control,
)
from marl_sampling.coverage.path import ClosedPath
from marl_sampling.coverage.stc import points_in_polygon, stc_path_in_polygon
from marl_sampling.coverage.transform import coupled_transform
from marl_sampling.estimation.gp import windowed_errors
from marl_sampling.fields.scales import ConstantScales, Dip, DipScales

ENV = "gp_coverage_v0"
SEEDS = tuple(range(5))
FIG5_3_BOUNDS = (0.0, 6.0, 0.0, 6.0)
FIG5_3_SCALES = DipScales(1.0, (Dip(3.0, 3.0, 0.5, 1.0),), 4.0, None)
# The env's default dip (sigma 2 -> 1 km, width 2 km) at 3 km/h leaves too little to gain (the
# uniform path already maps to a mean error of ~0.05, the text's uniform run had 0.271). The text's
# claim needs (a) a dip that uniform lanes cannot resolve and (b) a team fast enough to cover the
# longer transformed path (Theorem 5.2.1 on the R-domain path). Proposed: sigma falls from 2 to 0.5
# km over a 3 km wide dip, vehicles at 6 km/h; the rest as the env's defaults (the printed
# covariance). Measured over 10 seeds with stc_splay's default speed rule (s_0 from the base tau;
# the plan asks for more than v_max in the temporal dip and the env clips it; measured with the
# path's largest along-path scale as reference, which gives the default's sigma_0 figures within
# 0.001 on seeds 0-2): space-time mean 0.061 -> 0.039, max 0.75 -> 0.52; but the env's per-step
# reward (the causal error, past measurements only) gets worse, 0.132 -> 0.163 mean error, as the
# longer path doubles the revisit time away from the dip. At 7.5 km/h both improve (space-time 0.087
# -> 0.036, reward error 0.140 -> 0.129). Under the text's literal rule (speed_reference="peak",
# scale_reference="max": the required speed never exceeds v_max, so the team flies at half speed
# outside the temporal dip) the nonstationary path is the worse one: space-time mean 0.062 (uniform)
# -> 0.133, seeds 0-4 (tests/baselines/test_chapter5.py). The regime the text's numbers and its
# theory choose (the dissertation suite's gp-fig5-7, found by eval.reproduce.fig5_7_regime,
# docs/fig5_7_regime.md) reads the covariance with section 2.2's 1/e.
PROPOSED_FIG5_7 = {"scales": DipScales(dips=(Dip(0.0, 0.0, 1.5, 3.0),)), "max_speed": 6.0}
FIG5_11_SCALES = ConstantScales(1.5, 1.5, 4.0)  # assumed: the text gives no values


# ------------------------------------------------------------------------------------ helpers
def _grid_lines(ax, X, Y, step=1, **kw):
    for i in range(0, X.shape[0], step):
        ax.plot(X[i], Y[i], **kw)
    for j in range(0, X.shape[1], step):
        ax.plot(X[:, j], Y[:, j], **kw)


def _closed(p):
    return np.vstack([p, p[:1]])


def _save(fig, out_dir, name: str, title: str, dpi: int = 100, equal=()) -> None:
    """Equal aspect on ``equal`` axes, the title, tight layout, write ``name``.png, close."""
    import matplotlib.pyplot as plt

    for ax in equal:
        ax.set_aspect("equal")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(pathlib.Path(out_dir) / f"{name}.png", dpi=dpi)
    plt.close(fig)


def _fig5_3_transform():
    return coupled_transform(FIG5_3_SCALES, FIG5_3_BOUNDS, (49, 49), (0.0, 1.0))


def _square(bounds):
    x0, x1, y0, y1 = bounds
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]])


# ------------------------------------------------------------------------------------ 5.3, 5.4
def fig5_3(out_dir: pathlib.Path) -> dict:
    """Fig. 5.3: the spatial transform (5.12)–(5.13) with a dip of (5.15) at (3, 3) km."""
    import matplotlib.pyplot as plt

    tr = _fig5_3_transform()
    boundary = tr.boundary()
    lo, hi = boundary.min(axis=0), boundary.max(axis=0)
    fig, (axR, axr) = plt.subplots(1, 2, figsize=(11, 5.2))
    _grid_lines(axR, tr.X, tr.Y, step=2, color="0.6", lw=0.6)
    axR.plot(*_closed(boundary).T, "k-", lw=1.5)
    axR.set_title("R-domain: mapped r-lattice and boundary")
    axR.set_xlabel("X")
    axR.set_ylabel("Y")
    # a uniform R-grid inside the boundary, mapped back by the inverse lookup
    lines = np.arange(math.floor(lo.min() * 4) / 4, hi.max() + 0.25, 0.25)
    dense = np.linspace(lo.min(), hi.max(), 400)
    for c in lines:
        for pts in (
            np.column_stack([np.full_like(dense, c), dense]),
            np.column_stack([dense, np.full_like(dense, c)]),
        ):
            pts = np.where(points_in_polygon(pts, boundary)[:, None], pts, np.nan)
            back = tr.inverse(np.nan_to_num(pts, nan=1e9), outside="nan")
            axr.plot(*back.T, color="tab:blue", lw=0.6)
    axr.plot(*_square(FIG5_3_BOUNDS).T, "k-", lw=1.5)
    axr.plot(3.0, 3.0, "r+", ms=12)
    axr.set_title("r-domain: a uniform R-grid mapped back")
    axr.set_xlabel("x (km)")
    axr.set_ylabel("y (km)")
    title = "Fig. 5.3: coupled transform (5.12)–(5.13), one dip (5.15) at (3, 3) km"
    _save(fig, out_dir, "fig5_3", title, 110, (axR, axr))
    areas = tr.cell_areas()
    r = np.random.default_rng(0).uniform(0, 6, (1000, 2))
    n = areas.shape[0] // 2
    return {
        "R_width_mid_row": float(tr.X[-1, tr.shape[1] // 2] - tr.X[0, tr.shape[1] // 2]),
        "R_width_edge_row": float(tr.X[-1, 0] - tr.X[0, 0]),
        "cell_area_ratio_dip_to_corner": float(areas[n, n] / areas[0, 0]),
        "round_trip_error_km": float(np.abs(tr.inverse(tr.forward(r)) - r).max()),
    }


def fig5_4(out_dir: pathlib.Path) -> dict:
    """Fig. 5.4: the STC path (spanning tree) in the R-domain of Fig. 5.3, and in the r-domain."""
    import matplotlib.pyplot as plt

    tr = _fig5_3_transform()
    boundary = tr.boundary()
    stc = stc_path_in_polygon(boundary, 1.0)
    sub = float(min(stc.cell)) / 2
    path = ClosedPath(stc.vertices, corner_radius=0.5 * sub, lane=sub)
    fig, (axR, axr) = plt.subplots(1, 2, figsize=(11, 5.2))
    axR.plot(*_closed(boundary).T, "k-", lw=1.5)
    centres = stc.origin + (stc.tree + 0.5) * stc.cell  # (m, 2, 2)
    for seg in centres:
        axR.plot(seg[:, 0], seg[:, 1], "g-", lw=2)
    axR.plot(*_closed(path.vertices).T, "b-", lw=1.2)
    axR.set_title(f"R-domain: spanning tree (green), STC path (blue), {int(stc.free.sum())} cells")
    path_r = tr.inverse(path.vertices)
    axr.plot(*_square(FIG5_3_BOUNDS).T, "k-", lw=1.5)
    axr.plot(*_closed(path_r).T, "b-", lw=1.2)
    axr.plot(3.0, 3.0, "r+", ms=12)
    axr.set_title("r-domain: the path mapped back")
    title = "Fig. 5.4: STC in the R-domain of the transform (5.12)–(5.13)"
    _save(fig, out_dir, "fig5_4", title, 110, (axR, axr))
    return {
        "cells": int(stc.free.sum()),
        "path_length_R": float(path.length),
        "path_length_r_km": float(np.linalg.norm(np.diff(_closed(path_r), axis=0), axis=1).sum()),
    }


# ------------------------------------------------------------------------------------ 5.6
def fig5_6_experiment(
    n: int = 12,
    seed: int = 0,
    T_end: float = 60.0,
    dT: float = 0.01,
    speed: float = 1.0,
    gain_l: float = 1.0,
    gain_splay: float = 1.0,
) -> dict:
    """n vehicles from random r-positions under (5.23) with (5.25)–(5.26) in the R-domain of
    the default ``gp_coverage_v0`` plan (Euler steps dT); Theorem 5.4.1's gains (V = 1/2 sum
    l^2, i.e. k_l = 1; K = 1), s_0 = 1. Returns the record (T, theta, l, R tracks, r tracks)."""

    plan = StcSplayPolicy(marl_sampling.make(ENV)).plan()
    tr, path = plan.transform, plan.path
    rng = np.random.default_rng(seed)
    R = tr.forward(rng.uniform(-5, 5, (n, 2)))
    steps = int(round(T_end / dT))
    thetas, ls, tracks = np.empty((steps, n)), np.empty((steps, n)), np.empty((steps, n, 2))
    prev = None
    for k in range(steps):
        l, theta = path.coordinates(R, prev)
        splay = gain_splay * splay_control(theta)
        vR = path.velocity(l, theta, -gain_l * l, speed * 2 * math.pi / path.length + splay)
        thetas[k], ls[k], tracks[k] = theta, l, R
        R = R + dT * vR
        prev = theta
    return {"T": np.arange(steps) * dT, "theta": thetas, "l": ls, "R": tracks, "plan": plan}


def fig5_6(out_dir: pathlib.Path) -> dict:
    """Fig. 5.6: (a) path coordinates reaching splay, (b) the steady state in R and r."""
    import matplotlib.pyplot as plt

    rec = fig5_6_experiment()
    plan, T = rec["plan"], rec["T"]
    fig = plt.figure(figsize=(14, 8))
    ax1, ax2 = fig.add_subplot(2, 2, 1), fig.add_subplot(2, 2, 3)
    ax1.plot(T, np.unwrap(rec["theta"], axis=0) - T[:, None] * 2 * np.pi / plan.path.length, lw=0.8)
    ax1.set_ylabel("theta_k - s_0 T 2 pi / L (rad)")
    ax1.set_title("(a) R-domain path coordinates (drift removed)")
    ax2.plot(T, rec["l"], lw=0.8)
    ax2.set_ylabel("l_k (R units)")
    ax2.set_xlabel("T")
    axR, axr = fig.add_subplot(2, 4, 3), fig.add_subplot(2, 4, 4)
    axR.plot(*_closed(plan.path.vertices).T, "b-", lw=0.8)
    tail = rec["R"][-60:]
    for k in range(tail.shape[1]):
        axR.plot(tail[:, k, 0], tail[:, k, 1], "g-", lw=2)
        back = plan.transform.inverse(tail[:, k], outside="nan")
        axr.plot(back[:, 0], back[:, 1], "g-", lw=2)
    axR.plot(tail[-1, :, 0], tail[-1, :, 1], "ro", ms=5)
    axr.plot(*_closed(plan.path_r).T, "b-", lw=0.8)
    last = plan.transform.inverse(tail[-1], outside="nan")
    axr.plot(last[:, 0], last[:, 1], "ro", ms=5)
    axR.set_title("(b) steady state, R-domain")
    axr.set_title("r-domain (km)")
    axp = fig.add_subplot(2, 2, 4)
    n = rec["theta"].shape[1]
    for m in range(1, n // 2 + 1):
        axp.semilogy(T, [abs(phase_order(th, m)) for th in rec["theta"]], lw=0.8, label=f"m={m}")
    axp.set_xlabel("T")
    axp.set_ylabel("|p_m|")
    axp.legend(fontsize=7, ncol=3)
    title = f"Fig. 5.6: {n} vehicles, (5.23) with (5.25)–(5.26), default dip of gp_coverage_v0"
    _save(fig, out_dir, "fig5_6", title, equal=(axR, axr))
    th = rec["theta"][-1]
    return {
        "final_max_abs_l": float(np.abs(rec["l"][-1]).max()),
        "final_max_abs_p_m": float(max(abs(phase_order(th, m)) for m in range(1, n // 2 + 1))),
    }


# ------------------------------------------------------------------------------------ 5.7
def fig5_7_experiment(
    config: dict,
    seeds=SEEDS,
    policies=("stc_splay_uniform", "stc_splay"),
    options=None,
    record: bool = False,
) -> dict:
    """Space-time mean and max mapping error per seed for each policy on ``gp_coverage_v0``
    with ``config``, and the env's reward (minus the causal mapping error now, from past
    measurements only) averaged over the episode's steps. Returns {name: (len(seeds), 3) array
    of (mean, max, mean reward)}; with ``record``, also {name + "/points": the measurement
    points of the last seed's episode} and the env."""

    classes = {"stc_splay_uniform": StcSplayUniformPolicy, "stc_splay": StcSplayPolicy}
    out = {}
    for name in policies:
        env = marl_sampling.make(ENV, **config)
        policy = classes[name](env, **(options or {}).get(name, {}))
        rows, points = [], []
        for seed in seeds:
            points = []

            def grab(e, step, points=points):
                points.append(
                    np.column_stack([e.positions_km, np.full(e.cfg.n_vehicles, step * e.cfg.dt)])
                )

            ep = rollout(env, policy, seed, callback=grab if record else None)
            rows.append(
                (
                    ep.final("space_time_mean_error"),
                    ep.final("space_time_max_error"),
                    float(ep.curves["reward"].mean()),
                )
            )
            if record:
                out[name + "/curve"] = ep.curves["mean_error"]
        out[name] = np.array(rows)
        if record:
            out[name + "/points"] = np.concatenate(points)
            out[name + "/path"] = policy.follower.plan.path_r
            out["env"] = env
    return out


def _time_averaged_error(env, points: np.ndarray) -> np.ndarray:
    """The env's space-time error slices (hourly, as ``space_time_error``) averaged over time."""

    c = env.cfg
    slices = np.linspace(
        0.0, c.duration, max(2, int(round(c.duration * c.space_time_slices_per_h)) + 1)
    )
    errs = windowed_errors(
        env.grid_xy_km,
        points,
        slices,
        c.covariance_scales,
        c.noise_variance,
        c.correlation_threshold,
    )
    return errs.mean(axis=0).reshape(c.grid_n, c.grid_n)


def fig5_7(out_dir: pathlib.Path) -> dict:
    """Fig. 5.7: uniform coverage (a) against the nonstationary algorithm of Table 5.1 (b)."""
    import matplotlib.pyplot as plt

    proposed = fig5_7_experiment(PROPOSED_FIG5_7, record=True)
    default = fig5_7_experiment({})
    literal = {"stc_splay": {"speed_reference": "peak", "scale_reference": "max"}}
    text_rule = fig5_7_experiment(  # the text's literal speed rule: never above v_max
        PROPOSED_FIG5_7, policies=("stc_splay",), options=literal
    )
    env = proposed["env"]
    h = env.cfg.half_width
    fig, axes = plt.subplots(2, 2, figsize=(12, 10))
    for ax, name, tag in (
        (axes[0, 0], "stc_splay_uniform", "(a) uniform coverage"),
        (axes[0, 1], "stc_splay", "(b) nonstationary, Table 5.1"),
    ):
        err = _time_averaged_error(env, proposed[name + "/points"])
        im = ax.imshow(
            err.T, origin="lower", extent=(-h, h, -h, h), vmin=0, vmax=0.3, cmap="viridis"
        )
        ax.plot(*_closed(proposed[name + "/path"]).T, "w-", lw=0.8)
        m = proposed[name]
        ax.set_title(f"{tag}: mean {m[:, 0].mean():.3f}, max {m[:, 1].mean():.3f}")
        ax.set_xlabel("x (km)")
        ax.set_ylabel("y (km)")
        fig.colorbar(im, ax=ax, label="time-averaged mapping error (2.7)")
    ax = axes[1, 0]
    t = np.arange(1, len(proposed["stc_splay/curve"]) + 1) * env.cfg.dt
    ax.plot(t, proposed["stc_splay_uniform/curve"], label="uniform")
    ax.plot(t, proposed["stc_splay/curve"], label="nonstationary")
    ax.axvline(12.0, color="0.5", ls=":", label="temporal dip")
    ax.set_xlabel("t (h)")
    ax.set_ylabel("mean mapping error now (grid)")
    ax.legend()
    ax.set_title(f"proposed config, seed {SEEDS[-1]}")
    ax = axes[1, 1]
    labels, means, spreads = [], [], []
    for cfg_name, res in (("default", default), ("proposed", proposed)):
        for name in ("stc_splay_uniform", "stc_splay"):
            for j, what in enumerate(("mean", "max")):
                labels.append(f"{cfg_name}\n{name.replace('stc_splay', 'stc')}\n{what}")
                means.append(res[name][:, j].mean())
                spreads.append(res[name][:, j].std())
    ax.bar(
        range(len(means)),
        means,
        yerr=spreads,
        color=["tab:blue", "tab:cyan", "tab:orange", "tab:red"] * 2,
    )
    ax.set_xticks(range(len(means)))
    ax.set_xticklabels(labels, fontsize=6)
    ax.set_ylabel(f"space-time error over {len(SEEDS)} seeds (mean, std)")
    _save(fig, out_dir, "fig5_7", "Fig. 5.7: mapping error, uniform and nonstationary coverage")
    merits = {}
    for cfg_name, res in (("default", default), ("proposed", proposed)):
        for name in ("stc_splay_uniform", "stc_splay"):
            for j, what in enumerate(("mean", "max")):
                merits[f"{cfg_name}_{name}_{what}"] = float(res[name][:, j].mean())
                merits[f"{cfg_name}_{name}_{what}_std"] = float(res[name][:, j].std())
        u, s = res["stc_splay_uniform"][:, 0].mean(), res["stc_splay"][:, 0].mean()
        merits[f"{cfg_name}_mean_reduction"] = float(1 - s / u)
    merits["proposed_stc_splay_text_rule_mean"] = float(text_rule["stc_splay"][:, 0].mean())
    merits["proposed_stc_splay_text_rule_max"] = float(text_rule["stc_splay"][:, 1].mean())
    return merits


# ------------------------------------------------------------------------------------ 5.11
def fig5_11_experiment(seed: int = 0, scales=FIG5_11_SCALES, **policy_options) -> dict:
    """One ``explore_exploit`` episode on a stationary field with unknown scales; the record of
    the error, the filter's history, the order parameters and the switch."""

    env = marl_sampling.make(ENV, scales_known=False, scales=scales)
    policy = ExploreExploitPolicy(env, **policy_options)
    obs, _ = env.reset(seed=seed)
    policy.reset(seed)
    t_list, err, p_theta, p_lag = [], [], [], []
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs))
        info = next(iter(infos.values()))
        t = env.cfg.dt * len(t_list) + env.cfg.dt
        t_list.append(t)
        err.append(info["mean_error"])
        if policy.mode == "explore" and policy.order is not None:
            xy = env.positions_km
            th = policy.spirograph.phases(xy, t)[policy.order]
            p_lag.append(abs(lag_order_parameter(th)))
            p_theta.append(abs(order_parameter(th)))
        elif policy.mode == "exploit" and policy.follower.theta is not None:
            p_theta.append(abs(order_parameter(policy.follower.theta)))
            p_lag.append(np.nan)
        else:
            p_theta.append(np.nan)
            p_lag.append(np.nan)
    t = np.array(t_list)
    e = np.array(err)
    ts = policy.switch_time
    before = float(e[(t > ts - 3.0) & (t <= ts)].mean()) if ts is not None else math.nan
    after = float(e[t > ts + 3.0].mean()) if ts is not None else math.nan
    return {
        "t": t,
        "error": e,
        "p_theta": np.array(p_theta),
        "p_lag": np.array(p_lag),
        "history": policy.history,
        "switch_time": ts,
        "estimate": policy.estimate,
        "error_before": before,
        "error_after": after,
        "error_map": env.error_map,
        "positions": env.positions_km,
        "sigmas": policy.sigmas,
        "k_threshold": policy.k_threshold,
        "half_width": env.cfg.half_width,
    }


def fig5_11(out_dir: pathlib.Path) -> dict:
    """Figs. 5.11–5.12: explore (spirograph, lag splay) then exploit (STC, splay)."""
    import matplotlib.pyplot as plt

    rec = fig5_11_experiment()
    h, ts = rec["half_width"], rec["switch_time"]
    hist = rec["history"]
    fig, axes = plt.subplots(2, 3, figsize=(16, 9))
    ax = axes[0, 0]
    im = ax.imshow(rec["error_map"].T, origin="lower", extent=(-h, h, -h, h), vmin=0, vmax=1)
    ax.plot(*rec["positions"].T, "ro", ms=5)
    ax.set_title(f"mapping error (2.7) at the last step, t = {rec['t'][-1]:.1f} h")
    fig.colorbar(im, ax=ax)
    ax = axes[0, 1]
    post = np.array(hist["sigma_marginal"]).T
    s = rec["sigmas"]
    ax.pcolormesh(hist["t"], s, post, shading="nearest", cmap="jet")
    ax.axhline(FIG5_11_SCALES.sigma_x, color="w", ls=":")
    ax.set_xlabel("t (h)")
    ax.set_ylabel("sigma (km)")
    ax.set_xlim(0.0, rec["t"][-1])
    ax.set_title("posterior marginal of sigma (5.36); the filter stops at the switch")
    ax = axes[1, 0]
    ax.semilogy(hist["t"], hist["k"], "k.-")
    ax.axhline(rec["k_threshold"], color="r", ls="--", label="K_thresh")
    ax.set_xlabel("t (h)")
    ax.set_ylabel("K (5.37)")
    ax.legend()
    ax = axes[1, 1]
    ax.plot(rec["t"], rec["p_theta"], label="|P_theta| (5.38)")
    ax.plot(rec["t"], rec["p_lag"], label="|P_lag| (5.39)")
    ax.set_xlabel("t (h)")
    ax.legend()
    ax.set_title("order parameters (splay: 0)")
    ax = axes[0, 2]
    ax.plot(rec["t"], rec["error"], "b-")
    ax.set_xlabel("t (h)")
    ax.set_ylabel("mean mapping error now (grid)")
    ax.set_title(f"before {rec['error_before']:.3f}, after {rec['error_after']:.3f}")
    for a in (axes[1, 0], axes[1, 1], axes[0, 2], axes[0, 1]):
        if ts is not None:
            a.axvline(ts, color="m", ls="-.", lw=1)
    axes[1, 2].axis("off")
    sigma, tau = rec["estimate"]
    axes[1, 2].text(
        0.05,
        0.6,
        f"switch at t = {ts:.2f} h\nestimate sigma = {sigma} km, tau = "
        f"{tau} h\ntruth sigma = {FIG5_11_SCALES.sigma_x} km, tau = "
        f"{FIG5_11_SCALES.tau} h",
        fontsize=12,
    )
    title = "Figs. 5.11–5.12: explore (spirograph lag splay), then exploit (STC, splay)"
    _save(fig, out_dir, "fig5_11", title)
    return {
        "switch_time_h": float(ts),
        "sigma_estimate_km": float(sigma),
        "tau_estimate_h": float(tau),
        "error_before_switch": rec["error_before"],
        "error_after_switch": rec["error_after"],
        "error_drop": 1.0 - rec["error_after"] / rec["error_before"],
    }
