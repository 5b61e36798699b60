r"""Rigid-body dynamics of a planar arm (report section 2.1.3), any number of links.

The equations of motion are

.. math:: M(q)\,\ddot q + C(q, \dot q)\,\dot q + G(q) = \tau

with ``M`` the joint-space inertia matrix, ``C`` the Coriolis/centrifugal matrix
built from the Christoffel symbols of ``M`` (so ``dM/dt - 2C`` is skew-symmetric)
and ``G = dV/dq`` the gravity torques. Every function accepts a single state of
shape ``(n,)`` or a batch of shape ``(B, n)`` and returns arrays with the same
leading layout. The numbers are computed by the compiled kernels in
:mod:`planarm._kernels` (composite rigid bodies and recursive Newton-Euler).

Every function returns finite numbers or raises a ConfigError: for inputs that are
not finite real numbers of the right shape, and for finite inputs so large that the
result overflows float64 (the message names the function, the state, the element of
the result and the largest input); the result is checked once per call.

Examples
--------
>>> import numpy as np, planarm
>>> arm = planarm.PlanarArm.seed()
>>> q = np.deg2rad([14.0, 14.0, -9.0])
>>> np.round(planarm.gravity_vector(arm, q), 4)
array([52.1833, 18.8682,  3.7102])
>>> qdd = planarm.forward_dynamics(arm, q, np.zeros(3), np.zeros(3))
>>> np.allclose(planarm.inverse_dynamics(arm, q, np.zeros(3), qdd), 0.0)
True
"""

from __future__ import annotations

import numpy as np

from . import _validate as v
from ._kernels import batch as kb
from .errors import SimulationError
from .model import PlanarArm

__all__ = [
    "mass_matrix",
    "coriolis_matrix",
    "coriolis_vector",
    "gravity_vector",
    "bias",
    "inverse_dynamics",
    "forward_dynamics",
    "kinetic_energy",
    "potential_energy",
    "total_energy",
]


def _out(x: np.ndarray, single: bool):
    return x[0] if single else x


def mass_matrix(arm: PlanarArm, q) -> np.ndarray:
    """Joint-space inertia matrix ``M(q)`` [kg m^2].

    Parameters
    ----------
    arm : PlanarArm
    q : array_like, shape (n,) or (B, n)
        Joint angles [rad].

    Returns
    -------
    ndarray, shape (n, n) or (B, n, n)
        Symmetric positive definite.

    Examples
    --------
    A single rod of mass 2 kg and length 1 m about its end: ``m a^2 / 3``.

    >>> import numpy as np, planarm
    >>> rod = planarm.PlanarArm([1.0], [2.0])
    >>> planarm.mass_matrix(rod, [0.7]).round(6).tolist()
    [[0.666667]]
    >>> M = planarm.mass_matrix(planarm.PlanarArm.seed(), [0.3, -0.2, 0.5])
    >>> bool(np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0))
    True
    """
    v.check_arm(arm)
    Q, single = v.states(arm, "q", q)
    out = np.empty((Q.shape[0], arm.n, arm.n))
    kb.mass_matrix(arm.params, Q, out)
    v.finite_result("mass_matrix", out, {"q": Q}, single)
    return _out(out, single)


def coriolis_matrix(arm: PlanarArm, q, qd) -> np.ndarray:
    r"""Coriolis/centrifugal matrix ``C(q, qd)`` from the Christoffel symbols.

    .. math:: C_{ij} = \sum_k \tfrac12 \left(\frac{\partial M_{ij}}{\partial q_k}
              + \frac{\partial M_{ik}}{\partial q_j}
              - \frac{\partial M_{jk}}{\partial q_i}\right) \dot q_k

    With this choice ``dM/dt - 2 C`` is skew-symmetric.

    Returns
    -------
    ndarray, shape (n, n) or (B, n, n)  [kg m^2 / s]

    Examples
    --------
    ``C(q, qd) qd`` is the Coriolis vector of recursive Newton-Euler:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q, qd = [0.3, -0.2, 0.5], [1.0, -2.0, 0.5]
    >>> C = planarm.coriolis_matrix(arm, q, qd)
    >>> bool(np.allclose(C @ qd, planarm.coriolis_vector(arm, q, qd)))
    True
    """
    v.check_arm(arm)
    first = v.states(arm, "q", q)
    QD = v.matching(arm, first, "qd", qd)
    out = np.empty((first[0].shape[0], arm.n, arm.n))
    kb.coriolis_matrix(arm.params, first[0], QD, out)
    v.finite_result("coriolis_matrix", out, {"q": first[0], "qd": QD}, first[1])
    return _out(out, first[1])


def _rnea(where, arm, q, qd, qdd, g):
    first = v.states(arm, "q", q)
    inputs = {"q": first[0]}
    QD = v.matching(arm, first, "qd", qd) if qd is not None else np.zeros_like(first[0])
    QDD = v.matching(arm, first, "qdd", qdd) if qdd is not None else np.zeros_like(first[0])
    if qd is not None:
        inputs["qd"] = QD
    if qdd is not None:
        inputs["qdd"] = QDD
    out = np.empty_like(first[0])
    kb.rnea(arm.params, g, first[0], QD, QDD, out)
    v.finite_result(where, out, inputs, first[1], per_joint=True)
    return _out(out, first[1])


def coriolis_vector(arm: PlanarArm, q, qd) -> np.ndarray:
    """Coriolis and centrifugal torques ``C(q, qd) qd`` [N m], shape (n,) or (B, n).

    Examples
    --------
    Quadratic in the velocities: zero at rest, four times as large at twice the speed.

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q, qd = [0.3, -0.2, 0.5], np.array([1.0, -2.0, 0.5])
    >>> planarm.coriolis_vector(arm, q, 0 * qd).tolist()
    [0.0, 0.0, 0.0]
    >>> c1, c2 = planarm.coriolis_vector(arm, q, qd), planarm.coriolis_vector(arm, q, 2 * qd)
    >>> bool(np.allclose(c2, 4 * c1))
    True
    """
    v.check_arm(arm)
    return _rnea("coriolis_vector", arm, q, qd, None, 0.0)


def gravity_vector(arm: PlanarArm, q) -> np.ndarray:
    """Gravity torques ``G(q) = dV/dq`` [N m], shape (n,) or (B, n).

    ``G_i`` is the torque joint i must apply to hold the arm still against
    gravity (along -y), so ``tau = G(q)`` is gravity compensation.

    Examples
    --------
    A rod of mass 2 kg, length 1 m, horizontal: ``m g a / 2``; hanging down: zero.

    >>> import numpy as np, planarm
    >>> rod = planarm.PlanarArm([1.0], [2.0])
    >>> planarm.gravity_vector(rod, [0.0]).round(6).tolist()
    [9.81]
    >>> abs(float(planarm.gravity_vector(rod, [-np.pi / 2])[0])) < 1e-12
    True
    """
    v.check_arm(arm)
    Q, single = v.states(arm, "q", q)
    out = np.empty_like(Q)
    kb.gravity(arm.params, arm.gravity, Q, out)
    v.finite_result("gravity_vector", out, {"q": Q}, single, per_joint=True)
    return _out(out, single)


def bias(arm: PlanarArm, q, qd) -> np.ndarray:
    """Velocity and gravity torques ``C(q, qd) qd + G(q)`` [N m] (Pinocchio's
    ``nonLinearEffects``), i.e. ``inverse_dynamics(arm, q, qd, 0)``.

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q, qd = [0.3, -0.2, 0.5], [1.0, -2.0, 0.5]
    >>> b = planarm.bias(arm, q, qd)
    >>> bool(np.allclose(b, planarm.coriolis_vector(arm, q, qd)
    ...                     + planarm.gravity_vector(arm, q)))
    True
    """
    v.check_arm(arm)
    return _rnea("bias", arm, q, qd, None, arm.gravity)


def inverse_dynamics(arm: PlanarArm, q, qd, qdd) -> np.ndarray:
    """Joint torques ``tau = M(q) qdd + C(q, qd) qd + G(q)`` [N m] by recursive Newton-Euler.

    Parameters
    ----------
    q, qd, qdd : array_like, shape (n,) or (B, n)
        Joint angles [rad], velocities [rad/s] and accelerations [rad/s^2].

    Examples
    --------
    ``M(q) qdd + C(q, qd) qd + G(q)``, and :func:`forward_dynamics` undoes it:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q, qd, qdd = [0.3, -0.2, 0.5], [1.0, -2.0, 0.5], [0.5, 0.1, -1.0]
    >>> tau = planarm.inverse_dynamics(arm, q, qd, qdd)
    >>> bool(np.allclose(tau, planarm.mass_matrix(arm, q) @ qdd + planarm.bias(arm, q, qd)))
    True
    >>> bool(np.allclose(planarm.forward_dynamics(arm, q, qd, tau), qdd))
    True
    """
    v.check_arm(arm)
    return _rnea("inverse_dynamics", arm, q, qd, qdd, arm.gravity)


def forward_dynamics(arm: PlanarArm, q, qd, tau) -> np.ndarray:
    """Joint accelerations ``qdd = M(q)^-1 (tau - C(q, qd) qd - G(q))`` [rad/s^2].

    Parameters
    ----------
    q, qd, tau : array_like, shape (n,) or (B, n)

    Examples
    --------
    Gravity compensation holds the arm still; a batch of states at once:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q = np.array([[0.3, -0.2, 0.5], [1.0, 0.5, -0.3]])
    >>> qdd = planarm.forward_dynamics(arm, q, np.zeros((2, 3)), planarm.gravity_vector(arm, q))
    >>> qdd.shape, bool(np.abs(qdd).max() < 1e-12)
    ((2, 3), True)
    """
    v.check_arm(arm)
    first = v.states(arm, "q", q)
    QD = v.matching(arm, first, "qd", qd)
    TAU = v.matching(arm, first, "tau", tau)
    out = np.empty_like(first[0])
    bad = kb.forward_dynamics(arm.params, arm.gravity, first[0], QD, TAU, out)
    if bad >= 0:  # only possible with zero inertia and degenerate geometry
        raise SimulationError(f"forward_dynamics: the mass matrix is singular at state {bad}")
    v.finite_result("forward_dynamics", out, {"q": first[0], "qd": QD, "tau": TAU},
                     first[1], per_joint=True)
    return _out(out, first[1])


def kinetic_energy(arm: PlanarArm, q, qd) -> np.ndarray | float:
    """Kinetic energy ``qd^T M(q) qd / 2`` [J]; a float for one state, shape (B,) for a batch.

    Examples
    --------
    A rod of 2 kg and 1 m turning at 3 rad/s about its end: ``(m a^2 / 3) w^2 / 2 = 3 J``.

    >>> import planarm
    >>> round(planarm.kinetic_energy(planarm.PlanarArm([1.0], [2.0]), [0.4], [3.0]), 12)
    3.0
    """
    v.check_arm(arm)
    first = v.states(arm, "q", q)
    QD = v.matching(arm, first, "qd", qd)
    out = np.empty(first[0].shape[0])
    kb.kinetic_energy(arm.params, first[0], QD, out)
    v.finite_result("kinetic_energy", out, {"q": first[0], "qd": QD}, first[1])
    return float(out[0]) if first[1] else out


def potential_energy(arm: PlanarArm, q) -> np.ndarray | float:
    """Gravitational potential energy ``sum_k m_k g y_k`` [J] (zero at the base height).

    Examples
    --------
    A rod of 2 kg and 1 m pointing straight up: its centre of mass 0.5 m high.

    >>> import numpy as np, planarm
    >>> round(planarm.potential_energy(planarm.PlanarArm([1.0], [2.0]), [np.pi / 2]), 12)
    9.81
    """
    v.check_arm(arm)
    Q, single = v.states(arm, "q", q)
    out = np.empty(Q.shape[0])
    kb.potential_energy(arm.params, arm.gravity, Q, out)
    v.finite_result("potential_energy", out, {"q": Q}, single)
    return float(out[0]) if single else out


def total_energy(arm: PlanarArm, q, qd) -> np.ndarray | float:
    """Kinetic plus potential energy [J].

    Examples
    --------
    Without torques the arm keeps its energy: here over 1 s of free swinging.

    >>> import planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> res = planarm.simulate(arm, planarm.controllers.make("open", arm),
    ...                        planarm.reference.Setpoint([0.0, 0.0, 0.0]), 1.0, q0=[0.0, 0.0, 0.0])
    >>> e = planarm.total_energy(arm, res.q, res.qd)
    >>> bool(abs(e[-1] - e[0]) < 1e-6 * abs(e[0]) + 1e-6)
    True
    """
    return kinetic_energy(arm, q, qd) + potential_energy(arm, q)
