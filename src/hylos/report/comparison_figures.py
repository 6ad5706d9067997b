"""Figures that put several runs side by side (Figs. 10-12, 14, 16 of the paper).

``runs`` maps a controller name ("none", "suboptimal", "optimal") to its log; each run is drawn
in its own colour and labelled by its controller. Comparable panels share their y-axis.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from hylos.outputs import save_figure
from hylos.sim.log import SimLog

LABELS = {
    "none": "rigid nominal posture",
    "suboptimal": "sub-optimal posture control",
    "optimal": "on-line optimal posture control",
    "fixed": "fixed posture target",
}
SHORT = {"none": "rigid", "suboptimal": "sub-optimal", "optimal": "optimal"}
STYLES = {"none": ("tab:red", "-"), "suboptimal": ("tab:blue", "--"), "optimal": ("tab:green", ":")}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _finite(x: np.ndarray) -> np.ndarray:
    """NaN where a value is not finite, so a plot never receives inf."""
    x = np.asarray(x, dtype=float)
    return np.where(np.isfinite(x), x, np.nan)


def _save(fig, path: str | Path, title: str) -> Path:
    plt = _pyplot()
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    save_figure(fig, path, dpi=90)
    plt.close(fig)
    return path


def plot_attitude_runs(
    runs: Mapping[str, SimLog], path: str | Path, title: str, ground_from: str | None = None
) -> Path:
    """Pitch and roll [deg] against time for each run, with each run's own ground line: the
    equivalent slope angles under that run's wheels (the attitude of its average contact
    plane, Fig. 14), thin, in the run's colour, since runs at different speeds are on
    different ground at the same time. ``ground_from`` names one run whose ground line alone
    is drawn (black)."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for ax, name, ground in ((axes[0], "pitch", "ground_pitch"), (axes[1], "roll", "ground_roll")):
        for key, log in runs.items():
            if ground not in log or (ground_from is not None and key != ground_from):
                continue
            color = "k" if ground_from is not None else STYLES.get(key, ("tab:gray", "-"))[0]
            ax.plot(
                log.time,
                np.degrees(_finite(log[ground])),
                color=color,
                lw=0.8,
                alpha=0.55,
                label=f"ground under the {SHORT.get(key, key)} run",
            )
        for key, log in runs.items():
            color, ls = STYLES.get(key, ("tab:gray", "-"))
            ax.plot(
                log.time,
                np.degrees(_finite(log[name])),
                color=color,
                ls=ls,
                lw=1.5,
                label=LABELS.get(key, key),
            )
        ax.set_ylabel(f"{name} [°]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[1].set_xlabel("time [s]")
    return _save(fig, path, title)


def plot_normal_forces_runs(
    runs: Mapping[str, SimLog],
    path: str | Path,
    title: str,
    leg_names: tuple[str, ...] = ("FL", "FR", "RL", "RR"),
) -> Path:
    """Normal force of each wheel [N] against time, one panel per run (Fig. 11), all panels on
    one y-range so runs compare by eye."""
    plt = _pyplot()
    fig, axes = plt.subplots(
        len(runs), 1, figsize=(8, 2.4 * len(runs) + 0.6), sharex=True, sharey=True, squeeze=False
    )
    for ax, (key, log) in zip(axes[:, 0], runs.items(), strict=True):
        fn = _finite(log["force"][..., 2])
        names = log.meta.get("leg_names") or leg_names
        for i in range(fn.shape[-1]):
            ax.plot(log.time, fn[:, i], lw=1.0, label=names[i] if i < len(names) else str(i))
        ax.set_ylabel("$f_n$ [N]")
        ax.set_title(LABELS.get(key, key), fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=4, loc="upper right")
    axes[0, 0].set_ylim(bottom=0.0)
    axes[-1, 0].set_xlabel("time [s]")
    return _save(fig, path, title)


def plot_margin_runs(runs: Mapping[str, SimLog], path: str | Path, title: str) -> Path:
    """Stability margin m_s [rad] (Eq. 10) against time for each run (Fig. 12)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for key, log in runs.items():
        color, ls = STYLES.get(key, ("tab:gray", "-"))
        ax.plot(log.time, _finite(log["margin"]), color=color, ls=ls, label=LABELS.get(key, key))
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("$m_s$ [rad] (Eq. 10)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path, title)
