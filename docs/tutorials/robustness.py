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
# # A robustness study, and how to read its distributions
#
# The report tunes its controllers on the exact arm. A real arm carries an unknown
# payload and its link masses are known to perhaps 20 %. Here the controllers are
# designed on the nominal arm and simulated on many perturbed plants; the result is
# a distribution per controller, not one number. (Kept small so that it runs in
# seconds: 40 plants per controller, 5 s of the circle.)

# %%
import numpy as np
import matplotlib.pyplot as plt
import planarm
from planarm.controllers import make
from planarm.uncertainty import Variation

arm = planarm.PlanarArm.seed()
circle = planarm.experiments.get("circle").replace(t_final=5.0)
rng = np.random.default_rng(1)
B = 40
variations = [Variation(payload=rng.uniform(0.0, 2.0),
                        mass_scale=rng.uniform(0.8, 1.2, 3), seed=b) for b in range(B)]
variations[0]

# %% [markdown]
# `simulate_batch` runs all of them in one compiled call, in parallel over the cores.
# Its result shows quantiles of each metric over the scenarios.

# %%
controllers = {"ctc": make("ctc", arm),                     # the report's gains
               "ctc wn=5": make("ctc", arm, kp=25.0, kd=10.0),   # wn = 5 rad/s on every joint
               "smc": make("smc", arm), "pdg": make("pdg", arm)}
batches = {c: planarm.simulate_batch(arm, ctrl, circle.reference, circle.t_final,
                                     variations=variations, qd0=circle.qd0)
           for c, ctrl in controllers.items()}
batches["smc"]

# %% [markdown]
# ## Reading the distributions
#
# A box per controller: the median line, the box the middle half, whiskers to
# 1.5 box lengths, points beyond. Log scale: the controllers differ by orders of
# magnitude.

# %%
fig, axs = plt.subplots(1, 2, figsize=(10, 3.4), layout="constrained")
names = list(batches)
axs[0].boxplot([batches[c].metrics["rms_task"] for c in names])
axs[0].set_yscale("log")
axs[0].set_ylabel("task RMS [m]")
axs[1].boxplot([batches[c].metrics["peak_torque"][:, 0] for c in names])
axs[1].set_ylabel("peak |tau1| [N m]")
for ax in axs:
    ax.set_xticks(range(1, len(names) + 1), names)
    ax.grid(alpha=0.3)
plt.show()

# %% [markdown]
# Where in the parameter space does a controller lose accuracy? Scatter the metric
# against the payload. The report's computed-torque gains reuse the PD gains (N m/rad)
# as acceleration gains (1/s^2): joint 3 gets kp = 5.3 1/s^2, a natural frequency of
# 2.3 rad/s, and the unknown payload's weight pulls it far off the path. The same law
# with wn = 5 rad/s on every joint (kp = 25, kd = 10) shows what the design, not the
# law, costs.

# %%
payload = np.array([v.payload for v in variations])
fig, ax = plt.subplots(figsize=(6, 3.4), layout="constrained")
for c in names:
    ax.semilogy(payload, batches[c].metrics["rms_task"], "o", ms=4, label=c)
ax.set_xlabel("payload [kg]"); ax.set_ylabel("task RMS [m]"); ax.legend()
ax.grid(alpha=0.3)
plt.show()

# %% [markdown]
# The tail matters more than the median for a lab: the 95 % quantile says what the
# worst plant in twenty does.

# %%
for c in names:
    r = batches[c].metrics["rms_task"]
    print(f"{c:>4}: median {np.median(r):.3g} m, 95 % {np.quantile(r, 0.95):.3g} m, "
          f"diverged {np.count_nonzero(batches[c].status)} of {len(batches[c])}")

# %% [markdown]
# ## The same as a sweep file
#
# A TOML sweep (`examples/robustness.toml`) samples the parameters, runs the
# scenarios in batches into a resumable SQLite database and summarises it. In a
# notebook `progress=True` shows a widget progress bar.

# %%
import pathlib
import tempfile
import planarm.sweep as sw

toml = pathlib.Path(planarm.__file__).parents[2] / "examples" / "robustness.toml"
db = pathlib.Path(tempfile.mkdtemp()) / "robustness.sqlite"
s = sw.load_sweep(toml, samples=4, overrides={"t_final": 1.0})
sw.run_sweep(s, db, progress=True)
summary = sw.summarize(db)
print(summary.text())

# %%
summary.plot()
