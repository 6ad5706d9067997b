"""Transitional alias of :mod:`hylos.sim.mujoco` (the MuJoCo engine's package); import from there.

Kept while parallel work still imports the old module; it will be removed.
"""

from hylos.sim.mujoco import *  # noqa: F403
from hylos.sim.mujoco import __all__  # noqa: F401
