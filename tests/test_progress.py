"""hylos.progress: the one progress bar (tqdm on a terminal, a line per 10 % elsewhere)."""

from __future__ import annotations

import io

from hylos.progress import LOG_STEPS, Progress


def test_log_mode_writes_a_line_per_ten_percent_whatever_the_number_of_updates():
    stream = io.StringIO()
    with Progress(20.0, "run", unit="s", stream=stream) as bar:
        for i in range(2001):
            bar(i * 0.01, 20.0)
    lines = stream.getvalue().splitlines()
    assert len(lines) == LOG_STEPS + 1  # 0 %, 10 %, ..., 100 %
    assert "\r" not in stream.getvalue()
    assert lines[0].startswith("run:") and "0%" in lines[0]
    assert "100%" in lines[-1] and "20.0/20.0" in lines[-1]


def test_counts_stay_integers_and_postfix_is_shown():
    stream = io.StringIO()
    bar = Progress(4, "sweep", unit="variant", stream=stream)
    for i in range(4):
        bar.set_postfix(f"ok {i + 1}, failed 0")
        bar.update()
    bar.close()
    last = stream.getvalue().splitlines()[-1]
    assert "4/4" in last and "ok 4, failed 0" in last


def test_odd_values_never_raise_and_clip():
    stream = io.StringIO()
    bar = Progress(float("nan"), "x", stream=stream)
    bar(3.0)
    assert bar.fraction == 0.0
    bar = Progress(2, "y", stream=stream)
    bar.set(float("inf"))
    bar.set(10)
    assert bar.fraction == 1.0
    assert "nan" not in stream.getvalue().lower()


def test_disabled_writes_nothing_and_terminal_mode_draws_in_place():
    stream = io.StringIO()
    bar = Progress(5, "quiet", stream=stream, enabled=False)
    bar.update(5)
    bar.close()
    assert stream.getvalue() == ""
    bar = Progress(5, "tty", stream=stream, terminal=True)
    for _ in range(5):
        bar.update()
    bar.close()
    text = stream.getvalue()
    assert "\r" in text and "5/5" in text and text.endswith("\n")


def test_label_change_writes_a_line_off_a_terminal():
    stream = io.StringIO()
    bar = Progress(3, "step 1", stream=stream)
    bar.set_label("step 2")
    bar.close()
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("step 1") and lines[1].startswith("step 2")
