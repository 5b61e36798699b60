r"""The built-in joint-space laws (report section 4.1, plus PD+gravity and PID).

Notation: ``e = q_r - q`` the tracking error, ``q_r, qd_r, qdd_r`` the
reference, ``M, C, G`` the *controller's model* of the arm (its ``model=``,
default the plant). Gains are per-joint (diagonal matrices); a scalar applies
to every joint. Every law is clipped to the simulator's ``torque_limit``.

Each law is three things side by side: its :class:`~planarm.controllers.LawSpec`
(gains, units, bounds, defaults), its compiled function (the formula, reading
its gains from the rows the spec names) and its class.
"""

from __future__ import annotations

import numpy as np

from .._kernels import planar as k
from .base import Controller, law_kernel
from .spec import Gain, LawSpec, Rule

__all__ = ["OpenLoop", "PD", "PDGravity", "PID", "GravityCompensation", "ComputedTorque",
           "JointImpedance", "SlidingMode"]

#: the report's Table 8 switching gains (3 links)
REPORT_KS = (50.0, 40.0, 30.0)


def _report_ks(d):
    from ..errors import ConfigError

    if d.arm.n != 3:
        raise ConfigError(f"controller 'smc': ks has no default for a {d.arm.n}-link arm "
                          f"(Table 8's values are for 3 links); give ks")
    return list(REPORT_KS)


# design rules (planarm.design.max_inertia_gains: zeta, wn on each joint's M_ii,max)
KP_MAX = Rule("wn^2 M_ii,max", lambda d: d.wn ** 2 * d.m_max)
KD_MAX = Rule("2 zeta wn M_ii,max", lambda d: 2.0 * d.zeta * d.wn * d.m_max)


def _stiffness(unit="N m/rad"):
    return Gain("kp", unit, "stiffness", default=KP_MAX)


def _damping(unit="N m s/rad"):
    return Gain("kd", unit, "damping", default=KD_MAX)


# -- open loop ------------------------------------------------------------------------------
@law_kernel
def open_loop_law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    for i in range(q.shape[0]):
        tau[i] = 0.0


class OpenLoop(Controller):
    r"""No control: :math:`\tau = 0`.

    Examples
    --------
    >>> OpenLoop()
    OpenLoop()
    """

    spec = LawSpec("open", "open-loop", "tau = 0", model=False)
    law = staticmethod(open_loop_law)


# -- PD, PD + gravity -------------------------------------------------------------------------
PD_SPEC = LawSpec("pd", "PD", "tau = Kp e + Kd e'", (_stiffness(), _damping()), design=True,
                  model=False)
_KP, _KD = PD_SPEC.row("kp"), PD_SPEC.row("kd")


@law_kernel
def pd_law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    for i in range(q.shape[0]):
        tau[i] = G[_KP, i] * (qr[i] - q[i]) + G[_KD, i] * (qdr[i] - qd[i])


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

    spec = PD_SPEC
    law = staticmethod(pd_law)


@law_kernel
def pd_gravity_law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    n = q.shape[0]
    g = w[k.MROW + n, :n]
    model.gravity(model.P, model.g, cs, g, w)
    for i in range(n):
        tau[i] = G[_KP, i] * (qr[i] - q[i]) + G[_KD, i] * (qdr[i] - qd[i]) + g[i]


class PDGravity(Controller):
    r"""PD plus gravity compensation from the controller's model.

    .. math:: \tau = K_p (q_r - q) + K_d (\dot q_r - \dot q) + G(q)

    With an exact model its set point has no steady-state error. Gains as
    :class:`PD`'s.

    Examples
    --------
    The torque is the formula's, with ``G`` from the model:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q, qd = np.array([0.3, -0.2, 0.5]), np.array([1.0, -2.0, 0.5])
    >>> qr, qdr, qddr = np.array([0.4, 0.0, 0.3]), np.zeros(3), np.array([0.2, 0.0, -0.1])
    >>> c = PDGravity(kp=[100, 50, 10], kd=[20, 10, 2])
    >>> tau = c.torque(arm, 0.0, q, qd, qr, qdr, qddr)
    >>> kp, kd = np.array([100, 50, 10]), np.array([20, 10, 2])
    >>> bool(np.allclose(tau, kp * (qr - q) + kd * (qdr - qd) + planarm.gravity_vector(arm, q)))
    True
    """

    spec = LawSpec("pdg", "PD + gravity", "tau = Kp e + Kd e' + G(q)", PD_SPEC.gains,
                   design=True)
    law = staticmethod(pd_gravity_law)


# -- PID ------------------------------------------------------------------------------------
PID_SPEC = LawSpec("pid", "PID", "tau = Kp e + Ki int(e) + Kd e', anti-windup", (
    Gain("kp", "N m/rad", "stiffness", default=Rule("3 wn^2 M_ii,max",
                                                    lambda d: 3.0 * d.wn ** 2 * d.m_max)),
    Gain("ki", "N m/(rad s)", "integral gain", default=Rule("wn^3 M_ii,max",
                                                            lambda d: d.wn ** 3 * d.m_max)),
    Gain("kd", "N m s/rad", "damping", default=Rule("3 wn M_ii,max",
                                                    lambda d: 3.0 * d.wn * d.m_max)),
    Gain("integral_limit", "rad s", "bound on |z_i|", kind="scalar", default=np.inf,
         strict=True, finite=False),
), design=True, model=False)
_PKP, _PKI, _PKD, _PLIM = (PID_SPEC.row(g) for g in ("kp", "ki", "kd", "integral_limit"))


@law_kernel
def pid_law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    lim = G[_PLIM, 0]
    for i in range(q.shape[0]):
        e = qr[i] - q[i]
        tau[i] = G[_PKP, i] * e + G[_PKI, i] * z[i] + G[_PKD, i] * (qdr[i] - qd[i])
        # anti-windup: integrate unless the integral is at its limit, or the torque
        # saturates, in the direction that would push it further
        grow = e * G[_PKI, i]
        zd[i] = e
        if (z[i] >= lim and e > 0.0) or (z[i] <= -lim and e < 0.0):
            zd[i] = 0.0
        if (tau[i] > tlim[i] and grow > 0.0) or (tau[i] < -tlim[i] and grow < 0.0):
            zd[i] = 0.0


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

    Examples
    --------
    With the integral ``z`` of the error so far:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q, qd = np.array([0.3, -0.2, 0.5]), np.array([1.0, -2.0, 0.5])
    >>> qr, qdr, qddr = np.array([0.4, 0.0, 0.3]), np.zeros(3), np.array([0.2, 0.0, -0.1])
    >>> c = PID(kp=300, ki=100, kd=30)
    >>> z = np.array([0.01, -0.02, 0.0])
    >>> tau = c.torque(arm, 0.0, q, qd, qr, qdr, qddr, z=z)
    >>> bool(np.allclose(tau, 300 * (qr - q) + 100 * z + 30 * (qdr - qd)))
    True
    """

    spec = PID_SPEC
    law = staticmethod(pid_law)


# -- gravity compensation -----------------------------------------------------------------------
@law_kernel
def gravity_law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    model.gravity(model.P, model.g, cs, tau, w)


class GravityCompensation(Controller):
    r"""Gravity compensation (report section 4.1.3): :math:`\tau = G(q)`.

    It holds any pose still when the model is exact, but it has no feedback:
    it does not track a reference.

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q, qd = np.array([0.3, -0.2, 0.5]), np.array([1.0, -2.0, 0.5])
    >>> qr, qdr, qddr = np.array([0.4, 0.0, 0.3]), np.zeros(3), np.array([0.2, 0.0, -0.1])
    >>> tau = GravityCompensation().torque(arm, 0.0, q, qd, qr, qdr, qddr)
    >>> bool(np.allclose(tau, planarm.gravity_vector(arm, q)))
    True
    >>> light = planarm.PlanarArm(arm.lengths, arm.masses * 0.5)     # a wrong model
    >>> tau = GravityCompensation(model=light).torque(arm, 0.0, q, qd, qr, qdr, qddr)
    >>> bool(np.allclose(tau, planarm.gravity_vector(light, q)))
    True
    """

    spec = LawSpec("gravity", "gravity-compensation", "tau = G(q)")
    law = staticmethod(gravity_law)


# -- computed torque, the report's impedance -------------------------------------------------------
CTC_SPEC = LawSpec(
    "ctc", "computed-torque", "tau = M (qdd_r + Kd e' + Kp e) + C qd + G",
    (Gain("kp", "1/s^2", "stiffness (the report's: PD's numbers)", default=KP_MAX),
     Gain("kd", "1/s", "damping (the report's: PD's numbers)", default=KD_MAX)),
    design=True, aliases={"kv": "kd"})
_CKP, _CKD = CTC_SPEC.row("kp"), CTC_SPEC.row("kd")


@law_kernel
def computed_torque_law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    # tau = M(q) (qdd_r + kd (qd_r - qd) + kp (q_r - q)) + C(q, qd) qd + G(q)
    n = q.shape[0]
    a = w[k.MROW + n, :n]
    for i in range(n):
        a[i] = qddr[i] + G[_CKD, i] * (qdr[i] - qd[i]) + G[_CKP, i] * (qr[i] - q[i])
    model.rnea(model.P, model.g, cs, qd, a, tau, w)


class ComputedTorque(Controller):
    r"""Computed-torque control, feedback linearisation (report section 4.1.2).

    .. math:: \tau = M(q)\,(\ddot q_r + K_d (\dot q_r - \dot q) + K_p (q_r - q))
              + C(q, \dot q)\,\dot q + G(q)

    With an exact model the error obeys ``e'' + K_d e' + K_p e = 0`` per joint.
    The product is evaluated by recursive Newton-Euler, ``rnea(q, qd, a)``.

    Parameters
    ----------
    kp : array_like
        [1/s^2], >= 0.
    kd : array_like
        [1/s], >= 0. (Its old name ``kv`` is still accepted, with a
        DeprecationWarning.)

    Examples
    --------
    The torque is the inverse dynamics of the commanded acceleration:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q, qd = np.array([0.3, -0.2, 0.5]), np.array([1.0, -2.0, 0.5])
    >>> qr, qdr, qddr = np.array([0.4, 0.0, 0.3]), np.zeros(3), np.array([0.2, 0.0, -0.1])
    >>> c = ComputedTorque(kp=25.0, kd=10.0)
    >>> tau = c.torque(arm, 0.0, q, qd, qr, qdr, qddr)
    >>> a = qddr + 10.0 * (qdr - qd) + 25.0 * (qr - q)
    >>> bool(np.allclose(tau, planarm.inverse_dynamics(arm, q, qd, a)))
    True
    """

    spec = CTC_SPEC
    law = staticmethod(computed_torque_law)

    @property
    def kv(self):
        """Deprecated name of :attr:`kd`."""
        import warnings

        warnings.warn("ComputedTorque.kv is deprecated, use kd", DeprecationWarning,
                      stacklevel=2)
        return self.kd


class JointImpedance(Controller):
    r"""The report's "impedance control" (section 4.1.4), implemented as written.

    .. math:: \tau = M(q)\,(\ddot q_r - K_d (\dot q - \dot q_r) - K_p (q - q_r))
              + C(q, \dot q)\,\dot q + G(q)

    This is algebraically the computed-torque law (the same compiled function):
    with the same gains it gives identical results (which the report's Tables 9
    and 11 confirm). Real Cartesian impedance control, which shapes the end
    effector's stiffness against the environment, is a different law
    (:class:`planarm.controllers.CartesianImpedance`).

    Parameters
    ----------
    kp : array_like
        [1/s^2], >= 0.
    kd : array_like
        [1/s], >= 0.

    Examples
    --------
    The same torque as computed torque's with the same gains:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q, qd = np.array([0.3, -0.2, 0.5]), np.array([1.0, -2.0, 0.5])
    >>> qr, qdr, qddr = np.array([0.4, 0.0, 0.3]), np.zeros(3), np.array([0.2, 0.0, -0.1])
    >>> imp = JointImpedance(kp=25.0, kd=10.0).torque(arm, 0.0, q, qd, qr, qdr, qddr)
    >>> ctc = ComputedTorque(kp=25.0, kd=10.0).torque(arm, 0.0, q, qd, qr, qdr, qddr)
    >>> bool(np.array_equal(imp, ctc))
    True
    """

    spec = LawSpec("impedance", "joint-impedance",
                   "the report's 4.1.4: M (qdd_r - Kd (qd - qd_r) - Kp (q - q_r)) + C qd + G",
                   CTC_SPEC.gains, design=True)
    law = staticmethod(computed_torque_law)


# -- sliding mode --------------------------------------------------------------------------------
SMC_SPEC = LawSpec(
    "smc", "sliding-mode", "tau = M (qdd_r - lam e' - Ks f(s/eps)) + C qd + G, s = e' + lam e",
    (Gain("lam", "1/s", "sliding-surface slope", default=Rule(
        "2 zeta wn", lambda d: 2.0 * d.zeta * d.wn), strict=True),
     Gain("ks", "rad/s^2", "switching gain", default=Rule(
         "Table 8's [50, 40, 30] (3 links)", _report_ks)),
     Gain("eps", "rad/s", "boundary-layer width", kind="scalar", default=0.01, strict=True),
     Gain("switching", "", "switching function f", kind="choice", default="sat",
          choices=("sat", "sign", "tanh"))),
    design=True)
_LAM, _KS, _EPS, _SW = (SMC_SPEC.row(g) for g in ("lam", "ks", "eps", "switching"))


@law_kernel
def switch(kind, x):
    """The switching function: 0 sat (clip to [-1, 1]), 1 sign, 2 tanh."""
    if kind == 1:
        return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)
    if kind == 2:
        return np.tanh(x)
    return min(1.0, max(-1.0, x))


@law_kernel
def sliding_mode_law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    # s = (qd - qd_r) + lam (q - q_r); tau = M (qdd_r - lam (qd - qd_r) - ks f(s/eps)) + C qd + G
    n = q.shape[0]
    a = w[k.MROW + n, :n]
    eps = G[_EPS, 0]
    kind = int(G[_SW, 0])
    for i in range(n):
        ed = qd[i] - qdr[i]
        s = ed + G[_LAM, i] * (q[i] - qr[i])
        a[i] = qddr[i] - G[_LAM, i] * ed - G[_KS, i] * switch(kind, s / eps)
    model.rnea(model.P, model.g, cs, qd, a, tau, w)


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

    Examples
    --------
    Outside the boundary layer (``|s| > eps``) ``sat`` is the sign of ``s``:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q, qd = np.array([0.3, -0.2, 0.5]), np.array([0.5, -2.0, 0.5])
    >>> qr, qdr, qddr = np.array([0.4, 0.0, 0.3]), np.zeros(3), np.array([0.2, 0.0, -0.1])
    >>> c = SlidingMode(lam=10.0, ks=[50, 40, 30], eps=0.01)
    >>> s = (qd - qdr) + 10.0 * (q - qr)
    >>> bool(np.all(np.abs(s) > 0.01))
    True
    >>> a = qddr - 10.0 * (qd - qdr) - np.array([50, 40, 30]) * np.sign(s)
    >>> bool(np.allclose(c.torque(arm, 0.0, q, qd, qr, qdr, qddr),
    ...                  planarm.inverse_dynamics(arm, q, qd, a)))
    True
    """

    spec = SMC_SPEC
    law = staticmethod(sliding_mode_law)
