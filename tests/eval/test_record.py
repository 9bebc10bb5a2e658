"""``marl-sampling record`` writes a video whose frames can be read back and counted."""

import imageio.v3 as iio
import numpy as np
import pytest

from marl_sampling import cli


@pytest.mark.parametrize(
    ("scenario", "policy", "suffix", "steps", "every", "frames"),
    [
        ("td-smoke", "physics_inspired", ".mp4", 6, 1, 7),  # the first frame and one per step
        ("pitch-smoke", "pitch_fl", ".gif", 9, 4, 4),  # frames 0, 4, 8 and the last
    ],
)
def test_record_writes_the_episode_s_frames(
    tmp_path, scenario, policy, suffix, steps, every, frames
):  # noqa: E501
    out = tmp_path / f"episode{suffix}"
    argv = ["record", "--scenario", scenario, "--policy", policy, "--seed", "1"]
    argv += ["--max-steps", str(steps), "--every", str(every), "--out", str(out)]
    assert cli.main(argv) == 0
    video = iio.imread(out, index=None)
    assert video.shape[0] == frames
    assert video.ndim == 4 and video.shape[-1] in (3, 4)
    assert np.ptp(video[0].astype(int)) > 50  # a drawn frame, not a blank one


def test_record_refuses_a_bad_format_and_an_unknown_scenario(tmp_path, capsys):
    base = ["record", "--policy", "random", "--max-steps", "2"]
    assert cli.main([*base, "--scenario", "td-smoke", "--out", str(tmp_path / "x.avi")]) == 2
    assert ".mp4" in capsys.readouterr().err
    assert cli.main([*base, "--scenario", "no-such", "--out", str(tmp_path / "x.gif")]) == 2
    assert not (tmp_path / "x.gif").exists()


@pytest.mark.parametrize(
    "gym_id",
    [
        "marl_sampling/QuadrotorWind-v0",
        "marl_sampling/PitchStand-v0",
    ],
)
def test_gymnasium_record_video_writes_every_frame_of_the_episode(tmp_path, gym_id):
    """Gymnasium's own ``RecordVideo`` (MoviePy, the ``video`` extra) on the Gymnasium envs: it
    collects the reset frame and one per step, each a drawn frame, and writes them to an MP4."""
    import gymnasium as gym

    import marl_sampling  # noqa: F401  (registers the ids)

    steps = 12
    env = gym.make(gym_id, render_mode="rgb_array", max_episode_steps=steps)
    env = gym.wrappers.RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda episode: True, disable_logger=True
    )
    env.reset(seed=3)
    env.action_space.seed(3)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        done = terminated or truncated
    assert len(env.recorded_frames) == steps + 1  # the reset frame and one per step
    env.close()
    (path,) = (tmp_path / "videos").glob("*.mp4")
    video = np.stack(list(iio.imiter(path)))
    # MoviePy rounds the clip's duration (frames / fps) and can drop the last frame in the file
    assert video.shape[0] in (steps, steps + 1)
    assert np.ptp(video[0].astype(int)) > 50


def test_record_shows_the_steps_on_a_progress_bar_unless_quiet(tmp_path, capsys):
    argv = ["record", "--scenario", "pitch-smoke", "--policy", "pitch_fl", "--max-steps", "7"]
    assert cli.main([*argv, "--out", str(tmp_path / "a.gif")]) == 0
    err = capsys.readouterr().err
    assert "recording a.gif" in err and "7/7" in err
    assert cli.main([*argv, "--quiet", "--out", str(tmp_path / "b.gif")]) == 0
    assert "recording" not in capsys.readouterr().err
