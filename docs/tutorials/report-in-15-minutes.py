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
# # The report in 15 minutes
#
# The student report *Modeling and Control of a 3-DOF RRR Serial Manipulator* models a
# planar three-link arm, designs five controllers and runs three experiments. This
# notebook redoes its whole study with planarm: kinematics, dynamics, the five
# controllers and the three experiments, each in a cell or two.
#
# Open it with `jupyter lab docs/tutorials/report-in-15-minutes.py` (jupytext opens the
# `.py` file as a notebook).

# %%
import numpy as np
import planarm

arm = planarm.PlanarArm.seed()        # the report's arm (Table 2)
arm

# %% [markdown]
# ## Kinematics
#
# Forward kinematics gives the end-effector pose `(x, y, phi)`; the analytic inverse
# kinematics gives the angles back (elbow "down", the report's branch, `q2 >= 0`).

# %%
q = np.deg2rad([30.0, 45.0, -15.0])
x, y, phi = planarm.fk(arm, q)
q_back = planarm.ik(arm, x, y, phi, elbow="down")
print("pose:", np.round([x, y, phi], 4))
print("IK round trip error [rad]:", np.max(np.abs(q_back - q)))
print("Jacobian d(x, y, phi)/dq:\n", np.round(planarm.jacobian(arm, q), 4))

# %% [markdown]
# ## Dynamics
#
# `M(q) qdd + C(q, qd) qd + G(q) = tau`. The inertia matrix is symmetric positive
# definite, `C` comes from the Christoffel symbols and `G` is the gradient of the
# potential energy.

# %%
qd = np.array([1.0, -0.5, 0.2])
M = planarm.mass_matrix(arm, q)
print("M =\n", np.round(M, 4))
print("C qd =", np.round(planarm.coriolis_vector(arm, q, qd), 4))
print("G    =", np.round(planarm.gravity_vector(arm, q), 4))
print("inverse dynamics at rest == G:",
      np.allclose(planarm.inverse_dynamics(arm, q, np.zeros(3), np.zeros(3)),
                  planarm.gravity_vector(arm, q)))

# %% [markdown]
# The gains of the report's PD and computed-torque laws come from the maxima of the
# diagonal of `M` over the workspace (`kp = wn^2 M_ii,max`, `kd = 2 zeta wn M_ii,max`):

# %%
design = planarm.design.max_inertia_gains(arm, zeta=1.0, wn=5.0)
print("M_ii,max:", np.round(design.m_max, 4))
print("kp:", np.round(design.kp, 3), " kd:", np.round(design.kd, 3))

# %% [markdown]
# ## The three experiments and five controllers
#
# `planarm.experiments` holds the report's experiments (and three beyond it).

# %%
for name in ("setpoint", "hold", "circle"):
    print(planarm.experiments.get(name))

# %% [markdown]
# ### Set point (Table 3)
#
# The five controllers of the report, with its gains. A `Result` shows its metrics,
# a plot and a player of the arm's motion.

# %%
setpoint = planarm.experiments.get("setpoint")
runs = {c: setpoint.run(c, method="rk4", control_dt=1e-3)
        for c in ("pd", "ctc", "gravity", "impedance", "smc")}
runs["smc"]

# %%
import matplotlib.pyplot as plt

fig, axs = plt.subplots(1, 3, figsize=(12, 3.2), layout="constrained")
for c, res in runs.items():
    for i in range(3):
        axs[i].plot(res.t, res.q[:, i] - res.q_ref[:, i], label=c)
for i, ax in enumerate(axs):
    ax.set_title(f"joint {i + 1} error")
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3)
axs[0].set_ylabel("q - q_ref [rad]")
axs[0].legend(fontsize="small")
plt.show()

# %%
print(f"{'controller':>10}  RMS q1    RMS q2    RMS q3   [rad]")
for c, res in runs.items():
    r = res.metrics().rms_joint
    print(f"{c:>10}  {r[0]:.4f}    {r[1]:.4f}    {r[2]:.4f}")

# %% [markdown]
# Gravity compensation alone (`tau = G(q)`) holds any pose but does not move the arm
# toward the set point; the PD without gravity term stops short of it (tutorial 2 says
# why).
#
# ### Static holding (sections 4.1.3 and 4.2.1)

# %%
hold = planarm.experiments.get("hold")
for c in ("open", "gravity"):
    res = hold.run(c, method="rk4", control_dt=1e-3)
    print(f"{c:>8}: task-space RMS {res.metrics().rms_task:.4g} m")
res.plot()

# %% [markdown]
# ### Circle tracking (Table 4)

# %%
circle = planarm.experiments.get("circle")
res = circle.run("ctc", method="rk4", control_dt=1e-3)
res.plot()

# %% [markdown]
# `Result.animate()` gives a matplotlib animation, shown here as a player (save it with
# `.save("circle.gif")`).

# %%
res.animate(max_frames=40)
