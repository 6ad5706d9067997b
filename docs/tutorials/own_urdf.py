# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Bring your own URDF
#
# hylos reads any wheel-legged vehicle from a URDF or MJCF file and computes its kinematics
# with MuJoCo ([Vehicle files](../vehicle-files.md) says what a model must look like). This
# tutorial loads `examples/vehicles/rover6.urdf`, a six-wheeled rover with a hip and a knee per
# leg, and its sidecar `rover6.toml` (friction, joint roles), then judges its nominal posture
# on a side slope and compares it with the sub-optimal posture of Eq. (28).

# %%
# %matplotlib inline
import math
from pathlib import Path

import numpy as np

import hylos

# the repository's examples folder, from wherever this notebook runs
root = next(p for p in [Path.cwd(), *Path.cwd().parents] if (p / "examples" / "vehicles").is_dir())
urdf = root / "examples" / "vehicles" / "rover6.urdf"
rover = hylos.get_vehicle(str(urdf))
rover

# %% [markdown]
# The loader found the platform, the six legs and the role of each joint (posture joints that
# shape the stance, steering, wheels). `describe()` says the same as a dictionary:

# %%
rover.describe()

# %%
for leg, names in zip(rover.leg_names, rover.joint_names, strict=True):
    print(leg, ", ".join(f"{n} ({t})" for n, t in zip(names, rover.joint_roles[rover.leg_names.index(leg)], strict=True)))

# %% [markdown]
# ## The nominal posture on a 15° side slope

# %%
slope, heading = math.radians(15), math.radians(90)
q, pose, terrain = hylos.nominal_on_slope(rover, slope, heading)
result = hylos.analyze(rover, q, pose, terrain)
ev = result.evaluation
print(f"m_s = {math.degrees(ev.margin):.2f} deg, rho_max = {np.max(ev.rho):.3f} "
      f"(f_s = {rover.friction}), stable: {result.stable}, controllable: {result.controllable}")
for leg, f in zip(rover.leg_names, ev.forces, strict=True):
    print(f"{leg}: f_n = {f[2]:6.2f} N")

# %% [markdown]
# ## The sub-optimal posture (Eq. 28)
#
# `suboptimal_on_slope` levels the body with the inverse posture model (Newton on the model's
# Jacobians for a file vehicle) and evaluates it on the same slope.

# %%
from hylos.posture.slope_map import suboptimal_on_slope  # noqa: E402

solution, slope_plane = suboptimal_on_slope(rover, slope, heading)
levelled = hylos.analyze(rover, solution.q, solution.pose, slope_plane)
ev_s = levelled.evaluation
print(f"roll {math.degrees(solution.pose.roll):.2f} deg, inverse model: {solution.method}, "
      f"residual {float(solution.residual):.1e} m")
print(f"m_s = {math.degrees(ev_s.margin):.2f} deg (nominal {math.degrees(ev.margin):.2f}), "
      f"rho_max = {np.max(ev_s.rho):.3f} (nominal {np.max(ev.rho):.3f})")

# %% [markdown]
# Levelling the body moves the centre of mass uphill over the wheels: the margin grows and the
# loads even out. The joint values are in the unit of each joint (`rover.joint_units`: rad for
# hinges, m for slides):

# %%
{name: round(float(v), 4) for name, v in zip(rover.joint_names[0], solution.q[0], strict=True)}

# %% [markdown]
# The command line does the same: `hylos analyze --robot examples/vehicles/rover6.urdf
# --slope 15 --heading 90 --posture suboptimal`, and `hylos simulate` runs the rover in MuJoCo
# with `[vehicle] name = "rover6.urdf"` in a scenario file.
