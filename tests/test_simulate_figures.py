"""``hylos simulate``'s five figures keep their content (axes, lines, labels, titles) and a
layout that fits (drawn without pyplot, fixed margins); importing them loads neither pyplot
nor SciPy's optimizers (synthetic logs, fast)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hylos.cli.simulate import FIGURES
from hylos.sim.log import SimLog

#: figure function -> per axes, (y label, number of series drawn over the whole log, legend
#: texts or None); the margin's zero line is checked below.
EXPECTED = {
    "plot_pitch_roll": [
        ("pitch [deg]", 2, ["ground pitch", "pitch, rigid nominal posture"]),
        ("roll [deg]", 2, ["ground roll", "roll, rigid nominal posture"]),
    ],
    "plot_attitude": [
        ("pitch [deg]", 2, ["target pitch", "pitch, rigid nominal posture"]),
        ("roll [deg]", 2, ["target roll", "roll, rigid nominal posture"]),
    ],
    "plot_normal_forces": [("normal force [N]", 4, ["FL", "FR", "RL", "RR"])],
    "plot_margin": [("stability margin m_s [rad]", 1, ["rigid nominal posture"])],
    "plot_forces_margin": [
        ("normal force [N]", 4, ["FL", "FR", "RL", "RR"]),
        ("stability margin m_s [rad]", 1, None),
    ],
}


def _log(k: int = 200) -> SimLog:
    t = np.arange(k) * 0.05
    force = np.zeros((k, 4, 3))
    force[..., 2] = 30.0 + 5.0 * np.sin(t)[:, None] * np.array([1, -1, 1, -1])
    return SimLog(
        channels={
            "time": t,
            "pitch": 0.01 * t,
            "roll": -0.02 * t,
            "ground_pitch": 0.05 * t,
            "ground_roll": 0.04 * t,
            "p_target": np.zeros((k, 7)),
            "force": force,
            "margin": 0.5 + 0.1 * np.cos(t),
        },
        labels={},
        meta={"controller_mode": "none", "leg_names": ["FL", "FR", "RL", "RR"]},
    )


@pytest.mark.parametrize(("fn", "name"), FIGURES)
def test_each_simulate_figure_keeps_its_axes_lines_and_labels(tmp_path, monkeypatch, fn, name):
    from hylos.report import timeseries_figures as tf

    figs = []
    saved = tf.save_figure
    monkeypatch.setattr(
        tf, "save_figure", lambda fig, path, dpi: figs.append(fig) or saved(fig, path, dpi=dpi)
    )
    log = _log()
    path = getattr(tf, fn)(log, tmp_path / name, title="scenario: kinematic")
    assert path == tmp_path / name and path.stat().st_size > 10_000  # a PNG with a picture
    (fig,) = figs
    assert fig.get_suptitle() == "scenario: kinematic"
    axes = fig.axes
    assert len(axes) == len(EXPECTED[fn])
    for ax, (ylabel, n_lines, legend) in zip(axes, EXPECTED[fn], strict=True):
        assert ax.get_ylabel() == ylabel
        lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == len(log.time)]
        assert len(lines) == n_lines
        for line in lines:  # the whole series is drawn (no decimation)
            np.testing.assert_array_equal(line.get_xdata(), log.time)
        got = [t.get_text() for t in ax.get_legend().get_texts()] if ax.get_legend() else None
        assert got == legend
        assert ax.xaxis.get_gridlines()[0].get_visible()  # grid on
    assert axes[-1].get_xlabel() == "time [s]"
    # the fixed layout: not matplotlib's default margins, no layout engine left on the figure
    # (savefig would run it), every text inside the picture and clear of the other panels
    assert axes[0].get_position().x0 != pytest.approx(0.125)
    assert fig.get_layout_engine() is None
    _texts_fit(fig)


def _texts_fit(fig) -> None:
    """Each panel with all it draws (axis and tick labels, title, legend) lies inside the
    figure and clear of the other panels, and the suptitle above them (pixels, as drawn)."""
    fig.canvas.draw()  # at the figure's own dpi (savefig drew it at another)
    renderer = fig.canvas.get_renderer()
    width, height = fig.canvas.get_width_height()
    frames = [ax.get_window_extent(renderer) for ax in fig.axes]
    for i, ax in enumerate(fig.axes):
        box = ax.get_tightbbox(renderer)
        assert box.x0 >= 0 and box.y0 >= 0 and box.x1 <= width and box.y1 <= height, (i, box)
        for j, other in enumerate(frames):
            assert j == i or box.y1 <= other.y0 or box.y0 >= other.y1, (i, j)
    title = fig._suptitle.get_window_extent(renderer)
    assert title.y1 <= height and all(title.y0 >= ax.get_tightbbox(renderer).y1 for ax in fig.axes)


def test_margin_figures_draw_the_zero_line_and_the_series(tmp_path, monkeypatch):
    from hylos.report import timeseries_figures as tf

    figs = []
    monkeypatch.setattr(tf, "save_figure", lambda fig, path, dpi: figs.append(fig))
    log = _log()
    tf.plot_margin(log, tmp_path / "m.png")
    tf.plot_forces_margin(log, tmp_path / "f.png")
    for ax in (figs[0].axes[0], figs[1].axes[1]):
        ys = [np.asarray(ln.get_ydata()) for ln in ax.get_lines()]
        assert any(np.array_equal(y, log["margin"]) for y in ys)
        assert any(y.size == 2 and np.all(y == 0.0) for y in ys)  # axhline(0)


def test_simulate_figures_load_neither_pyplot_nor_scipy_optimize():
    code = (
        "import sys; import hylos.report.timeseries_figures as tf; import hylos.report;"
        "print('matplotlib.pyplot' in sys.modules, 'scipy.optimize' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_report_package_names_load_on_first_use():
    import importlib

    import hylos.report as report

    for name in report.__all__:
        assert getattr(report, name) is getattr(
            importlib.import_module(f"hylos.report.{report._WHERE[name]}"), name
        )
    assert callable(report.reproduce)  # the function, not the submodule of the same name
    with pytest.raises(AttributeError):
        report.no_such_name  # noqa: B018


def test_the_cli_draws_the_same_pngs_with_matplotlib_imported_lighter(tmp_path):
    """``hylos simulate`` imports the figures' module by ``figures_module`` (matplotlib's
    artists without their ``set`` property lists): the same PNG bytes as the plain import."""
    tests = str(Path(__file__).parent)
    code = (
        "import sys, numpy as np\n"
        f"sys.path.insert(0, {tests!r})\n"
        "from test_simulate_figures import _log\n"
        "import hylos.cli.simulate as cs\n"
        "tf = cs.figures_module() if sys.argv[1] == 'cli' else __import__("
        "'hylos.report.timeseries_figures', fromlist=['x'])\n"
        "import matplotlib.artist, matplotlib.lines\n"
        "print(len(matplotlib.lines.Line2D.set.__doc__ or ''))\n"
        "tf.plot_pitch_roll(_log(), sys.argv[2], title='t')\n"
    )
    docs = {}
    for way in ("cli", "plain"):
        out = subprocess.run(
            [sys.executable, "-c", code, way, str(tmp_path / f"{way}.png")],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        docs[way] = int(out.stdout.split()[-1])
    assert (tmp_path / "cli.png").read_bytes() == (tmp_path / "plain.png").read_bytes()
    assert docs["plain"] > 1000 > docs["cli"]  # the property list was left out, nothing else
