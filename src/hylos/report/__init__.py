"""Figures and reports: slope maps (Fig. 8), time series (Figs. 10-16), the reproduce report.

The names below load their module on first use (PEP 562), so that importing one submodule
(e.g. ``hylos.report.timeseries_figures`` for ``hylos simulate``'s figures) does not import
the others (the reproduce report's posture solvers load SciPy's optimizers, ~0.6 s of CPU).
"""

import sys
import types
from importlib import import_module

#: public name -> the submodule that defines it.
_WHERE = {
    "Comparison": "document",
    "Report": "document",
    "SIM_CASES": "reproduce",
    "reproduce": "reproduce",
    "slope_map_figure": "slope_map_figure",
    "plot_attitude": "timeseries_figures",
    "plot_forces_margin": "timeseries_figures",
    "plot_margin": "timeseries_figures",
    "plot_normal_forces": "timeseries_figures",
    "plot_pitch_roll": "timeseries_figures",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{_WHERE[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))


class _Package(types.ModuleType):
    """``hylos.report.reproduce`` is the function, as when this package imported it eagerly:
    the import system binds a loaded submodule to its name in the package, and the
    submodule ``hylos.report.reproduce`` has the function's name."""

    def __setattr__(self, name: str, value) -> None:
        if name == "reproduce" and isinstance(value, types.ModuleType):
            value = value.reproduce
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
