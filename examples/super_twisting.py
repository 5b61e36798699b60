"""A user's own compiled control law: super-twisting sliding mode (Levant 1993).

With ``e = q - q_r`` and the sliding variable ``s = e' + lam e``, the law is
computed torque with the super-twisting algorithm as its auxiliary input:

    v   = -k1 sqrt(|s|) sign(s) + u,      u' = -k2 sign(s)
    tau = M(q) (qdd_r - lam e' + v) + C(q, qd) qd + G(q)

With an exact model ``s' = v``: ``s`` and ``s'`` reach zero in finite time without
the chattering of a discontinuous torque (``u`` is continuous). ``u`` is the law's
own state: it lives in ``z[:n]`` and the law writes its derivative into ``zd[:n]``.

Use it like a built-in law (docs/custom-controllers.md):

    import planarm, super_twisting
    law = super_twisting.SuperTwisting(lam=10, k1=8, k2=20)
    res = planarm.experiments.get("circle").run(law, method="rk4", control_dt=1e-3)

or in a sweep file: ``law = "super_twisting:SuperTwisting"`` (with this folder on
``PYTHONPATH``).
"""

import numba
import numpy as np

from planarm.controllers import Controller, Gain, LawSpec, Rule

SPEC = LawSpec(
    "super-twisting", "super-twisting sliding-mode",
    "tau = M (qdd_r - lam e' - k1 |s|^1/2 sign s + u) + C qd + G, u' = -k2 sign s",
    gains=(Gain("lam", "1/s", "sliding-surface slope", strict=True,
                default=Rule("2 zeta wn", lambda d: 2.0 * d.zeta * d.wn)),
           Gain("k1", "rad^1/2/s^3/2", "square-root gain", default=8.0),
           Gain("k2", "rad/s^3", "integral (twisting) gain", default=20.0)),
    design=True)
LAM, K1, K2 = SPEC.row("lam"), SPEC.row("k1"), SPEC.row("k2")


@numba.njit(cache=True)
def super_twisting_law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    n = q.shape[0]
    a = np.empty(n)
    for i in range(n):
        ed = qd[i] - qdr[i]
        s = ed + G[LAM, i] * (q[i] - qr[i])
        sg = np.sign(s)
        a[i] = qddr[i] - G[LAM, i] * ed - G[K1, i] * np.sqrt(abs(s)) * sg + z[i]
        zd[i] = -G[K2, i] * sg
    model.rnea(model.P, model.g, cs, qd, a, tau, w)   # tau = M a + C qd + G


class SuperTwisting(Controller):
    """Super-twisting sliding mode (formulas in the module docstring)."""

    spec = SPEC
    law = staticmethod(super_twisting_law)
