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
# # Linear control: linearise, design an LQR, run it on the arm
#
# The Control System Toolbox workflow on planarm's arm: linearise at the report's set
# point, hand the model to python-control, design an LQR, and run it (and the
# time-varying LQR on the circle) in the compiled loop against PD and computed torque
# ([Linear control](../linear-control.md)).

# %%
import numpy as np
import matplotlib.pyplot as plt
import control
import planarm

arm = planarm.PlanarArm.seed()
sp = planarm.experiments.get("setpoint")
q_r = sp.reference.q_d          # the report's set point [rad]
q_r

# %% [markdown]
# ## Linearisation and python-control
#
# `planarm.linearize` gives `A, B` of `x = (q, qd)` from the analytic derivatives of
# the dynamics; `planarm.to_control` the same model as a `control.StateSpace` at the
# equilibrium `tau = G(q_r)`. The open-loop poles: the arm standing at the set point
# falls over without control.

# %%
A, B = planarm.linearize(arm, q_r, np.zeros(3), planarm.gravity_vector(arm, q_r))
sys = planarm.to_control(arm, q_r)
print("poles:", np.round(np.sort_complex(sys.poles()), 3))
print("same A:", np.allclose(sys.A, A))

# %% [markdown]
# The `lqr` law's default weights make the LQR of a decoupled double integrator the
# PD design of the other laws; `control.lqr` and planarm's own design agree.

# %%
c = planarm.controllers.make("lqr", arm)
Q, R = c.weights(3)
K, S, E = control.lqr(sys, Q, R)
mine = planarm.linear.lqr(A, B, Q, R)
print("K equal:", np.allclose(K, mine.K, rtol=1e-8))
print("closed-loop poles:", np.round(np.sort_complex(E), 2))

# %% [markdown]
# ## The set point: PD, computed torque, LQR
#
# Digital control at 1 kHz. The LQR removes PD's gravity offset, and settles with far
# less peak torque than computed torque, which multiplies the initial error by `M(q)`
# times its gains.

# %%
runs = {name: sp.run(name, arm, method="rk4", control_dt=1e-3)
        for name in ("pd", "ctc", "lqr")}
fig, axs = plt.subplots(1, 2, figsize=(9, 3), layout="constrained")
for name, res in runs.items():
    axs[0].plot(res.t, res.q[:, 0], label=name)
    axs[1].plot(res.t, np.abs(res.tau[:, 0]), label=name)
axs[0].axhline(q_r[0], color="k", ls=":", lw=1)
axs[0].set_xlabel("time [s]"); axs[0].set_ylabel("q1 [rad]"); axs[0].legend()
axs[1].set_xlabel("time [s]"); axs[1].set_ylabel("|tau1| [N m]"); axs[1].set_yscale("log")
plt.show()
for name, res in runs.items():
    m = res.metrics()
    print(f"{name:>4}: final error {np.round(m.final_joint, 4)} rad, "
          f"peak torque {np.round(m.peak_torque, 1)} N m")

# %% [markdown]
# ## The circle: time-varying LQR
#
# `tvlqr` integrates the Riccati differential equation backwards along the
# linearisation of the reference; here the first 6 s of the report's circle.

# %%
circle = planarm.experiments.get("circle").replace(t_final=6.0)
track = {name: circle.run(name, arm, method="rk4", control_dt=1e-3)
         for name in ("pd", "ctc", "tvlqr")}
fig, ax = plt.subplots(figsize=(6, 3), layout="constrained")
for name, res in track.items():
    e = np.linalg.norm(res.x[:, :2] - res.x_ref[:, :2], axis=1)
    ax.semilogy(res.t, np.maximum(e, 1e-7), label=f"{name} ({res.metrics().rms_task:.3g} m)")
ax.set_xlabel("time [s]"); ax.set_ylabel("task error [m]"); ax.legend()
plt.show()

# %% [markdown]
# ## Region of attraction, with torque limits
#
# 81 starts around the set point (joints 1 and 2 offset by up to ±π), in one
# `simulate_batch` call per law, with actuator limits of 100, 50, 20 N m. A start
# counts as converged when every joint ends within 1e-3 rad of the set point.

# %%
d = np.linspace(-np.pi, np.pi, 9)
D1, D2 = np.meshgrid(d, d)
q0 = q_r + np.column_stack([D1.ravel(), D2.ravel(), np.zeros(D1.size)])
fig, axs = plt.subplots(1, 3, figsize=(9, 3), layout="constrained", sharey=True)
for ax, name in zip(axs, ("pdg", "ctc", "lqr")):
    law = planarm.controllers.make(name, arm)
    br = planarm.simulate_batch(arm, [law] * len(q0), sp.reference, 6.0, q0=q0,
                                torque_limit=[100.0, 50.0, 20.0])
    ok = np.all(np.abs(br.metrics["final_joint"]) < 1e-3, axis=1) & (br.status == 0)
    ax.pcolormesh(d, d, ok.reshape(D1.shape), cmap="RdYlGn", vmin=0, vmax=1)
    ax.set_title(f"{name}: {100 * ok.mean():.0f} % converge")
    ax.set_xlabel("offset of q1 [rad]")
axs[0].set_ylabel("offset of q2 [rad]")
plt.show()
