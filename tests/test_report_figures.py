"""The report's figures: shared y-ranges, each run's own ground line, legends that name the
controller, Fig. 8's limits beyond the grid drawn visibly (synthetic logs, fast)."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hylos.sim.log import SimLog  # noqa: E402


def _log(mode: str, scale: float, k: int = 50) -> SimLog:
    t = np.arange(k) * 0.1
    force = np.zeros((k, 4, 3))
    force[..., 2] = 30.0 + scale * np.sin(t)[:, None] * np.array([1, -1, 1, -1])
    return SimLog(
        channels={
            "time": t,
            "pitch": 0.01 * scale * t,
            "roll": 0.02 * scale * t,
            "ground_pitch": 0.05 * scale * t,
            "ground_roll": 0.04 * scale * t,
            "p_target": np.zeros((k, 7)),
            "force": force,
            "margin": np.full(k, 0.5),
        },
        labels={},
        meta={
            "controller_mode": mode,
            "target": "suboptimal",
            "leg_names": ["FL", "FR", "RL", "RR"],
        },
    )


def test_normal_force_panels_share_one_y_range(tmp_path, monkeypatch):
    from hylos.report import comparison_figures as cf

    figs = []
    monkeypatch.setattr(cf, "save_figure", lambda fig, path, dpi: figs.append(fig))
    monkeypatch.setattr(plt, "close", lambda fig: None)
    runs = {"none": _log("none", 40.0), "suboptimal": _log("posture", 2.0)}
    cf.plot_normal_forces_runs(runs, tmp_path / "f.png", "t")
    axes = [ax for ax in figs[0].axes if ax.get_lines()]
    assert len(axes) == 2
    assert axes[0].get_ylim() == axes[1].get_ylim()
    assert axes[1].get_ylim()[1] >= 69.0  # the rigid run's peak, on the controlled panel too


def test_each_run_has_its_own_ground_line(tmp_path, monkeypatch):
    from hylos.report import comparison_figures as cf

    figs = []
    monkeypatch.setattr(cf, "save_figure", lambda fig, path, dpi: figs.append(fig))
    monkeypatch.setattr(plt, "close", lambda fig: None)
    runs = {"none": _log("none", 1.0), "suboptimal": _log("posture", 0.5)}
    cf.plot_attitude_runs(runs, tmp_path / "a.png", "t")
    pitch_ax = figs[0].axes[0]
    ground = [ln for ln in pitch_ax.get_lines() if ln.get_label().startswith("ground")]
    assert len(ground) == 2
    for line, log in zip(ground, runs.values(), strict=True):
        np.testing.assert_allclose(line.get_ydata(), np.degrees(log["ground_pitch"]))


def test_legends_name_the_controller(tmp_path, monkeypatch):
    from hylos.report import timeseries_figures as tf

    figs = []
    monkeypatch.setattr(tf, "save_figure", lambda fig, path, dpi: figs.append(fig))
    monkeypatch.setattr(plt, "close", lambda fig: None)
    for fn in ("plot_pitch_roll", "plot_attitude", "plot_margin", "plot_normal_forces"):
        getattr(tf, fn)(_log("none", 1.0), tmp_path / "x.png")
    labels = [
        text.get_text()
        for fig in figs
        for ax in fig.axes
        for text in ([*ax.get_legend().get_texts(), ax.title] if ax.get_legend() else [ax.title])
    ]
    assert not any("posture control" in lab for lab in labels), labels
    assert any("rigid nominal posture" in lab for lab in labels)
    figs.clear()
    tf.plot_margin(_log("posture", 1.0), tmp_path / "y.png")
    legend = [t.get_text() for t in figs[0].axes[0].get_legend().get_texts()]
    assert legend == ["posture control, suboptimal target"]


def test_fig8_draws_limits_beyond_the_grid_outside_the_frame_with_degree_labels():
    from hylos.posture.slope_map import SlopeMap
    from hylos.report.slope_map_figure import slope_map_figure

    headings = np.radians(np.arange(0, 360, 30.0))
    slopes = np.radians(np.arange(0, 61, 5.0))
    n = len(headings)
    lim = {
        "stability": np.array([np.full(n, slopes[-1])]),  # never failed on the grid
        "controllability": np.array([np.full(n, math.radians(38.0))]),
        "workspace": np.array([np.full(n, slopes[-1])]),
    }
    bounded = {
        "stability": np.zeros((1, n), bool),
        "controllability": np.ones((1, n), bool),
        "workspace": np.zeros((1, n), bool),
    }
    smap = SlopeMap.__new__(SlopeMap)
    for name, value in {
        "vehicle": "test",
        "postures": ("suboptimal",),
        "headings": headings,
        "slopes": slopes,
        "limits": lim,
        "bounded": bounded,
        "friction": 0.8,
    }.items():
        object.__setattr__(smap, name, value)
    fig = slope_map_figure(smap)
    ax = fig.axes[0]
    stab = next(ln for ln in ax.get_lines() if "stability" in ln.get_label())
    r = stab.get_ydata()
    assert np.all(r > 60.0) and np.all(r < ax.get_ylim()[1])  # beyond the grid, inside the plot
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert "≥ 60°" in labels and all(lab.endswith("°") for lab in labels if lab)
    texts = [t.get_text() for t in ax.texts]
    assert r"$\eta_s$" in texts
    title = fig._suptitle.get_text()
    assert r"$\eta_s$" in title and " eta_s" not in title  # a symbol, not ASCII
    plt.close(fig)
