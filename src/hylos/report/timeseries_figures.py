"""Time-series figures of a run (any engine's :class:`~hylos.sim.log.SimLog`).

* :func:`plot_pitch_roll` — pitch and roll against the ground's equivalent angles (Figs. 14, 16);
* :func:`plot_attitude` — pitch and roll against their targets (Fig. 10);
* :func:`plot_normal_forces` — the normal force of every wheel (Fig. 11), optionally beside a
  second run (e.g. the rigid nominal posture);
* :func:`plot_margin` — the stability margin m_s (Fig. 12), optionally with a second run;
* :func:`plot_forces_margin` — normal forces and m_s of one run.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hylos.outputs import save_figure
from hylos.sim.log import SimLog


def run_label(log: SimLog) -> str:
    """What drove the run, for a legend: "rigid nominal posture" (controller none) or
    "posture control, <target> target" (the log's ``controller_mode`` / ``target`` meta)."""
    mode = log.meta.get("controller_mode")
    target = log.meta.get("target")
    if mode == "none":
        return "rigid nominal posture"
    if target and target != "None":
        return f"posture control, {target} target"
    return "posture control"


def _labels(log: SimLog, compare: SimLog | None, labels: Sequence[str] | None) -> Sequence[str]:
    if labels is not None:
        return labels
    return (run_label(log), run_label(compare) if compare is not None else "")


def _figure(figsize: tuple[float, float]):
    """A matplotlib Figure on the Agg canvas, without pyplot (not loaded, no figure manager to
    close): what ``plt.figure(figsize=...)`` gives with the default rcParams."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


#: [in] the figures' margins: room for the y tick labels and the y label (left, up to about
#: six characters a tick label), the x label (bottom), the suptitle (top); and between panels
MARGIN_IN = {"left": 0.85, "right": 0.15, "bottom": 0.6, "top": 0.5}
GAP_IN = 0.2
#: [in] more at the top and between panels when the panels have titles
PANEL_TITLE_IN = 0.2


def _layout(fig, titled: bool = False) -> None:
    """Fixed margins (:data:`MARGIN_IN`, :data:`GAP_IN`) for the figure's panels stacked in one
    column: what ``fig.tight_layout()`` gave these figures within ~0.3 in, without measuring
    every text first (a tight layout lays out and measures every tick label before the
    picture is drawn: ~0.06 s of CPU a figure, ~0.3 s of the five of a ``hylos simulate``)."""
    w, h = fig.get_size_inches()
    n = len(fig.axes)
    extra = PANEL_TITLE_IN if titled else 0.0
    top, bottom, gap = MARGIN_IN["top"] + extra, MARGIN_IN["bottom"], GAP_IN + extra
    panel = (h - top - bottom - gap * (n - 1)) / n  # [in] height of one panel
    fig.subplots_adjust(
        left=MARGIN_IN["left"] / w,
        right=1.0 - MARGIN_IN["right"] / w,
        bottom=bottom / h,
        top=1.0 - top / h,
        hspace=gap / panel,  # a fraction of the mean panel height (matplotlib's unit)
    )


def _finish(fig, path: str | Path, title: str | None, log: SimLog, titled: bool = False) -> Path:
    """Suptitle, the fixed layout (:func:`_layout`; ``titled``: the panels have titles), PNG
    at 120 dpi."""
    fig.suptitle(title or str(log.meta.get("scenario", "")))
    _layout(fig, titled)
    path = Path(path)
    save_figure(fig, path, dpi=120)
    return path


def plot_pitch_roll(
    log: SimLog,
    path: str | Path,
    compare: SimLog | None = None,
    labels: Sequence[str] | None = None,
    title: str | None = None,
) -> Path:
    """Pitch and roll [deg] against time with the ground's equivalent slope angles (Fig. 14).

    Solid: the ground's equivalent pitch and roll (the rigid nominal posture's attitude on the
    average plane of the contacts); dashed: the platform's. ``compare`` adds a second run
    (e.g. without control) dotted.
    """
    labels = _labels(log, compare, labels)
    fig = _figure((8, 5.5))
    axes = fig.subplots(2, 1, sharex=True)
    t = log.time
    for ax, key, name in ((axes[0], "pitch", "pitch"), (axes[1], "roll", "roll")):
        ax.plot(t, np.degrees(log[f"ground_{key}"]), "k-", lw=1.2, label=f"ground {name}")
        ax.plot(t, np.degrees(log[key]), "C0--", lw=1.5, label=f"{name}, {labels[0]}")
        if compare is not None:
            ax.plot(
                compare.time, np.degrees(compare[key]), "C3:", lw=1.5, label=f"{name}, {labels[1]}"
            )
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[1].set_xlabel("time [s]")
    return _finish(fig, path, title, log)


def plot_forces_margin(log: SimLog, path: str | Path, title: str | None = None) -> Path:
    """Normal forces f_n [N] of every wheel and the stability margin m_s [rad] against time."""
    fig = _figure((8, 5.5))
    axes = fig.subplots(2, 1, sharex=True)
    t = log.time
    legs = log.meta.get("leg_names", [])
    fn = log["force"][..., 2]
    for i in range(fn.shape[1]):
        axes[0].plot(t, fn[:, i], lw=1.2, label=legs[i] if i < len(legs) else str(i))
    axes[0].set_ylabel("normal force [N]")
    axes[0].legend(loc="best", fontsize=8, ncol=4)
    axes[0].grid(True, alpha=0.3)
    axes[1].plot(t, log["margin"], "C2-", lw=1.5)
    axes[1].axhline(0.0, color="k", lw=0.8)
    axes[1].set_ylabel("stability margin m_s [rad]")
    axes[1].set_xlabel("time [s]")
    axes[1].grid(True, alpha=0.3)
    return _finish(fig, path, title, log)


def plot_attitude(
    log: SimLog,
    path: str | Path,
    compare: SimLog | None = None,
    labels: Sequence[str] | None = None,
    title: str | None = None,
) -> Path:
    """Pitch and roll [deg] against time with their targets p* (Fig. 10); ``compare`` adds a
    second run dotted."""
    fig = _figure((8, 5.5))
    axes = fig.subplots(2, 1, sharex=True)
    t = log.time
    target = np.asarray(log["p_target"])
    labels = _labels(log, compare, labels)
    for ax, key, col in ((axes[0], "pitch", 1), (axes[1], "roll", 0)):
        ax.plot(t, np.degrees(target[:, col]), "k-", lw=1.0, label=f"target {key}")
        ax.plot(t, np.degrees(log[key]), "C0-", lw=1.4, label=f"{key}, {labels[0]}")
        if compare is not None:
            ax.plot(compare.time, np.degrees(compare[key]), "C3:", lw=1.4, label=labels[1])
        ax.set_ylabel(f"{key} [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[1].set_xlabel("time [s]")
    return _finish(fig, path, title, log)


def plot_normal_forces(
    log: SimLog,
    path: str | Path,
    compare: SimLog | None = None,
    labels: Sequence[str] | None = None,
    title: str | None = None,
) -> Path:
    """Normal force f_n [N] of every wheel against time (Fig. 11); with ``compare``, two panels
    (``compare`` first, as the paper shows the rigid posture above the controlled one)."""
    labels = _labels(log, compare, labels)
    runs = [(compare, labels[1]), (log, labels[0])] if compare is not None else [(log, labels[0])]
    fig = _figure((8, 2.8 * len(runs) + 0.6))
    axes = fig.subplots(len(runs), 1, sharex=True, sharey=True)
    axes = np.atleast_1d(axes)
    for ax, (run, label) in zip(axes, runs, strict=True):
        legs = run.meta.get("leg_names", [])
        fn = np.asarray(run["force"])[..., 2]
        for i in range(fn.shape[1]):
            ax.plot(run.time, fn[:, i], lw=1.1, label=legs[i] if i < len(legs) else str(i))
        ax.set_ylabel("normal force [N]")
        ax.set_title(label, fontsize=9)
        ax.legend(loc="best", fontsize=8, ncol=4)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    return _finish(fig, path, title, log, titled=True)


def plot_margin(
    log: SimLog,
    path: str | Path,
    compare: SimLog | None = None,
    labels: Sequence[str] | None = None,
    title: str | None = None,
) -> Path:
    """The stability margin m_s [rad] (Eq. 10) against time (Fig. 12), ``compare`` dotted."""
    labels = _labels(log, compare, labels)
    fig = _figure((8, 3.4))
    ax = fig.subplots(1, 1)
    ax.plot(log.time, log["margin"], "C2-", lw=1.5, label=labels[0])
    if compare is not None:
        ax.plot(compare.time, compare["margin"], "C3:", lw=1.5, label=labels[1])
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylabel("stability margin m_s [rad]")
    ax.set_xlabel("time [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _finish(fig, path, title, log)
