"""Time-series figures of a run: pitch and roll against time (Fig. 14), normal forces, m_s."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hylos.sim.log import SimLog


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_pitch_roll(
    log: SimLog,
    path: str | Path,
    compare: SimLog | None = None,
    labels: Sequence[str] = ("posture control", "rigid nominal posture"),
    title: str | None = None,
) -> Path:
    """Pitch and roll [deg] against time with the ground's equivalent slope angles (Fig. 14).

    Solid: the ground's equivalent pitch and roll (the rigid nominal posture's attitude on the
    average plane of the contacts); dashed: the platform's. ``compare`` adds a second run
    (e.g. without control) dotted.
    """
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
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
    fig.suptitle(title or str(log.meta.get("scenario", "")))
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_forces_margin(log: SimLog, path: str | Path, title: str | None = None) -> Path:
    """Normal forces f_n [N] of every wheel and the stability margin m_s [rad] against time."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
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
    fig.suptitle(title or str(log.meta.get("scenario", "")))
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
