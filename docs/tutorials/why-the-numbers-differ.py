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
# # Why the report's numbers differ
#
# planarm follows the report's method everywhere, and its numbers still differ from
# the printed ones. Three causes explain most of it: the gains come from the wrong
# inertia maxima, the PD has no gravity term under g = 9.81, and the circle starts
# off the reference's motion. Each is computed below; the report's printed values come
# from `planarm.report.printed`, quoted only for comparison
# ([report errata](../report-errata.md) has every item).

# %%
import numpy as np
import matplotlib.pyplot as plt
import planarm
from planarm.report import printed

arm = planarm.PlanarArm.seed()

# %% [markdown]
# ## 1. The inertia maxima
#
# `M33 = I3 + m3 r3^2` does not depend on `q`, so its maximum is itself. A search
# of the whole workspace gives the maxima of all three diagonal entries:

# %%
mx = planarm.design.max_inertia(arm)
print("planarm M_ii,max:", np.round(mx.m_max, 4), "at", mx.samples, "configurations")
print("report  M_ii,max:", printed.M_MAX)
q2 = np.linspace(-np.pi, np.pi, 181)
Q = np.column_stack([np.zeros_like(q2), q2, np.zeros_like(q2)])
diag = np.diagonal(planarm.mass_matrix(arm, Q), axis1=1, axis2=2)
fig, ax = plt.subplots(figsize=(6, 3), layout="constrained")
for i in range(3):
    ax.plot(np.rad2deg(q2), diag[:, i], label=f"M{i + 1}{i + 1}(q2, q3 = 0)")
    ax.axhline(printed.M_MAX[i], color=f"C{i}", ls=":", lw=1)
ax.set_xlabel("q2 [deg]"); ax.set_ylabel("kg m²"); ax.legend(fontsize="small")
ax.set_title("diagonal of M (dotted: the report's maxima)")
plt.show()

# %% [markdown]
# The printed M11 and M22 maxima lie below values the entries actually take, and
# the printed M33 is a value it never takes. The gains follow:

# %%
ours = planarm.design.max_inertia_gains(arm)
print("kp planarm:", np.round(ours.kp, 3), " report:", printed.KP)
print("kd planarm:", np.round(ours.kd, 3), " report:", printed.KD)

# %% [markdown]
# ## 2. PD without gravity compensation
#
# At a set point `q_d` a PD law settles where `Kp (q_d - q) = G(q)`, not at `q_d`.
# The steady-state error solves that equation; the simulation ends there.

# %%
from scipy.optimize import fsolve

setpoint = planarm.experiments.get("setpoint")
q_d = np.array(setpoint.reference.q_d)
q_ss = fsolve(lambda q: ours.kp * (q_d - q) - planarm.gravity_vector(arm, q), q_d)
pd = setpoint.replace(t_final=10.0).run("pd", method="rk4", control_dt=1e-3)
pdg = setpoint.replace(t_final=10.0).run("pdg", method="rk4", control_dt=1e-3)
print("predicted steady-state error [rad]:", np.round(q_d - q_ss, 4))
print("PD after 10 s              [rad]:", np.round(pd.q_ref[-1] - pd.q[-1], 4))
print("PD + G(q) after 10 s       [rad]:", np.round(pdg.q_ref[-1] - pdg.q[-1], 6))
# the same PD on an arm without gravity reaches the set point
flat = arm.replace(gravity=0.0)
pd0 = setpoint.replace(t_final=10.0).run("pd", flat, method="rk4", control_dt=1e-3)
print("PD with g = 0 after 10 s   [rad]:", np.round(pd0.q_ref[-1] - pd0.q[-1], 6))
pd.plot()

# %% [markdown]
# ## 3. The circle starts at rest while the reference moves
#
# The report's circle starts on the path with `qd = 0`, but the reference already
# moves at `r omega = 0.25 m/s`: every controller has an initial transient, and it
# dominates the RMS. Starting with the reference's own velocity removes most of it.

# %%
circle = planarm.experiments.get("circle")
at_rest = circle.run("ctc", method="rk4", control_dt=1e-3)
moving = circle.replace(qd0=tuple(at_rest.qd_ref[0])).run("ctc", method="rk4",
                                                             control_dt=1e-3)
print(f"report's CTC circle RMS:             {printed.TABLE11['ctc']} m")
print(f"planarm, from rest (the report's):   {at_rest.metrics().rms_task:.4g} m")
print(f"planarm, with the reference's speed: {moving.metrics().rms_task:.4g} m")
fig, ax = plt.subplots(figsize=(6, 3), layout="constrained")
for res, label in ((at_rest, "from rest"), (moving, "moving with the reference")):
    err = np.linalg.norm(res.x[:, :2] - res.x_ref[:, :2], axis=1)
    ax.semilogy(res.t, np.maximum(err, 1e-12), label=label)
ax.set_xlabel("time [s]"); ax.set_ylabel("task error [m]"); ax.legend()
plt.show()

# %% [markdown]
# ## The tables, side by side
#
# Table 9 (set point, joint RMS) and Table 11 (circle, task RMS) with planarm's
# numbers computed here, on the report's protocol.

# %%
rows = []
for c in ("pd", "ctc", "impedance", "smc"):
    sp = setpoint.run(c, method="rk4", control_dt=1e-3).metrics().rms_joint
    ci = circle.run(c, method="rk4", control_dt=1e-3).metrics().rms_task
    rows.append((c, printed.TABLE9[c], np.round(sp, 4), printed.TABLE11[c], round(ci, 5)))
print(f"{'':10} {'report Table 9':>24} {'planarm':>26} {'report T11':>11} {'planarm':>9}")
for c, r9, p9, r11, p11 in rows:
    print(f"{c:10} {str(r9):>24} {str(p9):>26} {r11:>11} {p11:>9}")
