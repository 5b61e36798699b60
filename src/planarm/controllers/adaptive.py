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

import numpy as np

from .._kernels import sim as _sim
from ..errors import ConfigError
from .base import Controller, gain

__all__ = ["AdaptiveComputedTorque"]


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
    """

    name = "adaptive"
    code = _sim.ADAPTIVE
    _gains = ("lam", "kd", "gamma")

    def __init__(self, lam, kd, gamma=1.0, *, theta0=None, model=None):
        super().__init__(model=model)
        self.lam = gain(self.name, "lam", lam, positive=True)
        self.kd = gain(self.name, "kd", kd, positive=True)
        g = np.array(gamma, dtype=np.float64)
        if g.ndim > 2 or (g.ndim >= 1 and g.shape[-1] != 3) or not np.all(np.isfinite(g)) \
                or np.any(g < 0):
            raise ConfigError(f"{self.name}: gamma: expected finite values >= 0, a scalar, "
                              f"3 values (per parameter) or shape (n, 3), got {gamma!r}")
        g.setflags(write=False)
        self.gamma = g
        self.theta0 = None if theta0 is None else np.array(theta0, dtype=np.float64)

    def extra_state(self, model):
        from ..regressor import parameters

        n = model.n
        if self.theta0 is None:
            return parameters(model)
        if self.theta0.shape != (3 * n,):
            raise ConfigError(f"{self.name}: theta0: expected {3 * n} values (3 per link), "
                              f"got shape {self.theta0.shape}")
        return self.theta0.copy()

    def _pack_gains(self, K, opt, n):
        K[3, :n] = self._per_joint("lam", n)
        K[1, :n] = self._per_joint("kd", n)
        g = np.broadcast_to(self.gamma, (n, 3)) if self.gamma.ndim < 2 else self.gamma
        if g.shape != (n, 3):
            raise ConfigError(f"{self.name}: gamma: expected shape ({n}, 3), got {g.shape}")
        K[11:14, :n] = g.T
