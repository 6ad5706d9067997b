"""The polar figure of Fig. 8: limit slopes eta_s (radius) against the heading theta_s (angle)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hylos.outputs import save_figure
from hylos.posture.slope_map import CRITERIA, SlopeMap

_STYLE = {
    "stability": {"color": "tab:blue", "linestyle": "-", "label": "stability limit (m_s = 0)"},
    "controllability": {
        "color": "tab:red",
        "linestyle": "--",
        "label": "controllability limit (rho_max = f_s)",
    },
    "workspace": {"color": "tab:gray", "linestyle": ":", "label": "leg workspace limit"},
}
_TITLES = {"nominal": "Nominal posture", "suboptimal": "Sub-optimal posture", "optimal": "Optimal"}


def slope_map_figure(result: SlopeMap, path: str | Path | None = None, dpi: int = 150):
    """Draw one polar panel per posture; save to ``path`` (png/pdf/svg) when given.

    A limit that never failed on the grid is drawn at the grid's largest slope (thin line).
    Returns the matplotlib Figure. Uses whatever backend is active (set MPLBACKEND=Agg for
    files only).
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    n = len(result.postures)
    fig, axes = plt.subplots(
        1, n, subplot_kw={"projection": "polar"}, figsize=(4.6 * n, 4.9), squeeze=False
    )
    theta = np.append(result.headings, result.headings[0] + 2 * math.pi)
    rmax = math.degrees(result.slopes[-1])
    for ax, (k, name) in zip(axes[0], enumerate(result.postures), strict=True):
        for crit in CRITERIA:
            lim = np.degrees(result.limits[crit][k])
            if crit == "workspace" and not np.any(result.bounded[crit][k]):
                continue  # never limiting on this grid (e.g. the rigid nominal posture)
            r = np.append(lim, lim[0])
            ax.plot(theta, r, linewidth=1.8, **_STYLE[crit])
        ax.set_ylim(0, rmax)
        ax.set_theta_zero_location("E")
        ax.set_title(_TITLES.get(name, name), pad=14)
        ax.set_rlabel_position(100)
        ax.tick_params(labelsize=8)
    handles, labels = axes[0][0].get_legend_handles_labels()
    for ax in axes[0][1:]:
        h, lab = ax.get_legend_handles_labels()
        for hh, ll in zip(h, lab, strict=True):
            if ll not in labels:
                handles.append(hh)
                labels.append(ll)
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(
        f"{result.vehicle}: limit slope eta_s [deg] vs heading theta_s (f_s = {result.friction:g})",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        save_figure(fig, path, dpi=dpi)
    return fig
