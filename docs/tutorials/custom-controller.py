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
# # Writing your own controller
#
# A control law of your own runs inside planarm's compiled loop, at the built-in
# laws' speed, in batches and sweeps ([the full guide](../custom-controllers.md)).
# Three pieces: a **spec** (name, formula, gains), the **law** (a `numba.njit`
# function that writes `tau`) and the **class** naming both. The example is a PD
# with a gravity term and a torque feed-forward of the reference acceleration,
# `tau = Kp e + Kd e' + G(q) + m_ff qdd_r`.

# %%
import numba
import numpy as np
import planarm
from planarm.controllers import Controller, Gain, LawSpec

SPEC = LawSpec(
    "pd-ff", "PD + gravity + feed-forward",
    "tau = kp e + kd e' + G(q) + mff qdd_r",
    gains=(Gain("kp", "N m/rad", "stiffness", default=200.0),
           Gain("kd", "N m s/rad", "damping", default=40.0),
           Gain("mff", "kg m^2", "feed-forward inertia", default=0.0)))
KP, KD, MFF = SPEC.row("kp"), SPEC.row("kd"), SPEC.row("mff")


@numba.njit
def pd_ff_law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    model.gravity(model.P, model.g, cs, tau, w)          # tau = G(q)
    for i in range(q.shape[0]):
        tau[i] += (G[KP, i] * (qr[i] - q[i]) + G[KD, i] * (qdr[i] - qd[i])
                   + G[MFF, i] * qddr[i])


class PDFeedForward(Controller):
    spec = SPEC
    law = staticmethod(pd_ff_law)


ctrl = PDFeedForward(kp=[400.0, 200.0, 50.0], kd=[80.0, 40.0, 10.0], mff=[3.0, 1.0, 0.2])
ctrl

# %% [markdown]
# It is a compiled law (`ctrl.compiled`), so `simulate` runs it in the compiled loop.
# Its torque at one state is the same compiled code:

# %%
arm = planarm.PlanarArm.seed()
q = np.array([0.3, 0.2, -0.1])
print("compiled:", ctrl.compiled)
print("tau at rest on the reference == G(q):",
      np.allclose(ctrl.torque(arm, 0.0, q, np.zeros(3), q, np.zeros(3), np.zeros(3)),
                  planarm.gravity_vector(arm, q)))

# %%
circle = planarm.experiments.get("circle").replace(t_final=10.0)
res = circle.run(ctrl, method="rk4", control_dt=1e-3)
res

# %% [markdown]
# ## Compare with the built-ins
#
# The same circle under the built-in PD + gravity (`pdg`) with the same stiffness and
# damping: the feed-forward term is what differs.

# %%
pdg = circle.run("pdg", gains={"kp": [400.0, 200.0, 50.0], "kd": [80.0, 40.0, 10.0]},
                 method="rk4", control_dt=1e-3)
print(f"pd-ff task RMS {res.metrics().rms_task:.4g} m, pdg {pdg.metrics().rms_task:.4g} m")
res.plot()

# %% [markdown]
# ## In a batch
#
# A compiled law runs in `simulate_batch` like the built-ins: here, how the
# feed-forward gain changes the error.

# %%
import matplotlib.pyplot as plt

mffs = np.linspace(0.0, 6.0, 13)
batch = planarm.simulate_batch(
    arm, [PDFeedForward(kp=[400.0, 200.0, 50.0], kd=[80.0, 40.0, 10.0],
                        mff=[m, m / 3, m / 15]) for m in mffs],
    circle.reference, circle.t_final, qd0=circle.qd0)
fig, ax = plt.subplots(figsize=(5, 3), layout="constrained")
ax.plot(mffs, batch.metrics["rms_task"], "o-")
ax.set_xlabel("feed-forward inertia of joint 1 [kg m²]"); ax.set_ylabel("task RMS [m]")
ax.grid(alpha=0.3)
plt.show()

# %% [markdown]
# ## A law in Python
#
# What numba cannot compile can be written as `compute()`: it runs on a slower Python
# path, with the same result semantics.

# %%
class PythonPD(Controller):
    name = "python-pd"

    def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
        return 200.0 * (q_ref - q) + 40.0 * (qd_ref - qd) + planarm.gravity_vector(arm, q)


slow = planarm.experiments.get("setpoint").replace(t_final=2.0).run(
    PythonPD(), method="rk4", control_dt=1e-3)
print(slow.metrics())
