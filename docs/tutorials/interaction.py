# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---
# %% [markdown]
# # Interaction: a wall, an adaptive law, a singularity
#
# Three things the report leaves out: pressing into a stiff wall, adapting to an
# unknown payload, and operational-space control through the stretched-arm
# singularity ([Beyond the report](../interaction.md)).

# %%
import warnings
import numpy as np
import matplotlib.pyplot as plt
import planarm
from planarm.uncertainty import Variation

arm = planarm.PlanarArm.seed()

# %% [markdown]
# ## Pressing into a wall
#
# The `press` experiment commands the end effector 5 cm into a wall at x = 1.8 m
# (1e6 N/m). Cartesian impedance presses with `F = Kx (x_d - x)`; computed torque, a
# position controller, slides along the frictionless wall and ends at almost no force.

# %%
press = planarm.experiments.get("press")
press

# %%
cart = press.run("cartesian", method="rk4", control_dt=1e-3)
ctc = press.run("ctc", method="rk4", control_dt=1e-3)
for name, res in (("cartesian", cart), ("ctc", ctc)):
    print(f"{name:>9}: final contact force {np.hypot(*res.force[-1]):.1f} N")
print("Kx * 5 cm =", 2000.0 * 0.05, "N")
cart.plot()

# %% [markdown]
# ## Adaptive computed torque under an unknown payload
#
# A 1 kg payload the controllers do not know. Computed torque keeps an error; the
# Slotine-Li adaptive law learns the parameters and drives it toward zero.

# %%
circle = planarm.experiments.get("circle").replace(t_final=10.0)
v = Variation(payload=1.0)
runs = {c: circle.run(c, arm, variation=v, method="rk4", control_dt=1e-3)
        for c in ("ctc", "adaptive")}
fig, ax = plt.subplots(figsize=(6, 3), layout="constrained")
for c, res in runs.items():
    err = np.linalg.norm(res.x[:, :2] - res.x_ref[:, :2], axis=1)
    ax.semilogy(res.t, np.maximum(err, 1e-9), label=c)
ax.set_xlabel("time [s]"); ax.set_ylabel("task error [m]"); ax.legend()
plt.show()
for c, res in runs.items():
    print(f"{c:>8}: final task error {res.metrics().final_task:.3g} m")

# %% [markdown]
# The estimates (`Result.theta`, the regressor's parameters) move from the nominal
# arm's toward the plant's:

# %%
from planarm.regressor import parameters

ada = runs["adaptive"]
print("nominal :", np.round(parameters(arm), 3))
print("estimate:", np.round(ada.theta[-1], 3))
print("plant   :", np.round(parameters(v.plant(arm)), 3))

# %% [markdown]
# ## Operational-space control through a singularity
#
# The `stretch` experiment drives the end effector in a straight line to full reach,
# where the Jacobian loses rank. Near it the task inertia is damped, and `simulate`
# says when and how close it came with a `SingularityWarning`.

# %%
stretch = planarm.experiments.get("stretch")
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    osc = stretch.run("osc", method="rk4", control_dt=1e-3)
for w in caught:
    print(type(w.message).__name__, ":", w.message)
print(f"task RMS {osc.metrics().rms_task:.3g} m, peak torque "
      f"{np.round(osc.metrics().peak_torque, 1)} N m")
osc.plot()

# %%
w = planarm.manipulability(arm, osc.q)
fig, ax = plt.subplots(figsize=(6, 2.8), layout="constrained")
ax.plot(osc.t, w)
ax.set_xlabel("time [s]"); ax.set_ylabel("manipulability"); ax.grid(alpha=0.3)
plt.show()
