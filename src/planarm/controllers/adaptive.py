r"""Adaptive computed torque (Slotine and Li 1987): the report's "future work".

The dynamics are linear in the inertial parameters ``theta`` (per link: mass,
first moment ``m r``, inertia about the joint ``I + m r^2``; see
:mod:`planarm.regressor`), ``M(q) a + C(q, qd) v + G(q) = Y(q, qd, v, a) theta``.
With ``e = q - q_r``:

.. math:: \dot q_s = \dot q_r - \Lambda e,\quad \ddot q_s = \ddot q_r - \Lambda \dot e,
          \quad s = \dot e + \Lambda e,

.. math:: \tau = Y(q, \dot q, \dot q_s, \ddot q_s)\,\hat\theta - K_D s,\qquad
          \dot{\hat\theta} = -\Gamma\, Y^T s.

``V = s^T M s / 2 + (theta_hat - theta)^T Gamma^-1 (theta_hat - theta) / 2`` is
non-increasing, ``V' = -s^T K_D s``, so ``s`` and ``e`` go to zero; the estimates
converge to the true parameters on a persistently exciting trajectory.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._kernels import planar as k
from .._kernels import regressor as kr
from ..errors import ConfigError
from .base import Controller, LawArray, law_kernel
from ..model import PlanarArm
from .spec import Gain, LawSpec, Rule

__all__ = ["AdaptiveComputedTorque"]

ADAPTIVE_SPEC = LawSpec(
    "adaptive", "adaptive computed-torque",
    "tau = Y(q, qd, qd_s, qdd_s) theta_hat - Kd s, theta_hat' = -Gamma Y^T s (Slotine-Li)",
    (Gain("lam", "1/s", "sliding-surface slope Lambda", strict=True,
          default=Rule("2 zeta wn", lambda d: 2.0 * d.zeta * d.wn)),
     Gain("kd", "N m s/rad", "damping K_D", strict=True,
          default=Rule("2 zeta wn M_ii,max", lambda d: 2.0 * d.zeta * d.wn * d.m_max)),
     Gain("gamma", "", "adaptation gains Gamma per link and parameter (mass, m r, "
          "I + m r^2)", kind="link", default=1.0)),
    design=True)
_LAM, _KD, _GAMMA = (ADAPTIVE_SPEC.row(g) for g in ("lam", "kd", "gamma"))


@law_kernel
def adaptive_law(G: LawArray, model: Any, t: float, q: LawArray, qd: LawArray,
                 cs: LawArray, qr: LawArray, qdr: LawArray, qddr: LawArray, z: LawArray,
                 tlim: LawArray, tau: LawArray, zd: LawArray, w: LawArray) -> None:
    # with e = q - q_r: qd_s = qd_r - lam e, qdd_s = qdd_r - lam e', s = e' + lam e,
    # tau = Y(q, qd, qd_s, qdd_s) theta_hat - kd s,  theta_hat' = -Gamma Y^T s;
    # theta_hat = z[n:4n], its rate zd[n:4n]
    n = q.shape[0]
    T = w[k.MROW + n:, :]
    qs = T[0, :n]
    qss = T[1, :n]
    s = T[2, :n]
    Y = T[24 + n:24 + 2 * n, :3 * n]
    for i in range(n):
        e = q[i] - qr[i]
        ed = qd[i] - qdr[i]
        qs[i] = qdr[i] - G[_LAM, i] * e
        qss[i] = qddr[i] - G[_LAM, i] * ed
        s[i] = ed + G[_LAM, i] * e
    # the report's 3-link arm: the closed form; other n: the recursion (the same to
    # rounding; kr.regressor's dispatch would compile the closed forms of every n here)
    if n == 3:
        kr.regressor_3(model.P[0], model.g, q, qd, qs, qss, Y)
    else:
        kr.regressor_general(model.P[0], model.g, q, qd, qs, qss, Y)
    for i in range(n):
        ti = -G[_KD, i] * s[i]
        for p in range(3 * n):
            ti += Y[i, p] * z[n + p]
        tau[i] = ti
    for j in range(n):              # parameter p = 3 j + c of link j
        for c in range(3):
            p = 3 * j + c
            acc = 0.0
            for i in range(n):
                acc += Y[i, p] * s[i]
            zd[n + p] = -G[_GAMMA + c, j] * acc


class AdaptiveComputedTorque(Controller):
    """Slotine-Li adaptive computed torque (formulas in the module docstring).

    Parameters
    ----------
    lam : array_like (n,) or float
        Sliding-surface slope Lambda [1/s], > 0.
    kd : array_like (n,) or float
        Damping K_D [N m s/rad], > 0.
    gamma : float, (3,) or (n, 3)
        Adaptation gains Gamma, per link and parameter (mass, m r, I + m r^2), >= 0.
    theta0 : array_like (3n,), optional
        Initial estimates; default the controller's model (``model=``, or the
        nominal arm given to the simulator).

    Examples
    --------
    The estimates start at the model's parameters and are recorded with the run:

    >>> import numpy as np, planarm
    >>> res = planarm.experiments.get("circle").run("adaptive")
    >>> res.theta.shape, bool(np.allclose(res.theta[0],
    ...                                   planarm.regressor.parameters(res.arm)))
    ((2001, 9), True)
    """

    spec = ADAPTIVE_SPEC
    law = staticmethod(adaptive_law)

    def __init__(self, lam: ArrayLike, kd: ArrayLike, gamma: ArrayLike = 1.0, *,
                 theta0: ArrayLike | None = None, model: PlanarArm | None = None) -> None:
        super().__init__(lam, kd, gamma, model=model)
        self.theta0 = None if theta0 is None else np.array(theta0, dtype=np.float64)

    def extra_state(self, model: PlanarArm) -> NDArray[np.float64]:
        from ..regressor import parameters

        n = model.n
        if self.theta0 is None:
            return parameters(model)
        if self.theta0.shape != (3 * n,):
            raise ConfigError(f"{self.name}: theta0: expected {3 * n} values (3 per link), "
                              f"got shape {self.theta0.shape}")
        return self.theta0.copy()
