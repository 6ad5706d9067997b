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
# # Analyze a slope
#
# How stable is Hylos on a 20° slope, and how much traction does it need? This tutorial
# places the rigid nominal posture on a planar slope (Fig. 7 of the paper), reads the
# criteria of Section 3.1 — the tip-over angles θ_i and the margin m_s (Eq. 10), the traction
# ratios ρ_i (Eq. 11) and the objective Φ (Eq. 12) — and then finds, for every heading, the
# slope at which the posture stops being stable or controllable, which is what the slope map
# of Fig. 8 draws. Angles are in radians in the Python API.

# %%
# %matplotlib inline
import math

import matplotlib.pyplot as plt
import numpy as np

import hylos

vehicle = hylos.HylosClosedForm()
vehicle

# %% [markdown]
# `nominal_on_slope` puts the nominal posture (α = 0, β = −90° on every leg) with all four
# wheels on a slope η_s = 20°, heading θ_s = 90° (left side uphill).

# %%
q, pose, terrain = hylos.nominal_on_slope(vehicle, math.radians(20), math.radians(90))
result = hylos.analyze(vehicle, q, pose, terrain)
ev = result.evaluation
for leg, f, rho in zip(vehicle.leg_names, ev.forces, ev.rho, strict=True):
    print(f"{leg}: f_n = {f[2]:6.2f} N, |f_tl| = {math.hypot(f[0], f[1]):5.2f} N, rho = {rho:.3f}")
print(f"m_s = {math.degrees(ev.margin):.2f} deg, rho_max = {ev.rho.max():.3f}, Phi = {ev.phi:.2f}")
print("stable:", result.stable, " controllable (rho_max < f_s = 0.8):", result.controllable)

# %% [markdown]
# The downhill wheels (FR, RR) carry about three times the load of the uphill ones, and the
# right tip-over axis has 15° left: the flat-ground angle atan(l_y / h) minus the slope.
#
# ## Margin against slope, in one batched call
#
# `hylos.evaluate` takes a leading batch axis: here every slope from 0 to 40° at heading 90°.

# %%
slopes = np.radians(np.arange(0.0, 40.1, 1.0))
margins, rho_max = [], []
for slope in slopes:  # each slope is its own terrain; nominal_on_slope places the vehicle
    q_s, pose_s, terrain_s = hylos.nominal_on_slope(vehicle, float(slope), math.radians(90))
    e = hylos.evaluate(vehicle, q_s, pose_s.position, pose_s.rotation, terrain_s)
    margins.append(float(e.margin))
    rho_max.append(float(np.max(e.rho)))
margins, rho_max = np.array(margins), np.array(rho_max)

fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
ax[0].plot(np.degrees(slopes), np.degrees(margins))
ax[0].axhline(0, color="k", lw=0.8)
ax[0].set(xlabel="slope η_s [deg]", ylabel="m_s [deg]", title="stability margin (Eq. 10)")
ax[1].plot(np.degrees(slopes), rho_max)
ax[1].axhline(vehicle.friction, color="r", ls="--", label="f_s")
ax[1].set(xlabel="slope η_s [deg]", ylabel="ρ_max", title="traction ratio (Eq. 11)")
ax[1].legend()
fig.tight_layout()

# %% [markdown]
# The margin falls one degree per degree of slope and reaches zero near 35°, while the
# traction ratio crosses f_s = 0.8 near 20°: across the slope the rigid posture loses
# controllability long before it tips over.
#
# ## The limits of Fig. 8
#
# `hylos.slope_map` does this for every heading and for the sub-optimal posture of Eq. (28)
# (here on a coarse grid, 5° by 30°, to keep the tutorial fast).

# %%
limits = hylos.slope_map(
    vehicle,
    postures=("nominal", "suboptimal"),
    resolution=math.radians(5),
    heading_resolution=math.radians(30),
)
for i, posture in enumerate(limits.postures):
    for criterion in ("stability", "controllability"):
        worst = np.degrees(limits.limits[criterion][i].min())
        reached = limits.bounded[criterion][i].all()  # False: nothing failed up to 60 deg
        print(f"{posture:>10} {criterion:<15} worst heading: {'' if reached else '>= '}{worst:.1f} deg")

# %% [markdown]
# The sub-optimal posture levels the body and spreads the wheels (Eq. 28): its controllability
# limit is the same at every heading, atan(f_s) = 38.7°. The command
# `hylos slope-map --out out/slope-map` computes the full map and draws Fig. 8.
