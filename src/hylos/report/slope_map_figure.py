"""The polar figure of Fig. 8: limit slopes η_s (radius) against the heading θ_s (angle)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hylos.outputs import save_figure
from hylos.posture.slope_map import CRITERIA, SlopeMap

_STYLE = {
    "stability": {"color": "tab:blue", "linestyle": "-", "label": r"stability limit ($m_s = 0$)"},
    "controllability": {
        "color": "tab:red",
        "linestyle": "--",
        "label": r"controllability limit ($\rho_{max} = f_s$)",
    },
    "workspace": {"color": "tab:gray", "linestyle": ":", "label": "leg workspace limit"},
}
_TITLES = {"nominal": "Nominal posture", "suboptimal": "Sub-optimal posture", "optimal": "Optimal"}
#: the outer ring beyond the grid's largest slope, where limits not reached are drawn [x rmax]
_BEYOND = 1.12


def slope_map_figure(result: SlopeMap, path: str | Path | None = None, dpi: int = 150):
    """Draw one polar panel per posture (Fig. 8); save to ``path`` (png/pdf/svg) when given.

    Radius: the limit slope η_s [°]; angle: the heading θ_s [°] of the vehicle's x axis from
    the line of steepest slope. A limit not reached on the grid at a heading (the slope can go
    beyond the grid's largest, e.g. the sub-optimal posture's stability) is drawn on an outer
    ring labelled "≥ <largest slope>°", outside the polar frame, so it stays visible. At print
    size: 3.4 in per panel, 8-9 pt text. Returns the matplotlib Figure. Uses whatever backend
    is active (set MPLBACKEND=Agg for files only).
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    n = len(result.postures)
    fig, axes = plt.subplots(
        1, n, subplot_kw={"projection": "polar"}, figsize=(3.4 * n, 3.9), squeeze=False
    )
    theta = np.append(result.headings, result.headings[0] + 2 * math.pi)
    rmax = math.degrees(result.slopes[-1])
    outer = rmax * _BEYOND
    for ax, (k, name) in zip(axes[0], enumerate(result.postures), strict=True):
        for crit in CRITERIA:
            bounded = np.asarray(result.bounded[crit][k], dtype=bool)
            if crit == "workspace" and not np.any(bounded):
                continue  # never limiting on this grid (e.g. the rigid nominal posture)
            lim = np.degrees(np.asarray(result.limits[crit][k], dtype=float))
            r = np.where(bounded, lim, outer)  # not reached: on the outer ring
            r = np.append(r, r[0])
            ax.plot(theta, r, linewidth=1.6, **_STYLE[crit])
        ax.set_ylim(0, outer * 1.07)
        ticks = [t for t in (15, 30, 45, 60, 75) if t < rmax - 5]
        ax.set_yticks([*ticks, outer])
        ax.set_yticklabels([f"{t}°" for t in ticks] + [f"≥ {rmax:g}°"])
        ax.set_xticks(np.radians(np.arange(0, 360, 45)))
        ax.set_xticklabels([f"{d}°" for d in range(0, 360, 45)])
        ax.set_theta_zero_location("E")
        ax.set_title(_TITLES.get(name, name), pad=12, fontsize=9)
        ax.set_rlabel_position(100)
        ax.tick_params(labelsize=7)
        ax.text(math.radians(103), outer * 1.3, r"$\eta_s$", fontsize=9, ha="center")
        ax.text(math.radians(-8), outer * 1.28, r"$\theta_s$", fontsize=9, ha="center")
    handles, labels = axes[0][0].get_legend_handles_labels()
    for ax in axes[0][1:]:
        h, lab = ax.get_legend_handles_labels()
        for hh, ll in zip(h, lab, strict=True):
            if ll not in labels:
                handles.append(hh)
                labels.append(ll)
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(
        f"Fig. 8 — {result.vehicle}: limit slope $\\eta_s$ [°] (radius) against heading "
        f"$\\theta_s$ (angle), $f_s$ = {result.friction:g}",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0.08, 1, 0.94))
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        save_figure(fig, path, dpi=dpi)
    return fig
