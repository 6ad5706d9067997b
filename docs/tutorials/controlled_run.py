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
# # A controlled run and its plots
#
# The paper's first experiment (Figs. 13–14) drives Hylos over two slopes, 18° then 34°, once
# with a rigid posture and once with the posture controller of Sections 4.2–4.3 levelling the
# body. `hylos.simulate` runs the built-in scenario `paper-exp-slopes` on the kinematic
# (quasi-static) engine and returns its log; `engine="mujoco"` runs the same scenario in MuJoCo.

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np

import hylos

scenario = hylos.load_scenario("paper-exp-slopes")
scenario

# %%
rigid = hylos.simulate(scenario, controller="none")
controlled = hylos.simulate(scenario)  # the scenario's own controller: sub-optimal posture
controlled

# %% [markdown]
# A log is a set of channels (first axis: time); `hylos.sim.STANDARD_CHANNELS` lists their
# units and frames. `to_pandas()` flattens them into one column per entry, named as in the CSV
# files (`force_FL_n`, `q_RR_knee`, ...).

# %%
frame = controlled.to_pandas()
frame[["pitch", "roll", "margin", "force_FL_n", "force_RR_n"]].describe().round(3)

# %% [markdown]
# ## Attitude and stability margin
#
# Without control the body pitches with the ground; with control it stays level, up to the
# actuators' speed limits when the slope changes.

# %%
fig, ax = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
for log, label in ((rigid, "rigid posture"), (controlled, "sub-optimal posture control")):
    ax[0].plot(log.time, np.degrees(log["pitch"]), label=label)
    ax[1].plot(log.time, np.degrees(log["margin"]), label=label)
ax[0].plot(rigid.time, np.degrees(rigid["ground_pitch"]), "k:", lw=1, label="ground")
ax[0].set(ylabel="pitch [deg]")
ax[1].set(xlabel="time [s]", ylabel="m_s [deg] (Eq. 10)")
ax[0].legend(fontsize=8)
fig.tight_layout()

# %% [markdown]
# ## Wheel loads
#
# The quasi-static normal forces f_n of each wheel (Eq. 13), for the controlled run.

# %%
fig, ax = plt.subplots(figsize=(8, 3))
for i, leg in enumerate(controlled.meta["leg_names"]):
    ax.plot(controlled.time, controlled["force"][:, i, 2], label=leg)
ax.set(xlabel="time [s]", ylabel="f_n [N]")
ax.legend(ncol=4, fontsize=8)
fig.tight_layout()

# %%
for log, label in ((rigid, "rigid"), (controlled, "controlled")):
    print(f"{label:>10}: max |pitch| {np.degrees(np.abs(log['pitch']).max()):5.2f} deg, "
          f"m_s min {np.degrees(log['margin'].min()):5.2f} deg")

# %% [markdown]
# `hylos simulate paper-exp-slopes --figures --out out/slopes` writes the same log (CSV), a
# `summary.json` and these figures; `hylos.simulate` writes nothing (`log.save(folder)` does).
