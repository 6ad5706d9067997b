"""Figures and reports: slope maps (Fig. 8), time series (Figs. 10-16), the reproduce report."""

from hylos.report.document import Comparison, Report
from hylos.report.reproduce import SIM_CASES, reproduce
from hylos.report.slope_map_figure import slope_map_figure
from hylos.report.timeseries_figures import (
    plot_attitude,
    plot_forces_margin,
    plot_margin,
    plot_normal_forces,
    plot_pitch_roll,
)

__all__ = [
    "SIM_CASES",
    "Comparison",
    "Report",
    "plot_attitude",
    "plot_forces_margin",
    "plot_margin",
    "plot_normal_forces",
    "plot_pitch_roll",
    "reproduce",
    "slope_map_figure",
]
