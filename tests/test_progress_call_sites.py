"""The three commands that draw progress (simulate, slope-map, reproduce) use hylos.progress:
off a terminal (a log file, CI, a pipe) each writes a bounded number of lines however often the
run reports progress."""

from __future__ import annotations

import io

from hylos.cli.main import main
from hylos.cli.posture_commands import SlopeMapProgress
from hylos.report.reproduce import StepProgress

#: LOG_STEPS (10 %) + the 0 % line, per label
LINES_PER_LABEL = 11


def test_simulate_on_mujoco_writes_a_bounded_log_of_progress(tmp_path, capsys):
    # MuJoCo reports progress at every control tick: 20 ticks here (2 s at 10 Hz); the old
    # bar drew a line per 10 % but a line per call once it was not a terminal
    out = tmp_path / "run"
    argv = ["simulate", "paper-exp-slopes", "--engine", "mujoco", "--duration", "2"]
    assert main([*argv, "--out", str(out), "--no-figure"]) == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("paper-exp-slopes")]
    assert 2 <= len(lines) <= LINES_PER_LABEL, err
    assert "100%" in lines[-1] and "\r" not in err


def test_simulate_no_progress_draws_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["simulate", "paper-exp-slopes", "--duration", "1", "--no-figure", "--no-progress"]
    assert main([*argv, "--out", str(out)]) == 0
    assert capsys.readouterr().err == ""


def test_slope_map_progress_is_bounded_per_posture():
    stream = io.StringIO()
    bar = SlopeMapProgress(stream)
    for label in ("nominal", "suboptimal", "optimal"):
        for done in range(0, 1001):
            bar(label, done, 1000)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) <= 3 * LINES_PER_LABEL, lines
    assert lines[-1].startswith("optimal") and "100%" in lines[-1]
    assert "\r" not in stream.getvalue()


def test_reproduce_progress_is_bounded_over_its_steps():
    stream = io.StringIO()
    progress = StepProgress(4, stream)
    for step in range(4):
        progress.start(f"step {step}")
        for k in range(1000):
            progress.update(k / 1000)
        progress.finish_step()
    lines = stream.getvalue().splitlines()
    assert len(lines) <= 4 + LINES_PER_LABEL + 1, lines  # a line per step label + per 10 %
    assert "4/4" in lines[-1] and "100%" in lines[-1]


def test_reproduce_progress_without_a_stream_is_silent():
    progress = StepProgress(2, None)
    progress.start("a")
    progress.update(0.5)
    progress.finish_step()
    progress.finish_step()  # nothing to write to, nothing raised
