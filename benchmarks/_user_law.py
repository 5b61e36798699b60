"""A user's own compiled law for bench_closed_loop.py: PD plus a model feedforward,

    tau = kp e + kd e' + M(q) qdd_r + C(q, qd) qd + G(q),

written the way docs/custom-controllers.md shows (a spec, a numba law, a class), and
the same law on the Python path (``compute``), for the comparison.
"""

import numba
import numpy as np

import planarm
from planarm.controllers import Controller, Gain, LawSpec

SPEC = LawSpec("pd-ff", "PD + feedforward", "tau = kp e + kd e' + M qdd_r + C qd + G",
               gains=(Gain("kp", "N m/rad", "stiffness"), Gain("kd", "N m s/rad", "damping")))
KP, KD = SPEC.row("kp"), SPEC.row("kd")


@numba.njit(cache=True)
def pd_feedforward(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    n = q.shape[0]
    model.rnea(model.P, model.g, cs, qd, qddr, tau, w)   # M qdd_r + C qd + G
    for i in range(n):
        tau[i] += G[KP, i] * (qr[i] - q[i]) + G[KD, i] * (qdr[i] - qd[i])


class PDFeedforward(Controller):
    spec = SPEC
    law = staticmethod(pd_feedforward)


class PythonPDFeedforward(Controller):
    """The same law in Python (``compute``): planarm's slow path."""

    name = "pd-ff-python"

    def __init__(self, arm, kp, kd):
        super().__init__()
        self.arm, self.kp, self.kd = arm, np.asarray(kp), np.asarray(kd)

    def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
        return (planarm.inverse_dynamics(self.arm, q, qd, qdd_ref)
                + self.kp * (q_ref - q) + self.kd * (qd_ref - qd))
