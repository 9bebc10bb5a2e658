"""Record one episode of a scenario as a video: MP4 (imageio with ``imageio-ffmpeg``, whose wheel
ships ffmpeg) or GIF (Pillow), from the env's ``render_mode="rgb_array"`` frames.

    marl-sampling record --scenario td-fig4-4 --policy physics_inspired --seed 0 --out td.mp4
    python -m eval.leaderboard.record --scenario ship-landing --policy fl_nominal --seed 0 --out
    ship.gif

``--policy`` takes what ``eval.leaderboard.run`` takes (a baseline name, ``policy:DIR``,
``module:callable`` with ``--allow-code``). ``--max-steps`` cuts long episodes; ``--every K`` keeps
every K-th frame (rendering is most of the time: about 0.1-0.3 s a frame). Exit 2 on a bad argument.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

from tqdm import tqdm

import marl_sampling
from eval.leaderboard.policies import PolicyLoadError, make_policy
from eval.leaderboard.suites import get_scenario
from eval.rollout import rollout
from marl_sampling._extras import needs_extra

FORMATS = (".mp4", ".gif")


def record(
    env, policy, seed: int, out, max_steps=None, every: int = 1, fps=None, progress=False
) -> int:
    """Play one episode of ``env`` (made with ``render_mode="rgb_array"``) under ``policy`` from
    ``reset(seed)`` and write every ``every``-th frame (the first and the last always) to
    ``out``; returns the number of frames written. ``progress``: a bar of the steps on stderr
    (to ``max_steps``, else the config's ``horizon``)."""

    with needs_extra("recording a video", "render"):
        import imageio.v2 as imageio

    out = pathlib.Path(out)
    if out.suffix.lower() not in FORMATS:
        raise ValueError(f"--out must end in one of {FORMATS}, got {out.name!r}")
    if every < 1:
        raise ValueError(f"--every must be >= 1, got {every}")
    fps = fps or min(int(env.metadata.get("render_fps", 30)), 30)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".mp4":
        writer = imageio.get_writer(out, fps=fps, codec="libx264", macro_block_size=16)
    else:
        writer = imageio.get_writer(out, duration=1000 / fps, loop=0)
    count = 0
    horizon = getattr(getattr(getattr(env, "unwrapped", env), "cfg", None), "horizon", None)
    total = min(x for x in (max_steps, horizon, float("inf")) if x is not None)
    bar = tqdm(
        total=None if total == float("inf") else total,
        desc=f"recording {out.name}",
        unit="step",
        disable=not progress,
        file=sys.stderr,
    )

    def grab(env, step):
        nonlocal count
        if step:
            bar.update(1)
        if step % every == 0:
            writer.append_data(env.render())
            count += 1

    try:
        env.reset(seed=seed)
        grab(env, 0)
        episode = rollout(env, policy, seed, max_steps=max_steps, callback=grab)
        if episode.steps % every:
            grab(env, 0)  # the last frame
    finally:
        writer.close()
        bar.close()
    return count


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="marl-sampling record",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--scenario", required=True, help="scenario id (eval.leaderboard.run --list)"
    )
    parser.add_argument(
        "--policy", default="random", help="baseline name, policy:DIR, module:callable"
    )
    parser.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    parser.add_argument("--out", required=True, help="video file, .mp4 or .gif")
    parser.add_argument("--max-steps", type=int, default=None, help="stop after N steps")
    parser.add_argument("--every", type=int, default=1, help="keep every K-th frame")
    parser.add_argument("--fps", type=int, default=None, help="frames per second of the video")
    parser.add_argument("--allow-code", action="store_true", help="allow module:callable policies")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)

    try:
        scenario = get_scenario(args.scenario)
        env = marl_sampling.make(scenario.env, render_mode="rgb_array", **scenario.config)
        policy = make_policy(args.policy, env, allow_code=args.allow_code)
        frames = record(
            env, policy, args.seed, args.out, args.max_steps, args.every, args.fps,
            progress=not args.quiet,
        )  # fmt: skip
    except (ValueError, PolicyLoadError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    env.close()
    print(f"wrote {args.out}: {frames} frames of {args.scenario}, {args.policy}, seed {args.seed}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
