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
# # Learning-based control: ILC, Gymnasium, a policy trained by cross-entropy
#
# Three learning tools on planarm's compiled loop, on the report's circle with a plant
# 20 % heavier than the controller's model and an unknown 1 kg payload
# ([Learning-based control](../learning-control.md)): iterative learning control,
# the Gymnasium environments, and a residual policy on computed torque trained with
# the cross-entropy method in the vectorised environment. Short runs here (5 s of the
# circle, a few iterations); the page has the full ones.

# %%
import numpy as np
import matplotlib.pyplot as plt
import gymnasium as gym
import planarm
import planarm.gym
from planarm.learning import ilc, ResidualPolicy, train_cem, evaluate_policy
from planarm.uncertainty import Variation

arm = planarm.PlanarArm.seed()                    # the controllers' model
heavy = Variation(mass_scale=1.2, payload=1.0)    # the plant
circle = planarm.experiments.get("circle").replace(t_final=5.0)

# %% [markdown]
# ## Iterative learning control
#
# PD plus a feedforward torque learned trial after trial from the previous trial's
# errors: the default update is the inverse model's torque error plus the
# norm-optimal correction on the model's linearised closed loop (the least-squares
# feedforward change, weighted against its size), with no Q-filter needed. The
# PD-type update through a zero-phase 20 Hz Q-filter, for comparison.

# %%
pd = planarm.controllers.make("pd", arm)
out = ilc(arm, pd, circle, 6, variation=heavy)
pd_type = ilc(arm, pd, circle, 6, variation=heavy, update="model", learning_gain=0.8,
              q_cutoff=20.0)
print("task RMS per trial [m], norm-optimal:", np.round(out.rms_task, 4))
print("task RMS per trial [m], PD-type:     ", np.round(pd_type.rms_task, 4))
fig = out.plot()
pd_type.plot(ax=fig.axes[0])

# %% [markdown]
# ## The Gymnasium environments
#
# `planarm/Track-v0` follows the circle; one step is one 1 ms control tick, the action
# the joint torques. Its observation is `[cos q, sin q, qd, q_r - q, qd_r - qd, p - p_r]`.

# %%
env = gym.make("planarm/Track-v0", variation=heavy, max_steps=1000)
obs, info = env.reset(seed=0)
print(env.observation_space.shape, env.action_space)
total = 0.0
for _ in range(1000):
    obs, r, terminated, truncated, info = env.step(np.zeros(3))   # no torque: it falls
    total += r
print(f"return without torque over 1 s: {total:.1f}, final distance "
      f"{info['distance']:.3f} m")

# %% [markdown]
# ## A residual policy on computed torque, trained by cross-entropy
#
# `ResidualPolicy` is computed torque on the controller's model plus a learned linear
# residual: a gravity-shaped term in the cosines and sines of the absolute angles,
# and an extra stiffness and damping per joint (24 parameters). `train_cem` evaluates
# a whole population in one `VectorTrack` (one compiled call per tick).

# %%
policy = ResidualPolicy(arm, steps=5000)
cem = train_cem(policy, iterations=8, population=16, steps=2000, seed=0, variation=heavy)
print("return of the mean per iteration:", np.round(cem.returns, 1))
cem.plot()

# %% [markdown]
# The learned policy on the whole 5 s, against computed torque (the policy with a zero
# residual), sliding mode and the adaptive law on the same plant:

# %%
learned = evaluate_policy(policy, cem.theta, variation=heavy)
fig, ax = plt.subplots(figsize=(6.5, 3), layout="constrained")
for name in ("ctc", "smc", "adaptive"):
    res = circle.run(name, arm, variation=heavy, method="rk4", control_dt=1e-3, dt_out=1e-3)
    e = np.linalg.norm(res.x[:, :2] - res.x_ref[:, :2], axis=1)
    ax.semilogy(res.t, np.maximum(e, 1e-6), label=f"{name} ({res.metrics().rms_task:.3g} m)")
ax.semilogy(learned["t"], np.maximum(learned["distance"], 1e-6), "k",
            label=f"CEM residual ({learned['rms_task']:.3g} m)")
ax.set_xlabel("time [s]"); ax.set_ylabel("task error [m]"); ax.legend(fontsize=8)
plt.show()
