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
# # Another arm, from a TOML or URDF file
#
# Everything in planarm takes the arm as its first argument, for any number of links.
# Here a four-link arm is written as a TOML file, read back, exported to URDF and read
# from the URDF, and then controlled.

# %%
import pathlib
import tempfile
import numpy as np
import planarm
from planarm.io import from_urdf, load_arm, save_arm, to_urdf

folder = pathlib.Path(tempfile.mkdtemp())
(folder / "four.toml").write_text('''
name = "four-link arm"
gravity = 9.81

[[links]]
length = 0.9
mass = 2.5

[[links]]
length = 0.7
mass = 1.5

[[links]]
length = 0.5
mass = 1.0

[[links]]
length = 0.3
mass = 0.4
com = 0.2          # a heavier tip: the centre of mass past mid-link
''')
arm = load_arm(folder / "four.toml")
arm

# %% [markdown]
# A bad file is an error naming the file and the field:

# %%
(folder / "bad.toml").write_text("[[links]]\nlength = 1.0\nmass = -1.0\n")
try:
    load_arm(folder / "bad.toml")
except planarm.ConfigError as exc:
    print("ConfigError:", exc)

# %% [markdown]
# ## URDF round trip
#
# `to_urdf` writes the arm as a URDF (revolute joints about z); `from_urdf` reads a
# planar chain back.

# %%
urdf = to_urdf(arm)
print(urdf[:400], "...")
again = from_urdf(urdf, gravity=arm.gravity)
print("same arm after the round trip:", again == arm)
save_arm(arm, folder / "copy.toml")
print("same arm after save/load:", load_arm(folder / "copy.toml") == arm)

# %% [markdown]
# ## Dynamics and control of the new arm
#
# Four links and a three-dimensional task `(x, y, phi)`: `ik_numeric` solves it by
# damped least squares; the controllers take the arm and design their gains for it.

# %%
M = planarm.mass_matrix(arm, np.zeros(4))
print("M(0) diagonal:", np.round(np.diag(M), 3))
design = planarm.design.max_inertia_gains(arm)
print("kp:", np.round(design.kp, 2))
q_goal = planarm.ik_numeric(arm, 1.2, 0.8, 0.5, q0=np.array([0.3, 0.4, 0.3, 0.2]))
print("IK goal:", np.round(q_goal, 3), "-> pose", np.round(planarm.fk(arm, q_goal), 4))

# %%
from planarm.reference import Setpoint

res = planarm.simulate(arm, planarm.controllers.make("ctc", arm), Setpoint(q_goal), 4.0,
                       q0=np.zeros(4), method="rk4", control_dt=1e-3)
res

# %%
res.plot()
