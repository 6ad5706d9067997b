"""Figures that put several runs side by side (Figs. 10-12, 14, 16 of the paper)."""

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
}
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


def plot_attitude_runs(
    runs: Mapping[str, SimLog], path: str | Path, title: str, ground_from: str | None = "none"
) -> Path:
    """Pitch and roll [deg] against time for each run; the ground's equivalent angles (the
    attitude of the average contact plane, Fig. 14) from the run ``ground_from``."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for ax, name, ground in ((axes[0], "pitch", "ground_pitch"), (axes[1], "roll", "ground_roll")):
        if ground_from in runs and ground in runs[ground_from]:
            log = runs[ground_from]
            ax.plot(
                log.time,
                np.degrees(_finite(log[ground])),
                color="k",
                lw=1.0,
                label="ground (equivalent slope)",
            )
        for key, log in runs.items():
            color, ls = STYLES.get(key, ("tab:gray", "-"))
            ax.plot(
                log.time,
                np.degrees(_finite(log[name])),
                color=color,
                ls=ls,
                label=LABELS.get(key, key),
            )
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[1].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    save_figure(fig, path, dpi=90)
    plt.close(fig)
    return path


def plot_normal_forces_runs(
    runs: Mapping[str, SimLog],
    path: str | Path,
    title: str,
    leg_names: tuple[str, ...] = ("FL", "FR", "RL", "RR"),
) -> Path:
    """Normal force of each wheel [N] against time, one panel per run (Fig. 11)."""
    plt = _pyplot()
    fig, axes = plt.subplots(
        len(runs), 1, figsize=(8, 2.4 * len(runs) + 0.6), sharex=True, squeeze=False
    )
    for ax, (key, log) in zip(axes[:, 0], runs.items(), strict=True):
        fn = _finite(log["force"][..., 2])
        for i, leg in enumerate(leg_names[: fn.shape[-1]]):
            ax.plot(log.time, fn[:, i], lw=1.0, label=leg)
        ax.set_ylabel("f_n [N]")
        ax.set_title(LABELS.get(key, key), fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=4, loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    save_figure(fig, path, dpi=90)
    plt.close(fig)
    return path


def plot_margin_runs(runs: Mapping[str, SimLog], path: str | Path, title: str) -> Path:
    """Stability margin m_s [rad] against time for each run (Fig. 12)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for key, log in runs.items():
        color, ls = STYLES.get(key, ("tab:gray", "-"))
        ax.plot(log.time, _finite(log["margin"]), color=color, ls=ls, label=LABELS.get(key, key))
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("m_s [rad]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    save_figure(fig, path, dpi=90)
    plt.close(fig)
    return path
