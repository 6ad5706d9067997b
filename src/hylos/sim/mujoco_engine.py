"""Transitional alias of :mod:`hylos.sim.mujoco.scenario_engine` (scenarios on MuJoCo) and
:mod:`hylos.sim.mujoco.viewer`; import from those.

Kept while parallel work still imports the old module; it will be removed.
"""

from hylos.sim.mujoco.scenario_engine import *  # noqa: F403
from hylos.sim.mujoco.scenario_engine import __all__ as _engine_all
from hylos.sim.mujoco.viewer import display_available, open_viewer, render_still

__all__ = [*_engine_all, "display_available", "open_viewer", "render_still"]
