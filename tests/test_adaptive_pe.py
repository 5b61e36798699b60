"""Adaptive computed torque identifies the payload on a persistently exciting path.

Only the identifiable part of the parameters can converge (the regressor's first
column is zero, and some parameters enter only in combinations), so the test measures
the estimate's error through the regressor stacked along the path: the torque it
would predict, ``Y (theta_hat - theta)``.
"""

from __future__ import annotations

import numpy as np

import planarm
from planarm.regressor import parameters, regressor
from planarm.uncertainty import Variation


def test_estimates_converge_on_a_persistently_exciting_path():
    arm = planarm.PlanarArm.seed()
    t = np.arange(0.0, 40.0 + 1e-9, 0.01)
    w = np.array([[0.7, 1.3], [0.9, 1.7], [1.1, 2.3]])     # incommensurate: exciting
    q = np.column_stack([0.6 * np.sin(w[i, 0] * t) + 0.3 * np.sin(w[i, 1] * t)
                         + (0.3 if i == 1 else 0.0) for i in range(3)])
    ref = planarm.reference.JointTrajectory(t, q)
    v = Variation(payload=1.0)
    plant = v.plant(arm)
    c = planarm.controllers.make("adaptive", arm, gamma=[5.0, 5.0, 5.0])
    res = planarm.simulate(arm, c, ref, 40.0, variation=v)
    Q, QD, QDD = ref.evaluate(arm, t[::10])
    Y = regressor(arm, Q, QD, QD, QDD).reshape(-1, 9)
    theta = parameters(plant)
    err = [np.linalg.norm(Y @ (res.theta[k] - theta)) for k in (0, len(t) // 2, len(t) - 1)]
    assert err[0] > 0.1 * np.linalg.norm(Y @ theta)      # the payload is a real model error
    assert err[2] < 0.05 * err[0]                        # identified to a few per cent
    assert err[2] < err[1]                               # and still improving
    # and it tracks: the joint error ends far below its start
    e = np.abs(res.q - res.q_ref)
    assert e[-500:].max() < 0.05 * max(e[:200].max(), 1e-3)
