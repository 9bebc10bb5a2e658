"""train.curve: the PNG of recorded training curves; its summary's "best" follows the metric's
direction, and bad input exits 2 with the reason."""

import json

from train import curve


def _curve(tmp_path, name, scenario, values):
    path = tmp_path / name / "training_curve.json"
    path.parent.mkdir()
    path.write_text(json.dumps({
        "scenario": scenario, "eval_seeds": [0, 1], "baseline": "b", "baseline_value": 0.5,
        "baseline_interval": {"ci_low": 0.4, "ci_high": 0.6}, "timesteps": [10, 20, 30],
        "value": values, "interval": [[v - 0.1, v + 0.1] for v in values]}))  # fmt: skip
    return path


def test_the_figure_is_written_and_best_follows_the_direction(tmp_path, capsys):
    up = _curve(tmp_path, "a", "proximity-flight", [1.0, 3.0, 2.0])  # return: higher is better
    down = _curve(tmp_path, "b", "gp-explore-exploit", [0.3, 0.1, 0.2])  # error: lower
    out = tmp_path / "a.png"
    summary = curve.draw([up], out, hlines=["other=2.5"])
    assert out.stat().st_size > 0 and summary["a"] == {"last": 2.0, "best": 3.0}
    assert curve.draw([down], tmp_path / "b.png")["b"]["best"] == 0.1
    assert curve.main([str(up), "--hline", "nonumber", "--out", str(tmp_path / "c.png")]) == 2
    assert "NAME=VALUE" in capsys.readouterr().err
    assert curve.main([str(up), "--labels", "x", "y", "--out", str(tmp_path / "d.png")]) == 2
