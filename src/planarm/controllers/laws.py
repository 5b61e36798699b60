r"""The built-in control laws (report section 4.1, plus PD+gravity and PID).

Notation: ``e = q_r - q`` the tracking error, ``q_r, qd_r, qdd_r`` the
reference, ``M, C, G`` the *controller's model* of the arm (its ``model=``,
default the plant). Gains are per-joint (diagonal matrices); a scalar applies
to every joint. Every law is clipped to the simulator's ``torque_limit``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from .._kernels import sim as _sim
from ..errors import ConfigError
from .base import Controller, gain

__all__ = ["OpenLoop", "PD", "PDGravity", "PID", "GravityCompensation", "ComputedTorque",
           "JointImpedance", "SlidingMode"]


class OpenLoop(Controller):
    r"""No control: :math:`\tau = 0`.

    Examples
    --------
    >>> OpenLoop()
    OpenLoop()
    """

    name = "open"
    code = _sim.OPEN


class PD(Controller):
    r"""Independent-joint PD, no gravity term (report section 4.1.1).

    .. math:: \tau = K_p (q_r - q) + K_d (\dot q_r - \dot q)

    Under gravity its set point has the steady-state error ``K_p^{-1} G(q)``.

    Parameters
    ----------
    kp : array_like, shape (n,) or scalar
        Stiffness [N m/rad], >= 0.
    kd : array_like, shape (n,) or scalar
        Damping [N m s/rad], >= 0.

    Examples
    --------
    >>> PD(kp=[100, 50, 10], kd=[20, 10, 2])
    PD(kp=[100.0, 50.0, 10.0], kd=[20.0, 10.0, 2.0])
    """

    name = "pd"
    code = _sim.PD
    _gains = ("kp", "kd")

    def __init__(self, kp, kd, *, model=None):
        super().__init__(model=model)
        self.kp = gain(self.name, "kp", kp)
        self.kd = gain(self.name, "kd", kd)

    def _pack_gains(self, K, opt, n):
        K[0, :n] = self._per_joint("kp", n)
        K[1, :n] = self._per_joint("kd", n)


class PDGravity(PD):
    r"""PD plus gravity compensation from the controller's model.

    .. math:: \tau = K_p (q_r - q) + K_d (\dot q_r - \dot q) + G(q)

    With an exact model its set point has no steady-state error.
    """

    name = "pdg"
    code = _sim.PDG


class PID(Controller):
    r"""Independent-joint PID with anti-windup, no model terms.

    .. math:: \tau = K_p e + K_i z + K_d (\dot q_r - \dot q),\qquad
              \dot z = e = q_r - q

    Anti-windup (conditional integration): ``z_i`` stops growing while
    ``|z_i| >= integral_limit`` or while the torque of joint i is saturated at
    the simulator's ``torque_limit``, in the direction that would push it
    further. In digital control (``method="rk4"``) ``z`` is updated once per
    control tick.

    Parameters
    ----------
    kp, ki, kd : array_like, shape (n,) or scalar
        Gains [N m/rad], [N m/(rad s)], [N m s/rad], >= 0.
    integral_limit : float
        Bound on ``|z_i|`` [rad s], > 0 (default no bound).
    """

    name = "pid"
    code = _sim.PID
    _gains = ("kp", "ki", "kd", "integral_limit")

    def __init__(self, kp, ki, kd, *, integral_limit: float = np.inf, model=None):
        super().__init__(model=model)
        self.kp = gain(self.name, "kp", kp)
        self.ki = gain(self.name, "ki", ki)
        self.kd = gain(self.name, "kd", kd)
        lim = float(integral_limit)
        if not lim > 0:
            raise ConfigError(f"{self.name}: integral_limit: expected a value > 0, got {lim}")
        self.integral_limit = lim

    def _pack_gains(self, K, opt, n):
        K[0, :n] = self._per_joint("kp", n)
        K[1, :n] = self._per_joint("kd", n)
        K[2, :n] = self._per_joint("ki", n)
        opt[2] = self.integral_limit


class GravityCompensation(Controller):
    r"""Gravity compensation (report section 4.1.3): :math:`\tau = G(q)`.

    It holds any pose still when the model is exact, but it has no feedback:
    it does not track a reference.
    """

    name = "gravity"
    code = _sim.GRAVITY


class ComputedTorque(Controller):
    r"""Computed-torque control, feedback linearisation (report section 4.1.2).

    .. math:: \tau = M(q)\,(\ddot q_r + K_v (\dot q_r - \dot q) + K_p (q_r - q))
              + C(q, \dot q)\,\dot q + G(q)

    With an exact model the error obeys ``e'' + K_v e' + K_p e = 0`` per joint.
    The product is evaluated by recursive Newton-Euler, ``rnea(q, qd, a)``.

    Parameters
    ----------
    kp : array_like
        [1/s^2], >= 0.
    kv : array_like
        [1/s], >= 0.
    """

    name = "ctc"
    code = _sim.CTC
    _gains = ("kp", "kv")

    def __init__(self, kp, kv, *, model=None):
        super().__init__(model=model)
        self.kp = gain(self.name, "kp", kp)
        self.kv = gain(self.name, "kv", kv)

    def _pack_gains(self, K, opt, n):
        K[0, :n] = self._per_joint("kp", n)
        K[1, :n] = self._per_joint("kv", n)


class JointImpedance(PD):
    r"""The report's "impedance control" (section 4.1.4), implemented as written.

    .. math:: \tau = M(q)\,(\ddot q_r - K_d (\dot q - \dot q_r) - K_p (q - q_r))
              + C(q, \dot q)\,\dot q + G(q)

    This is algebraically the computed-torque law with ``K_d`` in place of
    ``K_v``: with the same gains it gives identical results (which the report's
    Tables 9 and 11 confirm). Real Cartesian impedance control, which shapes the
    end effector's stiffness against the environment, is a different law
    (:class:`planarm.controllers.CartesianImpedance`).

    Parameters
    ----------
    kp : array_like
        [1/s^2], >= 0.
    kd : array_like
        [1/s], >= 0.
    """

    name = "impedance"
    code = _sim.IMPEDANCE   # gains kp, kd validated and packed as PD's


class SlidingMode(Controller):
    r"""Sliding-mode (variable-structure) control with a boundary layer (section 4.1.5).

    .. math:: s = \dot e + \lambda e = (\dot q - \dot q_r) + \lambda (q - q_r),\qquad
              \tau = M(q)\,(\ddot q_r - \lambda (\dot q - \dot q_r)
                     - K_s\, f(s / \epsilon)) + C(q, \dot q)\,\dot q + G(q)

    with ``f`` the switching function: ``"sat"`` (clip to [-1, 1], the report's),
    ``"sign"`` (discontinuous; chatters, best simulated with ``method="rk4"``)
    or ``"tanh"``. With an exact model, ``s_i`` obeys ``s' = -K_s f(s/eps)``:
    outside the layer it falls at the rate ``K_s``, reaching ``|s| = eps`` after
    ``(|s(0)| - eps) / K_s`` seconds, then decays as ``exp(-K_s t / eps)``.

    Parameters
    ----------
    lam : array_like
        Sliding-surface slope [1/s], > 0.
    ks : array_like
        Switching gain [rad/s^2], >= 0.
    eps : float
        Boundary-layer width [rad/s], > 0.
    switching : {"sat", "sign", "tanh"}
    """

    name = "smc"
    code = _sim.SMC
    _gains = ("lam", "ks", "eps", "switching")

    def __init__(self, lam, ks, eps: float = 0.01,
                 switching: Literal["sat", "sign", "tanh"] = "sat", *, model=None):
        super().__init__(model=model)
        self.lam = gain(self.name, "lam", lam, positive=True)
        self.ks = gain(self.name, "ks", ks)
        eps = float(eps)
        if not (np.isfinite(eps) and eps > 0):
            raise ConfigError(f"{self.name}: eps: expected a finite value > 0, got {eps}")
        self.eps = eps
        if switching not in ("sat", "sign", "tanh"):
            raise ConfigError(f"{self.name}: switching: expected one of 'sat', 'sign', 'tanh', "
                              f"got {switching!r}")
        self.switching = switching

    def _pack_gains(self, K, opt, n):
        K[3, :n] = self._per_joint("lam", n)
        K[4, :n] = self._per_joint("ks", n)
        opt[0] = self.eps
        opt[1] = {"sat": _sim.SW_SAT, "sign": _sim.SW_SIGN, "tanh": _sim.SW_TANH}[self.switching]
